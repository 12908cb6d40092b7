#!/usr/bin/env python3
"""Maps from estimated poses against maps from true poses, on the simulated
sequences: KISS-ICP odometry (bevstruct.odometry, what ``bevstruct run`` uses
for 3D input without poses) over each scenario, its trajectory error against
the simulator's poses, and the map F1 per detector with the true and with the
estimated poses.

    .venv/bin/python benchmarks/odometry.py --out build/odometry
    .venv/bin/python benchmarks/odometry.py --scenarios garage corridor --frames 60 --detectors hough lsd

The estimated trajectory starts at the identity (the first scan's sensor
frame); for scoring against gt.json (in the simulator's map frame) it is put
at the first true pose: est' = T_true[0] @ est. Both runs use the settings
that the automatic configuration chooses from the true-pose sequence, so the
poses are the only difference. Writes OUT/odometry.csv and prints a
Markdown table.
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from bevstruct.autoconfig import auto_config  # noqa: E402
from bevstruct.config import load_config  # noqa: E402
from bevstruct.datasets import open_dataset  # noqa: E402
from bevstruct.odometry import EstimatedPoses, kiss_icp_poses, trajectory_errors  # noqa: E402
from bevstruct.runner import run_dataset  # noqa: E402
from bevstruct.sim import SCENARIOS, simulate  # noqa: E402

FIELDS = ("scenario", "frames", "length_m", "ate_rmse_m", "ate_max_m", "final_m", "rpe_mean_m", "kiss_s_per_frame",
          "detector", "f1_true", "f1_est", "precision_true", "precision_est", "recall_true", "recall_est")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--frames", type=int, default=None, help="frames per scenario (default: the scenario's)")
    ap.add_argument("--detectors", nargs="+", default=["hough", "lsd", "ransac"])
    ap.add_argument("--out", default="build/odometry")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for sc in args.scenarios:
        seq = out / "seq" / sc
        if not (seq / "gt.json").is_file():
            simulate(sc, seq, frames=args.frames)
        ds = open_dataset(seq)
        true = np.stack([ds[i].pose for i in range(len(ds))])
        t0 = time.perf_counter()
        est, note = kiss_icp_poses(ds, progress=False)
        kiss_s = (time.perf_counter() - t0) / len(ds)
        est = true[0] @ np.linalg.inv(est[0]) @ est
        err = trajectory_errors(est, true)
        print(f"{sc}: {len(ds)} frames, {note}; ATE RMSE {err['ate_rmse_m']:.3f} m over {err['length_m']:.1f} m",
              flush=True)
        ac = auto_config(ds)
        for det in args.detectors:
            cfg = load_config(None, overrides={**ac.overrides(), "detector": det})
            m_true = run_dataset(ds, cfg, out / "runs" / sc / det / "true", progress=False).metrics
            m_est = run_dataset(EstimatedPoses(ds, est, "kiss-icp"), cfg, out / "runs" / sc / det / "est",
                                progress=False).metrics
            assert m_true is not None and m_est is not None  # the simulated sequences have a gt.json
            w_t, w_e = m_true["walls"], m_est["walls"]
            rows.append({"scenario": sc, "frames": len(ds), **{k: round(v, 4) for k, v in err.items()},
                         "kiss_s_per_frame": round(kiss_s, 3), "detector": det,
                         "f1_true": round(w_t["f1"], 3), "f1_est": round(w_e["f1"], 3),
                         "precision_true": round(w_t["precision"], 3), "precision_est": round(w_e["precision"], 3),
                         "recall_true": round(w_t["recall"], 3), "recall_est": round(w_e["recall"], 3)})
            print(f"  {det}: F1 {w_t['f1']:.3f} (true poses) vs {w_e['f1']:.3f} (KISS-ICP)", flush=True)
    with open(out / "odometry.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    print("\n| scenario | frames | path m | ATE RMSE m | ATE max m | RPE m/frame | detector | F1 true | F1 KISS-ICP |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['frames']} | {r['length_m']:.1f} | {r['ate_rmse_m']:.3f} | {r['ate_max_m']:.3f} "
              f"| {r['rpe_mean_m']:.4f} | {r['detector']} | {r['f1_true']:.3f} | {r['f1_est']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
