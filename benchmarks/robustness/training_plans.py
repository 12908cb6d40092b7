"""Floor plans of the robustness benchmark's TUNING families, for training.

    .venv/bin/python benchmarks/robustness/training_plans.py --out DIR [--per-family 100] [--first-seed 1000]

Writes DIR/<family>-<seed>.json (the external-plan JSON of
include/bevstruct/sim/floorplan.hpp) for every family of split.yaml's tuning
half and the seeds first_seed .. first_seed + per_family - 1. The seeds lie
outside both halves' seeds (split.yaml), so no benchmark building is trained
on, and the held-out families are never drawn. tools/train_yolo.sh mixes these
plans into the YOLO data (bevstruct.yolo_data, external plans).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import List, Sequence

import yaml

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import buildings as bl  # noqa: E402


def write_plans(out: Path, per_family: int, first_seed: int) -> List[Path]:
    split = yaml.safe_load((HERE / "split.yaml").read_text())
    used = set(split["tune"]["seeds"]) | set(split["held_out"]["seeds"])
    seeds = range(first_seed, first_seed + per_family)
    clash = used.intersection(seeds)
    if clash:
        raise ValueError(f"seeds {sorted(clash)} are benchmark seeds (split.yaml); pick another --first-seed")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for family in split["tune"]["families"]:
        for seed in seeds:
            p = out / f"{family}-{seed}.json"
            p.write_text(json.dumps(bl.building(family, seed).plan))
            paths.append(p)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--per-family", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=1000)
    a = ap.parse_args(argv)
    if a.per_family < 1:
        ap.error("--per-family must be >= 1")
    paths = write_plans(a.out, a.per_family, a.first_seed)
    print(f"wrote {len(paths)} plans to {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
