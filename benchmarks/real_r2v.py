#!/usr/bin/env python3
"""Simulated LiDAR walks through real r2v floor plans, scored
against the plan's walls.

    .venv/bin/python benchmarks/real_r2v.py --plans 20 --detectors hough lsd ransac \
        --out /tmp/<you>/r2v

Per plan (the first N of ../shared/data/r2v/plans, sorted):
1. bevstruct.r2v.read_r2v_plan scales it from the median door length (0.8 m).
2. The walk: the plan's walls are drawn into a 10 cm occupancy grid with the
   doors cut open, free cells closer than `clearance` (0.3 m) to a wall are
   blocked, and the walk visits the room-label points (r2v room categories),
   nearest unvisited first, along breadth-first shortest grid paths; the path
   is thinned to waypoints and level poses are spread along it, one every
   `--spacing` metres (default 0.25 m: a 10 Hz scanner carried at 2.5 m/s,
   about the frame spacing of the four benchmark scenarios, 0.14-0.22 m), or
   exactly `--frames` poses however long the path (30 in BENCHMARKS.md's
   30-pose tables) (bevstruct.sim.simulate_plan, OS2-64, 0.7 m mount). A plan whose rooms
   cannot be reached from the first is walked through its reachable part.
3. Each detector maps the sequence (default config, or --config, plus the
   reach-top filter and the height-evidence test, both for
   the simulated dense rings as in the accuracy table); bevstruct.eval scores
   the map against the simulator's gt.json (the visible wall faces).
Prints per-plan F1 and, per detector, median and 10th percentile of F1.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy_common  # noqa: E402  (parse_value)

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("BEVSTRUCT_SHARED_DATA", ROOT.parent / "shared" / "data"))
ROOMS = {"bedroom", "living_room", "kitchen", "bathroom", "washing_room", "corridor", "restroom", "entrance",
         "balcony", "dining_room", "japanese_room", "room", "study_room", "storage", "closet_room"}


def _draw(grid, a, b, cell, val):
    n = int(np.ceil(np.hypot(*(np.subtract(b, a))) / (cell / 3))) + 1
    for t in np.linspace(0, 1, n):
        x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
        i, j = int(y / cell), int(x / cell)
        if 0 <= i < grid.shape[0] and 0 <= j < grid.shape[1]:
            grid[i, j] = val


def walk_waypoints(plan: dict, rows_px: list, cell: float = 0.1, clearance: float = 0.3):
    """Waypoints [m] of a walk through the rooms of a plan (see the module doc), or None."""
    from scipy.ndimage import distance_transform_edt

    s = plan["m_per_px"]
    W = np.array([w["p1"] + w["p2"] for w in plan["walls"]])
    mx = W[:, [0, 2]].max() + 1
    my = W[:, [1, 3]].max() + 1
    g = np.zeros((int(my / cell) + 2, int(mx / cell) + 2), np.uint8)
    for w in plan["walls"]:
        _draw(g, w["p1"], w["p2"], cell, 1)
    for d in plan["doors"]:
        _draw(g, d["p1"], d["p2"], cell, 0)
    free = distance_transform_edt(g == 0) * cell >= clearance
    # room label points, in the plan's metric frame (same map as read_r2v_plan)
    x0, y1 = plan["origin_px"]  # the image point the reader took as the metric origin
    goals = []
    for r in rows_px:
        if r[4] in ROOMS:
            p = (((r[0] + r[2]) / 2 - x0) * s, (y1 - (r[1] + r[3]) / 2) * s)
            i, j = int(p[1] / cell), int(p[0] / cell)
            if 0 <= i < g.shape[0] and 0 <= j < g.shape[1]:
                # nearest free cell within 0.5 m
                win = free[max(0, i - 5):i + 6, max(0, j - 5):j + 6]
                if win.any():
                    ii, jj = np.argwhere(win)[0]
                    goals.append((max(0, i - 5) + ii, max(0, j - 5) + jj))
    if len(goals) < 2:
        return None

    def bfs(src):
        prev = -np.ones(free.shape + (2,), np.int32)
        prev[src] = src
        q = deque([src])
        while q:
            i, j = q.popleft()
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] and prev[a, b, 0] < 0:
                    prev[a, b] = (i, j)
                    q.append((a, b))
        return prev

    path = [goals[0]]
    left = list(goals[1:])
    cur = goals[0]
    while left:
        prev = bfs(cur)
        reach = [gl for gl in left if prev[gl][0] >= 0]
        if not reach:
            break
        nxt = min(reach, key=lambda gl: abs(gl[0] - cur[0]) + abs(gl[1] - cur[1]))
        seg = [nxt]
        while seg[-1] != cur:
            seg.append(tuple(prev[seg[-1]]))
        path += seg[::-1][1:]
        left.remove(nxt)
        cur = nxt
    if len(path) < 10:
        return None
    pts = np.array([((j + 0.5) * cell, (i + 0.5) * cell) for i, j in path])
    return pts[::5] if len(pts) > 10 else pts


def frame_count(path_m: float, frames: int, spacing_m: float) -> int:
    """Poses along a path of `path_m`: `frames` when > 0, else one per `spacing_m` (both ends included)."""
    if frames > 0:
        return frames
    if not (spacing_m > 0 and np.isfinite(spacing_m)):
        raise ValueError(f"--spacing must be a positive number of metres, got {spacing_m}")
    return max(2, int(np.ceil(path_m / spacing_m)) + 1)


def one(plan_file: Path, detectors, frames: int, out: Path, sets=(), spacing_m: float = 0.25,
        config: str | None = None, keep_sequence: bool = False, refine: bool = False) -> dict:
    import bevstruct as b
    from bevstruct import r2v, sim
    from bevstruct.eval import evaluate

    plan = r2v.read_r2v_plan(plan_file)
    rows = r2v._parse(plan_file)
    wp = walk_waypoints(plan, rows)
    if wp is None:
        return {"plan": plan_file.stem, "error": "no walk (fewer than 2 reachable rooms)"}
    seq = out / "seq"
    path_m = float(np.hypot(*np.diff(wp, axis=0).T).sum())
    n = frame_count(path_m, frames, spacing_m)
    sim.simulate_plan(plan, seq, waypoints=wp, frames=n)
    res = {"plan": plan_file.stem, "m_per_px": plan["m_per_px"], "scale_source": plan["scale_source"],
           "path_m": path_m, "frames": n}
    ds = b.open_dataset(seq)
    gt = json.loads((seq / "gt.json").read_text())
    for det in detectors:
        # simulated OS2-64, dense rings: the reach-top filter and the height-evidence test on, as in the
        # accuracy table (benchmarks/accuracy_common.py); both are off by default (pipeline.hpp).
        ov = {"detector": det, "flatten.reach_top_filter": True, "height.enabled": True}
        if det == "yolo":  # the shipped model, from the repository root
            ov["yolo.model_path"] = os.environ.get("BEVSTRUCT_YOLO_MODEL", str(ROOT / "python" / "bevstruct" / "models" / "yolo_obb.onnx"))
        for kv in sets:  # --set KEY=VALUE, after the defaults above
            k, v = kv.split("=", 1)
            ov[k] = accuracy_common.parse_value(v)
        cfg = b.load_config(config, overrides=ov)
        from bevstruct import runner

        r = runner.run_dataset(ds, cfg, out / det, progress=False, refine={"min_scans": 2} if refine else None)
        rep = evaluate(r.map, gt)
        res[det] = float(rep.loose.walls.f1)
        res[det + "_strict"] = float(rep.strict.walls.f1)
        res[det + "_precision"] = float(rep.loose.walls.precision)
        res[det + "_recall"] = float(rep.loose.walls.recall)
        if refine:  # the same map refined against the run's own band points (offline step)
            rr = evaluate(r.refined_map, gt)
            res[det + "_refined"] = float(rr.loose.walls.f1)
            res[det + "_refined_strict"] = float(rr.strict.walls.f1)
            res[det + "_refined_precision"] = float(rr.loose.walls.precision)
            res[det + "_refined_recall"] = float(rr.loose.walls.recall)
    if not keep_sequence:  # the simulated frames: 20-200 MB a plan (400 plans would take ~28 GB)
        import shutil

        shutil.rmtree(seq / "velodyne", ignore_errors=True)
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plans", type=int, default=20)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--detectors", nargs="+", default=["hough", "lsd", "ransac"])
    ap.add_argument("--frames", type=int, default=0,
                    help="poses per walk, whatever its length (0: one every --spacing metres)")
    ap.add_argument("--spacing", type=float, default=0.25, help="metres between poses along the walk (default 0.25)")
    ap.add_argument("--out", default="/tmp/real_r2v")
    ap.add_argument("--config", help="YAML/JSON config file under the --set overrides (e.g. configs/apartment.yaml)")
    ap.add_argument("--set", nargs="*", default=[], help="KEY=VALUE config overrides (dotted)")
    ap.add_argument("--keep-sequences", action="store_true",
                    help="keep each plan's simulated frames (OUT/<plan>/seq/velodyne); by default only the "
                         "plan's gt.json, poses and maps are kept")
    ap.add_argument("--refine", action="store_true",
                    help="also score each map refined against the run's own band points "
                         "(run_dataset(refine={'min_scans': 2}); columns <det>_refined*)")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args()
    out = Path(a.out)
    if a.one:
        print(json.dumps(one(Path(a.one), a.detectors, a.frames, out / Path(a.one).stem, a.set, a.spacing, a.config,
                             a.keep_sequences, a.refine)))
        return 0
    files = sorted((DATA / "r2v" / "plans").glob("*.txt"))[a.first:a.first + a.plans]
    rows = []
    for f in files:
        t0 = time.time()
        p = subprocess.run([sys.executable, __file__, "--one", str(f), "--frames", str(a.frames),
                            "--spacing", str(a.spacing), "--out", str(out),
                            *(["--keep-sequences"] if a.keep_sequences else []),
                            *(["--refine"] if a.refine else []),
                            *(["--config", str(Path(a.config).resolve())] if a.config else []),
                            "--detectors", *a.detectors, "--set", *a.set], capture_output=True, text=True)
        if p.returncode != 0:
            row = {"plan": f.stem, "error": (p.stderr.strip().splitlines() or [f"rc {p.returncode}"])[-1]}
        else:
            row = json.loads(p.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(json.dumps({**row, "s": round(time.time() - t0, 1)}), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"plans": len(files), "frames": a.frames, "spacing_m": a.spacing, "config": a.config, "set": a.set,
               "rows": rows, "detectors": {}}
    for det in a.detectors:
        for key in (det, det + "_strict", det + "_refined", det + "_refined_strict"):
            v = np.array([r[key] for r in rows if key in r and np.isfinite(r[key])])
            if len(v):
                summary["detectors"][key] = {"n": int(len(v)), "median": float(np.median(v)),
                                             "p10": float(np.percentile(v, 10)), "mean": float(v.mean())}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary["detectors"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
