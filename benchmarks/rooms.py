#!/usr/bin/env python3
"""Room benchmark: simulated walks through real r2v apartment plans, the
rooms and doors of `bevstruct run` (no flags) scored against the plan's own
rooms and doors.

    .venv/bin/python benchmarks/rooms.py --half tune --jobs 2 --out build/rooms/tune
    .venv/bin/python benchmarks/rooms.py --half held_out --jobs 2 --out build/rooms/held_out

The split is fixed in robustness/split.yaml ("rooms"): plans by index in the
sorted ../shared/data/r2v/plans, one simulated sensor per plan in turn. The
held-out half is only evaluated.

Per plan:
1. The walk of benchmarks/real_r2v.py (every room-label point, nearest first)
   and its simulated frames (bevstruct.sim.simulate_plan, 0.7 m mount, a pose
   every 0.25 m).
2. `bevstruct run SEQ --out RUN` with no flags (plus --set from this
   script's command line); the rooms and doors of RUN/map.json.
3. The truth, from the plan: its walls (the doors lie on them, so every
   door is closed) drawn on a 5 cm grid; the 4-connected free
   components that hold a room-label point (r2v's room categories) and do not
   touch the grid's edge are the rooms, bounded by the wall faces (the
   walls drawn as thick as the plan says, 0.12 m), as a map's walls are. A
   room the walk did not enter, or a closed component without a room
   label of at least 1 m², is an ignore region (a prediction mostly inside it
   counts for nothing). The true doors are the plan's doors whose two sides
   (0.3 m off the midpoint) lie in two different scored rooms.
4. Scores (bevstruct.eval.evaluate_rooms): room precision, recall and F1 at
   IoU >= 0.5, mean IoU of matched rooms, door precision and recall within
   0.3 m. The baseline in the same run: the wall-graph rooms
   (RoomMethod.kWallGraph, the faces of the same map's walls) of the same
   map.json.
Prints one JSON row per plan, then per half the sums (micro) and the
per-plan medians.

``--source generator`` scores the robustness benchmark's own buildings
instead (benchmarks/robustness/buildings.py), on that benchmark's split
(its tuning families, sensors and seeds, or its held-out ones), over the
very sequences it simulates (cached under --cache):

    .venv/bin/python benchmarks/rooms.py --source generator --half tune --jobs 2 --out build/rooms/gen_tune

The truth there is the plan's (truth_rooms_plan): every wall drawn at its own
thickness with its openings closed (a door, a gateway and an open corridor
end alike), the closed 4-connected free components of at least 2 m² that the
walk entered are the rooms, the other closed ones of at least 1 m² are
ignore regions; the true doors are the openings 0.6-1.6 m wide whose two
sides lie in two different scored rooms.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import real_r2v  # noqa: E402  (walk_waypoints, frame_count, ROOMS)

ROOT = HERE.parent
DATA = Path(os.environ.get("BEVSTRUCT_SHARED_DATA", ROOT.parent / "shared" / "data"))
CELL = 0.05


def load_split(half: str) -> Dict[str, Any]:
    import yaml

    return yaml.safe_load((HERE / "robustness" / "split.yaml").read_text())["rooms"][half]


def _draw(grid: np.ndarray, a, b, val: int) -> None:
    n = int(np.ceil(np.hypot(b[0] - a[0], b[1] - a[1]) / (CELL / 3))) + 1
    t = np.linspace(0.0, 1.0, n)
    u = ((a[0] + t * (b[0] - a[0])) / CELL).astype(int)
    v = ((a[1] + t * (b[1] - a[1])) / CELL).astype(int)
    ok = (u >= 0) & (v >= 0) & (u < grid.shape[1]) & (v < grid.shape[0])
    grid[v[ok], u[ok]] = val


def truth_rooms(plan: dict, rows_px: list, walk: np.ndarray) -> Dict[str, Any]:
    """The plan's rooms (polygons), ignore regions and doors (see the module doc)."""
    from bevstruct import _core
    from scipy import ndimage

    W = np.array([w["p1"] + w["p2"] for w in plan["walls"]])
    mx, my = W[:, [0, 2]].max() + 1, W[:, [1, 3]].max() + 1
    wall = np.zeros((int(my / CELL) + 2, int(mx / CELL) + 2), np.uint8)
    for w in plan["walls"]:
        _draw(wall, w["p1"], w["p2"], 1)
    # The walls' own thickness (r2v: 0.12 m), so that the rooms end at the wall faces, as a map's walls
    # do (shared CONTRACTS.md): every cell within half of it of a centre line is wall.
    half = 0.5 * max(float(w.get("thickness", 0.0)) for w in plan["walls"])
    wall = (ndimage.distance_transform_edt(wall == 0) * CELL < half + 1e-9).astype(np.uint8)
    lab, n = ndimage.label(wall == 0)  # 4-connected by default
    edge = set(np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))) - {0}
    s = plan["m_per_px"]
    x0, y1 = plan["origin_px"]  # the image point the reader took as the metric origin

    def comp_at(p) -> int:
        u, v = int(p[0] / CELL), int(p[1] / CELL)
        if 0 <= v < lab.shape[0] and 0 <= u < lab.shape[1]:
            return int(lab[v, u])
        return 0

    labelled = set()
    for r in rows_px:
        if r[4] in real_r2v.ROOMS:
            c = comp_at((((r[0] + r[2]) / 2 - x0) * s, (y1 - (r[1] + r[3]) / 2) * s))
            if c and c not in edge:
                labelled.add(c)
    entered = {comp_at(p) for p in walk} - {0}
    closed = np.where(np.isin(lab, list(edge)), 0, lab).astype(np.int32)
    polys = _core.label_polygons(closed, (0.0, 0.0), CELL)
    area = np.bincount(closed.ravel(), minlength=n + 1) * CELL * CELL
    rooms, ignore, room_comp = [], [], []
    for c in range(1, n + 1):
        if c in edge or len(polys) < c or len(polys[c - 1]) < 3:
            continue
        if c in labelled and c in entered:
            rooms.append(polys[c - 1])
            room_comp.append(c)
        elif c in labelled or area[c] >= 1.0:
            ignore.append(polys[c - 1])
    scored = set(room_comp)
    doors = []
    for d in plan["doors"]:
        a, b = np.array(d["p1"], float), np.array(d["p2"], float)
        if np.hypot(*(b - a)) <= 0:
            continue
        m = (a + b) / 2
        t = (b - a) / np.hypot(*(b - a))
        nrm = np.array([-t[1], t[0]])
        ca, cb = comp_at(m + 0.3 * nrm), comp_at(m - 0.3 * nrm)
        if ca in scored and cb in scored and ca != cb:
            doors.append({"p1": list(a), "p2": list(b)})
    return {"rooms": [{"polygon": p.tolist()} for p in rooms], "doors": doors,
            "ignore": [p.tolist() for p in ignore]}


def truth_rooms_plan(plan: dict, walk: np.ndarray) -> Dict[str, Any]:
    """A generator plan's rooms, ignore regions and doors (see the module doc)."""
    from bevstruct import _core
    from scipy import ndimage

    W = np.array([w["p1"] + w["p2"] for w in plan["walls"]], float)
    lo = np.minimum(W[:, [0, 1]].min(0), W[:, [2, 3]].min(0)) - 1.0
    hi = np.maximum(W[:, [0, 1]].max(0), W[:, [2, 3]].max(0)) + 1.0
    shape = (int((hi[1] - lo[1]) / CELL) + 2, int((hi[0] - lo[0]) / CELL) + 2)
    wall = np.zeros(shape, bool)
    by_thickness: Dict[float, np.ndarray] = {}
    for w in plan["walls"]:  # centre lines, grouped by thickness, each group grown by its own half
        th = round(max(float(w.get("thickness", 0.0)), CELL), 3)
        g = by_thickness.setdefault(th, np.zeros(shape, np.uint8))
        _draw(g, np.subtract(w["p1"], lo), np.subtract(w["p2"], lo), 1)
    for th, g in by_thickness.items():
        wall |= ndimage.distance_transform_edt(g == 0) * CELL < 0.5 * th + 1e-9
    lab, n = ndimage.label(~wall)
    edge = set(np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))) - {0}

    def comp_at(p) -> int:
        u, v = int((p[0] - lo[0]) / CELL), int((p[1] - lo[1]) / CELL)
        return int(lab[v, u]) if 0 <= v < shape[0] and 0 <= u < shape[1] else 0

    entered = {comp_at(p) for p in walk} - {0}
    closed = np.where(np.isin(lab, list(edge)), 0, lab).astype(np.int32)
    polys = _core.label_polygons(closed, (float(lo[0]), float(lo[1])), CELL)
    area = np.bincount(closed.ravel(), minlength=n + 1) * CELL * CELL
    rooms, ignore, scored = [], [], set()
    for c in range(1, n + 1):
        if c in edge or len(polys) < c or len(polys[c - 1]) < 3:
            continue
        if c in entered and area[c] >= 2.0:
            rooms.append(polys[c - 1])
            scored.add(c)
        elif area[c] >= 1.0:
            ignore.append(polys[c - 1])
    spans = [(np.array(d["p1"], float), np.array(d["p2"], float)) for d in plan.get("doors", [])]
    for w in plan["walls"]:
        a, b = np.array(w["p1"], float), np.array(w["p2"], float)
        t = (b - a) / max(np.hypot(*(b - a)), 1e-9)
        spans += [(a + o["start"] * t, a + o["end"] * t) for o in w.get("openings", [])]
    doors = []
    for a, b in spans:
        width = float(np.hypot(*(b - a)))
        if not 0.6 <= width <= 1.6:
            continue
        m, t = (a + b) / 2, (b - a) / width
        nrm = np.array([-t[1], t[0]])
        ca, cb = comp_at(m + 0.3 * nrm), comp_at(m - 0.3 * nrm)
        if ca in scored and cb in scored and ca != cb:
            doors.append({"p1": a.tolist(), "p2": b.tolist()})
    return {"rooms": [{"polygon": p.tolist()} for p in rooms], "doors": doors,
            "ignore": [p.tolist() for p in ignore]}


def wall_graph_rooms(map_json: Path) -> Dict[str, Any]:
    """The baseline: the faces of the wall graph of the same map's walls."""
    from bevstruct import _core

    m = _core.StructuralMap.load(str(map_json))
    pc = _core.PostProcessConfig()
    # The walls stay as the run wrote them (the clutter filter needs height evidence, which a loaded map lacks).
    for stage in (pc.reflections, pc.hidden, pc.manhattan):
        stage.enabled = False
    pc.rooms.method = _core.RoomMethod.kWallGraph
    out = _core.PostProcessor(pc).run(m)
    return {"rooms": [{"polygon": np.asarray(r.polygon).tolist()} for r in out.rooms], "doors": []}


def _run(seq: Path, run: Path, sets: List[str]) -> str:
    """`bevstruct run SEQ --out RUN` with the --set pairs; the error's last line, or ''."""
    cmd = [sys.executable, "-m", "bevstruct", "run", str(seq), "--out", str(run)]
    for kv in sets:
        cmd += ["--set", kv]
    p = subprocess.run(cmd, capture_output=True, text=True)
    return "" if p.returncode == 0 else (p.stderr.strip().splitlines() or [f"rc {p.returncode}"])[-1]


def one(task: Dict[str, Any]) -> Dict[str, Any]:
    from bevstruct import r2v, sim

    f, out, sensor, sets = Path(task["plan"]), Path(task["out"]), task["sensor"], task["set"]
    row: Dict[str, Any] = {"plan": f.stem, "sensor": sensor}
    t0 = time.time()
    plan = r2v.read_r2v_plan(f)
    rows = r2v._parse(f)
    wp = real_r2v.walk_waypoints(plan, rows)
    if wp is None:
        return {**row, "error": "no walk (fewer than 2 reachable rooms)"}
    path_m = float(np.hypot(*np.diff(wp, axis=0).T).sum())
    seq = out / "seq"
    sim.simulate_plan(plan, seq, waypoints=wp, frames=real_r2v.frame_count(path_m, 0, 0.25), sensor=sensor)
    run = out / "run"
    err = _run(seq, run, sets)
    if err:
        return {**row, "error": err}
    # The walk as the sensor went: the simulated poses.
    poses = np.loadtxt(seq / "poses.txt").reshape(-1, 3, 4)[:, :2, 3]
    gt = truth_rooms(plan, rows, np.vstack([wp, poses]))
    import shutil

    shutil.rmtree(seq / "velodyne", ignore_errors=True)
    return {**row, **score(run / "map.json", gt, len(poses)), "s": round(time.time() - t0, 1)}


def one_generator(task: Dict[str, Any]) -> Dict[str, Any]:
    import robustness as rb

    family, sensor, seed, out = task["family"], task["sensor"], int(task["seed"]), Path(task["out"])
    row: Dict[str, Any] = {"plan": f"{family}-{seed}", "family": family, "sensor": sensor}
    t0 = time.time()
    seq = rb.simulate(family, sensor, seed, Path(task["cache"]))
    run = out / "run"
    err = _run(seq, run, task["set"])
    if err:
        return {**row, "error": err}
    b = rb.bl.building(family, seed)
    poses = np.loadtxt(seq / "poses.txt").reshape(-1, 3, 4)[:, :2, 3]
    gt = truth_rooms_plan(b.plan, np.vstack([np.asarray(b.waypoints, float), poses]))
    return {**row, **score(run / "map.json", gt, len(poses)), "s": round(time.time() - t0, 1)}


def score(map_json: Path, gt: Dict[str, Any], frames: int) -> Dict[str, Any]:
    """One map's room and door scores, and the wall-graph baseline's of the same map."""
    from bevstruct.eval import evaluate_rooms

    pred = json.loads(map_json.read_text())
    ign = [np.asarray(p) for p in gt["ignore"]]
    ev = evaluate_rooms(pred, gt, ignore=ign)
    base = evaluate_rooms(wall_graph_rooms(map_json), gt, ignore=ign)
    return {"frames": int(frames), "rooms_method": pred.get("rooms_method"),
            "true_rooms": ev["rooms"]["truth"], "pred_rooms": ev["rooms"]["predicted"],
            "matched": ev["rooms"]["matched"], "room_f1": ev["rooms"]["f1"],
            "room_precision": ev["rooms"]["precision"], "room_recall": ev["rooms"]["recall"],
            "mean_iou": ev["mean_iou"], "true_doors": ev["doors"]["truth"], "pred_doors": ev["doors"]["predicted"],
            "doors_matched": ev["doors"]["matched"], "door_precision": ev["doors"]["precision"],
            "door_recall": ev["doors"]["recall"], "ignored": len(ev["ignored"]),
            "graph_pred_rooms": base["rooms"]["predicted"], "graph_matched": base["rooms"]["matched"],
            "graph_room_f1": base["rooms"]["f1"], "graph_mean_iou": base["mean_iou"]}


def summarise(rows: List[Dict[str, Any]]) -> Dict[str, Any]:
    ok = [r for r in rows if "error" not in r]

    def micro(pred: str, match: str, truth: str) -> Dict[str, float]:
        P, M, T = (sum(r[k] for r in ok) for k in (pred, match, truth))
        p = M / P if P else 0.0
        rc = M / T if T else 0.0
        return {"predicted": P, "matched": M, "truth": T, "precision": p, "recall": rc,
                "f1": 2 * p * rc / (p + rc) if p + rc else 0.0}

    def med(k: str) -> float:
        v = [r[k] for r in ok if r.get(k) is not None and np.isfinite(r[k])]
        return float(np.median(v)) if v else float("nan")

    ious = [r["mean_iou"] for r in ok if r.get("mean_iou") is not None]
    return {"plans": len(rows), "scored": len(ok), "errors": len(rows) - len(ok),
            "rooms": micro("pred_rooms", "matched", "true_rooms"),
            "doors": micro("pred_doors", "doors_matched", "true_doors"),
            "matched_mean_iou": float(np.mean(ious)) if ious else float("nan"),
            "median_room_f1": med("room_f1"), "median_door_recall": med("door_recall"),
            "wall_graph_rooms": micro("graph_pred_rooms", "graph_matched", "true_rooms"),
            "wall_graph_median_room_f1": med("graph_room_f1")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--half", choices=["tune", "held_out"], required=True)
    ap.add_argument("--source", choices=["r2v", "generator"], default="r2v",
                    help="the r2v plans (default) or the robustness benchmark's buildings")
    ap.add_argument("--cache", default="build/robustness/cache", help="--source generator: the sequence cache")
    ap.add_argument("--plans", type=int, help="only the first N plans of the half")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default="build/rooms")
    ap.add_argument("--set", action="extend", nargs="+", default=[], help="KEY=VALUE passed to bevstruct run --set")
    a = ap.parse_args()
    if a.source == "generator":
        return main_generator(a)
    sp = load_split(a.half)
    files = sorted((DATA / "r2v" / "plans").glob("*.txt"))[sp["first"]:sp["first"] + sp["plans"]]
    if a.plans:
        files = files[:a.plans]
    if not files:
        print(f"no r2v plans under {DATA / 'r2v' / 'plans'}", file=sys.stderr)
        return 2
    out = Path(a.out)
    tasks = [{"plan": str(f), "out": str(out / f.stem), "sensor": sp["sensors"][i % len(sp["sensors"])],
              "set": a.set} for i, f in enumerate(files)]
    rows = []
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        for row in ex.map(one, tasks):
            rows.append(row)
            print(json.dumps(row), flush=True)
    summary = {"half": a.half, "set": a.set, **summarise(rows)}
    by_sensor = {s: summarise([r for r in rows if r["sensor"] == s]) for s in sp["sensors"]}
    summary["by_sensor"] = by_sensor
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({**summary, "rows": rows}, indent=1))
    print(json.dumps(summary, indent=1))
    return 0


def main_generator(a: argparse.Namespace) -> int:
    import robustness as rb

    sp = rb.load_split()[a.half]
    tasks = [{"family": f, "sensor": s, "seed": seed, "cache": a.cache, "set": a.set,
              "out": str(Path(a.out) / f"{f}_{s}_{seed}")}
             for f in sp["families"] for s in sp["sensors"] for seed in sp["seeds"]]
    if a.plans:
        tasks = tasks[:a.plans]
    rows = []
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        for row in ex.map(one_generator, tasks):
            rows.append(row)
            print(json.dumps(row), flush=True)
    summary: Dict[str, Any] = {"source": "generator", "half": a.half, "set": a.set, **summarise(rows)}
    summary["by_family"] = {f: summarise([r for r in rows if r["family"] == f]) for f in sp["families"]}
    summary["by_sensor"] = {s: summarise([r for r in rows if r["sensor"] == s]) for s in sp["sensors"]}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({**summary, "rows": rows}, indent=1))
    print(json.dumps({k: v for k, v in summary.items() if k not in ("by_family", "by_sensor")}, indent=1))
    for key in ("by_family", "by_sensor"):
        for name, v in summary[key].items():
            print(f"{name:10s} room F1 {v['rooms']['f1']:.3f}  IoU {v['matched_mean_iou']:.3f}  "
                  f"door recall {v['doors']['recall']:.3f}  wall-graph F1 {v['wall_graph_rooms']['f1']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
