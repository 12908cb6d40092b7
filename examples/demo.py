"""The demo: simulate the garage scenario, map it, score the map.

    python examples/demo.py [--out results/demo] [--scenario garage] [--detector hough]
                            [--config NAME|FILE] [--no-auto]

The demo maps the way `bevstruct run` does: with the settings chosen from the
data (bevstruct.autoconfig: the sensor's rings, the floor and the ceiling set
the z band and the reach-top filter; it prints what it chose and why), under
an optional preset or config file. `--no-auto` maps with the plain library
defaults instead; on the garage that keeps the parked cars.

Writes OUT/sequence/ (a KITTI-style simulated recording with gt.json) and the
results folder OUT/ (map.json, map.svg, map.png, map_points.png, bev.png,
timings.csv, config.yaml, metrics.json). Everything is seeded: the same
command gives the same map.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import bevstruct as bs
import numpy as np
from bevstruct import _core
from bevstruct.autoconfig import auto_config
from bevstruct.config import load_config
from bevstruct.runner import run_dataset, summary_metrics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/demo")
    ap.add_argument("--scenario", default="garage", choices=["garage", "corridor", "laboratory", "hallway"])
    ap.add_argument("--detector", default="hough", choices=["hough", "lsd", "ransac", "yolo"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=None, help="frames to simulate (default: the scenario's)")
    ap.add_argument("--config", default=None, help="a shipped preset or a config file, over the automatic settings")
    ap.add_argument("--no-auto", action="store_true", help="without the settings chosen from the data")
    args = ap.parse_args(argv)

    out = Path(args.out)
    seq = out / "sequence"
    print(f"bevstruct {bs.__version__}: simulating '{args.scenario}' (seed {args.seed}) -> {seq}")
    kw = {"seed": args.seed}
    if args.frames:
        kw["frames"] = args.frames
    bs.simulate(args.scenario, seq, **kw)

    ds = bs.open_dataset(seq)
    base, header = None, ""
    if not args.no_auto:
        ac = auto_config(ds)
        base, header = ac.base_config(), ac.yaml_comment()
        print("settings chosen from the data:")
        for line in ac.lines():
            print(f"  {line}")
    cfg = load_config(args.config, overrides={"detector": args.detector}, base=base)
    what = ("automatic" if not args.no_auto else "default") + (f" + {args.config}" if args.config else "")
    print(f"mapping {len(ds)} frames with the {args.detector} detector ({what} config) -> {out}")
    res = run_dataset(ds, cfg, out, progress=sys.stderr.isatty(), config_header=header)

    # A picture of one BEV image, the input of the image detectors.
    pipe = _core.Pipeline(cfg.to_core())
    frame = ds[len(ds) // 2]
    pipe.process(frame.points, frame.pose)
    bev = pipe.bev
    rows, cols = np.nonzero(bev)
    if len(rows):
        pad = 20
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad, bev.shape[0])
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad, bev.shape[1])
        bev = bev[r0:r1, c0:c1]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(out / "bev.png", 255 - bev, cmap="gray")

    walls = res.map.get("walls", [])
    print(f"map: {len(walls)} walls, {len(res.map.get('columns', []))} columns, "
          f"{len(res.map.get('rooms', []) or [])} rooms")
    summ = res.stage_summary()
    print("per-stage median latency [ms]: " + ", ".join(f"{k} {v['median']:.2f}" for k, v in summ.items()))
    if res.metrics is not None:
        print("vs ground truth: " + ", ".join(f"{k}={v:.3f}" for k, v in summary_metrics(res.metrics).items()))
    print(f"results: {out.resolve()}")
    (out / "demo.json").write_text(json.dumps({"scenario": args.scenario, "detector": args.detector,
                                               "seed": args.seed, "frames": res.frames}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
