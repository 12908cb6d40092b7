#!/usr/bin/env python3
"""Maps from estimated poses against maps from true poses, on the simulated
sequences: the pose source that ``bevstruct run`` uses for input without
poses (bevstruct.odometry: KISS-ICP for the 3D sensors, the library's 2D
scan matcher for ``--sensor laser-2d``) over each scenario, its trajectory
error against the simulator's poses, and the map F1 per detector with the
true and with the estimated poses.

    .venv/bin/python benchmarks/odometry.py --out results/odometry
    .venv/bin/python benchmarks/odometry.py --sensor laser-2d --out results/odometry-2d
    .venv/bin/python benchmarks/odometry.py --scenarios garage corridor --frames 60 --detectors hough lsd
    .venv/bin/python benchmarks/odometry.py --carmen freiburg-101 aces belgioioso   # real 2D logs, no mapping

The estimated trajectory starts at the identity (the first scan's sensor
frame); for scoring against gt.json (in the simulator's map frame) it is put
at the first true pose: est' = T_true[0] @ est. Both runs use the settings
that the automatic configuration chooses from the true-pose sequence, so the
poses are the only difference. The 2D scan matcher registers the laser's
(x, y) returns. Writes OUT/odometry.csv and prints a Markdown table.

``--carmen NAME ...`` instead registers the CARMEN logs
../shared/data/carmen/NAME-corrected.log.gz with the scan matcher, their
poses ignored, and prints the trajectory error against those corrected poses
(OUT/carmen.csv).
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
from bevstruct.datasets import Frame, SequenceBase, open_dataset  # noqa: E402
from bevstruct.odometry import EstimatedPoses, kiss_icp_poses, scan_matcher_poses, trajectory_errors  # noqa: E402
from bevstruct.runner import run_dataset  # noqa: E402
from bevstruct.sim import SCENARIOS, simulate  # noqa: E402

FIELDS = ("scenario", "sensor", "pose_source", "frames", "length_m", "ate_rmse_m", "ate_max_m", "final_m", "rpe_mean_m",
          "s_per_frame",
          "detector", "f1_true", "f1_est", "precision_true", "precision_est", "recall_true", "recall_est")


class Planar(SequenceBase):
    """A sequence's frames as 2D scans (x, y) without poses: the scan matcher's input."""

    name = "planar"

    def __init__(self, base):
        self.base = base

    def __len__(self) -> int:
        return len(self.base)

    def _get(self, i: int) -> Frame:
        f = self.base[i]
        return Frame(points=f.points[:, :2], index=i)


def carmen(names, out: Path) -> int:
    data = Path(__file__).resolve().parents[2] / "shared" / "data" / "carmen"
    rows = []
    for name in names:
        path = data / f"{name}-corrected.log.gz"
        if not path.is_file():
            print(f"{path}: not found (../shared/data is laid beside the project)", file=sys.stderr)
            return 2
        ds = open_dataset(path)
        true = np.stack([ds[i].pose for i in range(len(ds))])
        t0 = time.perf_counter()
        est, note = scan_matcher_poses(Planar(ds), progress=False)
        per_scan = (time.perf_counter() - t0) / len(ds)
        err = trajectory_errors(est, true)
        rows.append({"log": name, "scans": len(ds), **{k: round(v, 4) for k, v in err.items()},
                     "ms_per_scan": round(1000 * per_scan, 1), "note": note})
        print(f"{name}: {note}", flush=True)
    with open(out / "carmen.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("\n| log | scans | path m | ATE RMSE m | ATE max m | RPE m/scan | ms/scan |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['log']} | {r['scans']} | {r['length_m']:.0f} | {r['ate_rmse_m']:.2f} | {r['ate_max_m']:.2f} "
              f"| {r['rpe_mean_m']:.3f} | {r['ms_per_scan']:.0f} |")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--frames", type=int, default=None, help="frames per scenario (default: the scenario's)")
    ap.add_argument("--detectors", nargs="+", default=["hough", "lsd", "ransac"])
    ap.add_argument("--sensor", default="os2-64", help="simulated sensor (laser-2d: the 2D scan matcher)")
    ap.add_argument("--carmen", nargs="+", metavar="NAME", help="real CARMEN logs to register (see above)")
    ap.add_argument("--out", default="results/odometry")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.carmen:
        return carmen(args.carmen, out)
    rows = []
    for sc in args.scenarios:
        seq = out / "seq" / sc
        if not (seq / "gt.json").is_file():
            simulate(sc, seq, frames=args.frames, sensor=args.sensor)
        ds = open_dataset(seq)
        true = np.stack([ds[i].pose for i in range(len(ds))])
        source = "scan-matcher" if args.sensor == "laser-2d" else "kiss-icp"
        t0 = time.perf_counter()
        est, note = scan_matcher_poses(Planar(ds), progress=False) if source == "scan-matcher" else \
            kiss_icp_poses(ds, progress=False)
        per_frame_s = (time.perf_counter() - t0) / len(ds)
        est = true[0] @ np.linalg.inv(est[0]) @ est
        err = trajectory_errors(est, true)
        print(f"{sc}: {len(ds)} frames, {note}; ATE RMSE {err['ate_rmse_m']:.3f} m over {err['length_m']:.1f} m",
              flush=True)
        ac = auto_config(ds)
        for det in args.detectors:
            cfg = load_config(None, overrides={**ac.overrides(), "detector": det})
            m_true = run_dataset(ds, cfg, out / "runs" / sc / det / "true", progress=False).metrics
            m_est = run_dataset(EstimatedPoses(ds, est, source), cfg, out / "runs" / sc / det / "est",
                                progress=False).metrics
            assert m_true is not None and m_est is not None  # the simulated sequences have a gt.json
            w_t, w_e = m_true["walls"], m_est["walls"]
            rows.append({"scenario": sc, "sensor": args.sensor, "pose_source": source, "frames": len(ds),
                         **{k: round(v, 4) for k, v in err.items()}, "s_per_frame": round(per_frame_s, 4),
                         "detector": det,
                         "f1_true": round(w_t["f1"], 3), "f1_est": round(w_e["f1"], 3),
                         "precision_true": round(w_t["precision"], 3), "precision_est": round(w_e["precision"], 3),
                         "recall_true": round(w_t["recall"], 3), "recall_est": round(w_e["recall"], 3)})
            print(f"  {det}: F1 {w_t['f1']:.3f} (true poses) vs {w_e['f1']:.3f} ({source})", flush=True)
    with open(out / "odometry.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    print(f"\n{args.sensor}, poses from {rows[0]['pose_source'] if rows else '-'}:")
    print("| scenario | frames | path m | ATE RMSE m | ATE max m | RPE m/frame | ms/frame | detector | F1 true | F1 est |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['frames']} | {r['length_m']:.1f} | {r['ate_rmse_m']:.3f} | {r['ate_max_m']:.3f} "
              f"| {r['rpe_mean_m']:.4f} | {1000 * r['s_per_frame']:.1f} | {r['detector']} | {r['f1_true']:.3f} "
              f"| {r['f1_est']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
