#!/usr/bin/env python3
"""Quick accuracy sweep for tuning (not the accuracy table; that is
benchmarks/accuracy_table.py): one seed, few frames, every scenario × the
listed detectors, with config overrides from the command line, printing
loose F1 / P / R, column P/R and where the uncredited map length lies.

    .venv/bin/python benchmarks/tune_accuracy.py --frames 60 --seed 0 \
        --detectors hough lsd ransac --set flatten.reach_top_filter=true --png OUT

Reuses the table's adapters (accuracy_common) and its FP attribution."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy_common as ac  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="+", default=list(ac.SCENARIOS))
    ap.add_argument("--detectors", nargs="+", default=["hough", "lsd", "ransac"])
    ap.add_argument("--set", nargs="*", default=[], help="config overrides KEY=VALUE")
    ap.add_argument("--cache", default="/tmp/tune/seqs")
    ap.add_argument("--png", default="", help="folder for one evaluation picture per run")
    args = ap.parse_args()
    ac.limit_threads(1)
    from accuracy_table import fp_breakdown
    from bevstruct import eval as bev

    ov = dict(kv.split("=", 1) for kv in args.set)
    ov = {k: ac.parse_value(v) for k, v in ov.items()}
    f1s = {}
    for sc in args.scenarios:
        seq = ac.simulate_sequence(sc, args.seed, args.frames, Path(args.cache))
        plan = json.loads((seq / "plan.json").read_text()) if (seq / "plan.json").is_file() else None
        for det in args.detectors:
            t0 = time.perf_counter()
            run = ac.run_pipeline(seq, det, overrides=ov)
            rep = bev.evaluate(run.map_doc, seq / "gt.json")
            w, c = rep["loose"].walls, rep["loose"].columns
            f1s[(sc, det)] = w.f1
            fp = ""
            if plan is not None:
                b = fp_breakdown(rep, plan)
                fp = " ".join(f"{k}={v:.1f}" for k, v in b.items())
            print(f"{sc:<10} {det:<6} F1 {w.f1:.3f} P {w.precision:.3f} R {w.recall:.3f} "
                  f"col P {c.precision:.2f} R {c.recall:.2f} | pred {w.pred_length_m:.1f} m, FP[m] {fp} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
            if args.png:
                Path(args.png).mkdir(parents=True, exist_ok=True)
                try:
                    import matplotlib
                    matplotlib.use("Agg")
                    ax = bev.plot_evaluation(rep, title=f"{sc} {det} F1 {w.f1:.2f}")
                    ax.figure.savefig(str(Path(args.png) / f"{sc}_{det}.png"), dpi=110)
                    import matplotlib.pyplot as plt
                    plt.close(ax.figure)
                except Exception as e:  # noqa: BLE001
                    print("  plot failed:", e)
    print("summary:", " ".join(f"{s}/{d}={v:.2f}" for (s, d), v in f1s.items()))


if __name__ == "__main__":
    main()
