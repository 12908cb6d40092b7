#!/usr/bin/env python3
"""Pictures of the worst cells of a finished robustness run: for each of the
N cells whose best detector scores lowest, that detector's map over the
ground truth and the plan (boxes: furniture tan, vehicles orange), first seed.

    .venv/bin/python benchmarks/robustness_pictures.py results/robustness/default --half held_out --worst 3 \\
        --out docs/robustness
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import robustness as rb  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", help="a finished run folder (OUT/LABEL with runs.csv)")
    ap.add_argument("--half", default="held_out")
    ap.add_argument("--worst", type=int, default=3)
    ap.add_argument("--out", default="results/robustness_pictures",
                    help="output folder (default results/robustness_pictures; docs/robustness holds the committed ones)")
    a = ap.parse_args()
    run = Path(a.run)
    rows = [r for r in rb.read_rows(run) if r["half"] == a.half and r["detector"] != rb.BASELINE]
    cells = {}
    for r in rows:
        cells.setdefault((r["family"], r["sensor"]), {}).setdefault(r["detector"], []).append(r["f1"])
    best = {c: max(d.items(), key=lambda kv: np.mean(kv[1])) for c, d in cells.items()}
    worst = sorted(best.items(), key=lambda kv: np.mean(kv[1][1]))[: a.worst]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from bevstruct.datasets import open_dataset

    split = rb.load_split()[a.half]
    for (fam, sen), (det, f1s) in worst:
        seed = split["seeds"][0]
        seq = rb.simulate(fam, sen, seed, run.parent / "cache")
        ds = open_dataset(seq)
        from bevstruct.autoconfig import auto_config

        m, _ = rb.run_detector(ds, det, auto_config(ds), {})
        score = rb._score(m, seq / "gt.json")
        gt = json.loads((seq / "gt.json").read_text())
        plan = json.loads((seq / "plan.json").read_text())
        fig, ax = plt.subplots(figsize=(9, 7))
        for b in plan.get("boxes", []):
            c, s, y = np.array(b["center"]), np.array(b["size"]) / 2, b.get("yaw", 0.0)
            R = np.array([[math.cos(y), -math.sin(y)], [math.sin(y), math.cos(y)]])
            P = (R @ np.array([[-s[0], -s[1]], [s[0], -s[1]], [s[0], s[1]], [-s[0], s[1]]]).T).T + c
            ax.fill(P[:, 0], P[:, 1], color="orange" if b.get("kind") == "vehicle" else "tan", alpha=0.5, lw=0)
        for w in gt["walls"]:
            ax.plot([w["p1"][0], w["p2"][0]], [w["p1"][1], w["p2"][1]], color="tab:green", lw=4, alpha=0.4)
        for w in m["walls"]:
            ax.plot([w["p1"][0], w["p2"][0]], [w["p1"][1], w["p2"][1]], color="tab:red", lw=1)
        xy = np.array([ds[i].pose[:2, 3] for i in range(len(ds))])
        ax.plot(xy[:, 0], xy[:, 1], ".", color="tab:blue", ms=2)
        ax.set_aspect("equal")
        ax.set_title(f"{fam} / {sen} / seed {seed}: {det}, strict F1 {score['f1']:.2f} "
                     f"(P {score['precision']:.2f}, R {score['recall']:.2f})\n"
                     "green: ground truth, red: map, blue: the walk", fontsize=9)
        path = out / f"worst_{fam}_{sen}.png"
        fig.savefig(path, dpi=60, bbox_inches="tight")
        plt.close(fig)
        print(f"{path}: {fam} {sen} {det} mean F1 {np.mean(f1s):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
