#!/usr/bin/env python3
"""The robustness benchmark: procedural buildings × sensors × mountings,
scored at the strict tolerance, on the split fixed in robustness/split.yaml.

For every (family, sensor, seed) of the chosen half: simulate the building
(robustness/buildings.py; cached), run ``bevstruct run``'s own path over it
for every detector (the automatic configuration on, no preset), and run the
trivial offline baseline in the same process: a probabilistic Hough over
all the frames' band points accumulated in the map frame (5 cm raster, no
fusion). Then score every map against the sequence's gt.json.

    .venv/bin/python benchmarks/robustness.py --half tune --jobs 2
    .venv/bin/python benchmarks/robustness.py --half held_out --jobs 2 --out results/robustness
    .venv/bin/python benchmarks/robustness.py --half tune --label no_reach_top --set flatten.reach_top_filter=false
    .venv/bin/python benchmarks/robustness.py --compare results/robustness/default results/robustness/no_reach_top
    .venv/bin/python benchmarks/robustness.py --ablations results/robustness/default results/robustness/no_*

Writes OUT/LABEL/runs.csv (one row per sequence × detector) and
OUT/LABEL/matrix.md (strict F1 per family × sensor cell). ``--dask`` runs
the sequences on a local Dask cluster of --jobs processes instead of a
process pool. ``--compare A B`` prints B − A per cell and per family and
sensor (an ablation).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "robustness"))
sys.path.insert(0, str(HERE))
import buildings as bl  # noqa: E402

DETECTORS = ("hough", "lsd", "ransac", "yolo")
BASELINE = "offline-hough"
#: The ground truth's band above the floor [m]: the wall faces a sensor saw
#: between these heights (under the ceiling); a 2D laser's, the faces its
#: plane saw.
GT_BAND_M = (0.3, 2.0)
FIELDS = ("half", "family", "sensor", "seed", "detector", "frames", "f1", "precision", "recall", "distance_error_m",
          "angle_error_deg", "loose_f1", "n_gt", "n_map", "ms_per_frame", "auto",
          "columns_gt", "columns_map", "columns_matched")


def _limit_threads() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM"):
        os.environ[var] = "1"


def load_split() -> Dict[str, Dict[str, List[Any]]]:
    import yaml

    return yaml.safe_load((HERE / "robustness" / "split.yaml").read_text())


# ----------------------------------------------------------------------------- scenes

def simulate(family: str, sensor: str, seed: int, cache: Path) -> Path:
    """The sequence folder of (family, sensor, seed), simulated once."""
    out = cache / f"{family}_{sensor}_s{seed}"
    if (out / "gt.json").is_file():
        return out
    from bevstruct import sim

    if family.startswith("scenario-"):  # one of the project's four, with its own sensor and ground truth
        tmp = out.with_name(out.name + f".tmp{os.getpid()}")
        sim.simulate(family[len("scenario-"):], tmp, seed=seed, sensor=sensor)
        if out.exists():
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.rename(out)
        return out

    b = bl.building(family, seed)
    m = bl.mounting(sensor, seed)
    plan = sim.FloorPlan.from_json(json.dumps(b.plan))
    peds = []
    for k, (a, c) in enumerate(b.people):
        p = sim.Pedestrian()
        p.a_m, p.b_m = np.array(a, float), np.array(c, float)
        p.speed_mps = 0.8 + 0.2 * (k % 4)
        p.phase = (0.37 * k) % 1.0
        peds.append(p)
    plan.pedestrians = peds
    wp = np.asarray(b.waypoints, float)
    length = float(np.linalg.norm(np.diff(np.vstack([wp, wp[:1]]) if b.closed else wp, axis=0), axis=1).sum())
    frames = int(np.clip(length / 0.4, 40, 100))
    poses = sim.trajectory_along([w for w in wp], frames, m.height_m, b.closed)
    poses = bl.tilted(np.asarray(poses), m, seed)
    vis = sim.VisibilityConfig()
    ceiling = float(b.plan["ceiling_height"])
    vis.z_min_m = GT_BAND_M[0] - m.height_m
    if sensor == "laser-2d":  # the faces its one plane saw (tilted, it reaches down to the floor)
        vis.z_min_m = -m.height_m
    vis.z_max_m = min(GT_BAND_M[1], ceiling - 0.2) - m.height_m
    sc = sim._sim.custom_scenario(plan, np.ascontiguousarray(poses), f"{family}-{seed}")
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    sim._sim.simulate_to_disk(sc, bl.lidar_config(m, seed), tmp, vis)
    (tmp / "mounting.json").write_text(json.dumps({"family": family, "sensor": sensor, "seed": seed,
                                                   "height_m": m.height_m, "tilt_deg": [math.degrees(t) for t in m.tilt_rad],
                                                   "noise_m": m.noise_m, "frames": frames}))
    if out.exists():
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    else:
        tmp.rename(out)
    return out


# ----------------------------------------------------------------------------- runs

def _score(map_doc: Any, gt: Path) -> Dict[str, float]:
    from bevstruct import eval as beval

    rep = beval.evaluate(map_doc, gt)
    s, lo = rep.strict.walls, rep.loose.walls
    c = rep.loose.columns  # a column is right within 0.30 m of a true one (the method's tolerance)
    return {"f1": s.f1, "precision": s.precision, "recall": s.recall, "distance_error_m": s.distance_error_m,
            "angle_error_deg": math.degrees(s.angle_error_rad), "loose_f1": lo.f1, "n_gt": s.n_gt, "n_map": s.n_pred,
            "columns_gt": c.n_gt, "columns_map": c.n_pred, "columns_matched": c.n_matched}


def run_detector(ds: Any, detector: str, ac: Any, sets: Dict[str, Any]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """One detector over the whole dataset, as ``bevstruct run`` would, with
    the AutoConfig `ac` of the dataset (None: the plain defaults); returns
    (map.json dict, info)."""
    from bevstruct import config
    from bevstruct.runner import make_pipeline, pipeline_map, pose_arg

    base = None if ac is None else ac.base_config()
    chosen = "" if ac is None else ";".join(f"{c.key}={c.value}" for c in ac.choices)
    cfg = config.load_config(None, overrides={"detector": detector, **sets}, base=base)
    pipe = make_pipeline(cfg)
    times = []
    for i in range(len(ds)):
        f = ds[i]
        t0 = time.perf_counter()
        pipe.process(f.points, pose_arg(f.points, f.pose))
        times.append((time.perf_counter() - t0) * 1e3)
    return pipeline_map(pipe), {"frames": len(ds), "ms_per_frame": float(np.median(times)), "auto": chosen}


def offline_hough(ds: Any, band: Tuple[float, float]) -> Dict[str, Any]:
    """The trivial offline baseline: every frame's points with band[0] ≤ z ≤
    band[1] (levelled sensor frame) in the map frame, then one Hough over
    all of them (offline_baseline.hough_over_points: 5 cm BEV, no fusion)."""
    from offline_baseline import hough_over_points

    chunks = []
    for i in range(len(ds)):
        f = ds[i]
        p = np.asarray(f.points, np.float64)
        if p.shape[1] == 2:
            p = np.hstack([p, np.zeros((len(p), 1))])
        T = np.eye(4) if f.pose is None else np.asarray(f.pose)
        q = p[:, :3] @ T[:3, :3].T  # levelled and rotated: z is the map's up
        keep = (q[:, 2] >= band[0]) & (q[:, 2] <= band[1])
        chunks.append(q[keep, :2] + T[:2, 3])
    return hough_over_points(np.vstack(chunks) if chunks else np.zeros((0, 2)))


def run_sequence(half: str, family: str, sensor: str, seed: int, detectors: Sequence[str], cache: str, auto: bool,
                 sets: Dict[str, Any], baseline: bool, auto_params: Dict[str, Any]) -> List[Dict[str, Any]]:
    _limit_threads()
    from bevstruct import autoconfig

    for k, v in auto_params.items():  # a tuning run's other constants of the automatic configuration
        if not hasattr(autoconfig, k) or not k.isupper():
            raise ValueError(f"--auto {k}: bevstruct.autoconfig has no such constant")
        setattr(autoconfig, k, type(getattr(autoconfig, k))(v))
    from bevstruct.datasets import open_dataset

    seq = simulate(family, sensor, seed, Path(cache))
    ds = open_dataset(seq)
    gt = seq / "gt.json"
    rows = []
    key = {"half": half, "family": family, "sensor": sensor, "seed": seed}
    ac = autoconfig.auto_config(ds) if auto else None  # probed once, as `bevstruct run` does
    for det in detectors:
        m, info = run_detector(ds, det, ac, sets)
        rows.append({**key, "detector": det, **info, **_score(m, gt)})
    if baseline:
        from bevstruct import config

        cfg = config.default_config() if ac is None else ac.base_config()
        t0 = time.perf_counter()
        m = offline_hough(ds, (cfg.flatten.z_min_m, cfg.flatten.z_max_m))
        rows.append({**key, "detector": BASELINE, "frames": len(ds), "ms_per_frame": (time.perf_counter() - t0) * 1e3,
                     "auto": "", **_score(m, gt)})
    return rows


# ----------------------------------------------------------------------------- tables

def _mean(v: Sequence[float]) -> float:
    v = [x for x in v if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.mean(v)) if v else float("nan")


def read_rows(path: Path) -> List[Dict[str, Any]]:
    with open(path / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("f1", "precision", "recall", "distance_error_m", "angle_error_deg", "loose_f1", "ms_per_frame"):
            r[k] = float(r[k]) if r[k] not in ("", "nan", "None") else float("nan")
    return rows


def matrix(rows: List[Dict[str, Any]], metric: str = "f1") -> str:
    dets = [d for d in (*DETECTORS, BASELINE) if any(r["detector"] == d for r in rows)]
    cells = sorted({(r["half"], r["family"], r["sensor"]) for r in rows})
    out = [f"| half | family | sensor | {' | '.join(dets)} | best |", "|" + "---|" * (len(dets) + 4)]
    for half, fam, sen in cells:
        vals = [_mean([r[metric] for r in rows if (r["half"], r["family"], r["sensor"], r["detector"]) ==
                       (half, fam, sen, d)]) for d in dets]
        best = max((v for d, v in zip(dets, vals) if d != BASELINE and not math.isnan(v)), default=float("nan"))
        out.append(f"| {half} | {fam} | {sen} | " + " | ".join(f"{v:.2f}" for v in vals) + f" | {best:.2f} |")
    for half in sorted({c[0] for c in cells}):
        vals = [_mean([r[metric] for r in rows if r["half"] == half and r["detector"] == d]) for d in dets]
        out.append(f"| {half} | **mean** | | " + " | ".join(f"**{v:.2f}**" for v in vals) + " | |")
    return "\n".join(out)


def errors(rows: List[Dict[str, Any]]) -> str:
    dets = [d for d in (*DETECTORS, BASELINE) if any(r["detector"] == d for r in rows)]
    out = ["| half | detector | strict F1 | P | R | distance error [cm] | angle error [deg] | ms/frame | columns P / R |",
           "|---|---|---|---|---|---|---|---|---|"]
    for half in sorted({r["half"] for r in rows}):
        for d in dets:
            rs = [r for r in rows if r["half"] == half and r["detector"] == d]
            out.append(f"| {half} | {d} | {_mean([r['f1'] for r in rs]):.3f} | {_mean([r['precision'] for r in rs]):.3f} | "
                       f"{_mean([r['recall'] for r in rs]):.3f} | {100 * _mean([r['distance_error_m'] for r in rs]):.1f} | "
                       f"{_mean([r['angle_error_deg'] for r in rs]):.2f} | "
                       f"{float(np.median([r['ms_per_frame'] for r in rs])):.1f} | {_column_pr(rs)} |")
    return "\n".join(out)


def _column_pr(rows: Sequence[Dict[str, Any]]) -> str:
    """Column precision / recall over the rows (sums; within 0.30 m); '' for rows written without them."""
    try:
        gt, mp, ok = (sum(int(r[k]) for r in rows) for k in ("columns_gt", "columns_map", "columns_matched"))
    except (KeyError, ValueError):
        return ""
    return f"{ok / mp if mp else 1.0:.2f} / {ok / gt if gt else 1.0:.2f} ({mp} mapped, {gt} true)"


def compare(a: Path, b: Path) -> str:
    ra, rb = read_rows(a), read_rows(b)
    key = lambda r: (r["half"], r["family"], r["sensor"], r["seed"], r["detector"])  # noqa: E731
    ia = {key(r): r for r in ra}
    pairs = [(ia[key(r)], r) for r in rb if key(r) in ia and r["detector"] != BASELINE]
    out = [f"{b.name} - {a.name}, strict F1, mean over detectors and seeds ({len(pairs)} runs)", ""]
    for by in ("family", "sensor", "detector"):
        out.append(f"| {by} | {a.name} | {b.name} | delta | worse runs |")
        out.append("|---|---|---|---|---|")
        for v in sorted({p[0][by] for p in pairs}):
            ps = [p for p in pairs if p[0][by] == v]
            fa, fb = _mean([p[0]["f1"] for p in ps]), _mean([p[1]["f1"] for p in ps])
            worse = sum(1 for p in ps if p[1]["f1"] < p[0]["f1"] - 0.02)
            out.append(f"| {v} | {fa:.3f} | {fb:.3f} | {fb - fa:+.3f} | {worse}/{len(ps)} |")
        out.append("")
    fa, fb = _mean([p[0]["f1"] for p in pairs]), _mean([p[1]["f1"] for p in pairs])
    out.append(f"all: {fa:.3f} -> {fb:.3f} ({fb - fa:+.3f})")
    return "\n".join(out)


def ablation_table(base: Path, others: Sequence[Path]) -> str:
    """One row per ablation run: strict F1 of it minus `base`, mean over
    detectors and seeds, per family and per sensor, and over all."""
    rb = [r for r in read_rows(base) if r["detector"] != BASELINE]
    key = lambda r: (r["half"], r["family"], r["sensor"], r["seed"], r["detector"])  # noqa: E731
    ib = {key(r): r for r in rb}
    fams = sorted({r["family"] for r in rb})
    sens = sorted({r["sensor"] for r in rb})
    out = [f"| run (vs {base.name}) | " + " | ".join(fams + sens) + " | all |",
           "|---|" + "---|" * (len(fams) + len(sens) + 1)]
    for o in others:
        pairs = [(ib[key(r)], r) for r in read_rows(o) if key(r) in ib]
        cells = []
        for by, vals in (("family", fams), ("sensor", sens)):
            for v in vals:
                ps = [p for p in pairs if p[0][by] == v]
                cells.append(f"{_mean([p[1]['f1'] - p[0]['f1'] for p in ps]):+.3f}" if ps else "")
        cells.append(f"{_mean([p[1]['f1'] - p[0]['f1'] for p in pairs]):+.3f}")
        out.append(f"| {o.name} | " + " | ".join(cells) + " |")
    return "\n".join(out)


# ----------------------------------------------------------------------------- main

def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--half", choices=("tune", "held_out", "both"), default="tune")
    ap.add_argument("--families", nargs="*", help="only these families of the half")
    ap.add_argument("--sensors", nargs="*", help="only these sensors of the half")
    ap.add_argument("--seeds", nargs="*", type=int, help="only these seeds of the half")
    ap.add_argument("--detectors", nargs="*", default=list(DETECTORS), choices=DETECTORS)
    ap.add_argument("--no-baseline", action="store_true", help="skip the offline Hough baseline")
    ap.add_argument("--no-auto", action="store_true", help="the plain defaults, without the automatic configuration")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    ap.add_argument("--auto", action="append", default=[], metavar="NAME=VALUE",
                    help="set a constant of bevstruct.autoconfig (tuning runs), e.g. BAND_ABOVE_FLOOR_M=[0.8,2.3]")
    ap.add_argument("--label", default="default", help="name of this run's folder under --out")
    ap.add_argument("--out", default="results/robustness")
    ap.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2)))
    ap.add_argument("--dask", action="store_true", help="run on a local Dask cluster of --jobs processes")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="print B - A of two finished runs and exit")
    ap.add_argument("--ablations", nargs="+", metavar="RUN",
                    help="print the ablation table of finished runs against the first and exit")
    args = ap.parse_args(argv)
    if args.compare:
        print(compare(Path(args.compare[0]), Path(args.compare[1])))
        return 0
    if args.ablations:
        print(ablation_table(Path(args.ablations[0]), [Path(p) for p in args.ablations[1:]]))
        return 0
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    import yaml

    def pairs(items: Sequence[str], flag: str) -> Dict[str, Any]:
        out = {}
        for it in items:
            if "=" not in it:
                ap.error(f"{flag} {it!r}: expected KEY=VALUE")
            k, v = it.split("=", 1)
            out[k] = yaml.safe_load(v)
        return out

    sets, auto_params = pairs(args.set, "--set"), pairs(args.auto, "--auto")
    split = load_split()
    halves = ("tune", "held_out") if args.half == "both" else (args.half,)
    jobs = []
    for h in halves:
        s = split[h]
        for fam in s["families"]:
            for sen in s["sensors"]:
                for seed in s["seeds"]:
                    if ((args.families and fam not in args.families) or (args.sensors and sen not in args.sensors)
                            or (args.seeds and seed not in args.seeds)):
                        continue
                    jobs.append((h, fam, sen, seed))
        for sc in s.get("scenarios", []):
            for seed in s.get("scenario_seeds", [0]):
                fam = f"scenario-{sc}"
                if (args.families and fam not in args.families) or (args.sensors and "os2-64" not in args.sensors):
                    continue
                jobs.append((h, fam, "os2-64", seed))
    if not jobs:
        ap.error("no (family, sensor, seed) of the split matches the filters")
    out = Path(args.out) / args.label
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(args.out) / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    call = [(h, f, s, sd, tuple(args.detectors), str(cache), not args.no_auto, sets, not args.no_baseline, auto_params)
            for h, f, s, sd in jobs]
    print(f"{len(jobs)} sequences x {len(args.detectors)} detectors, {args.jobs} jobs -> {out}", flush=True)
    t0 = time.perf_counter()
    rows: List[Dict[str, Any]] = []
    if args.dask:
        import dask
        from dask.distributed import Client, LocalCluster

        with LocalCluster(n_workers=args.jobs, threads_per_worker=1, processes=True) as cl, Client(cl):
            parts = dask.compute(*[dask.delayed(run_sequence)(*c) for c in call])
        for p in parts:
            rows += p
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as ex:
            futs = {ex.submit(run_sequence, *c): c for c in call}
            for k, fu in enumerate(as_completed(futs), 1):
                part = fu.result()
                rows += part
                c = futs[fu]
                best = max(r["f1"] for r in part if r["detector"] != BASELINE)
                print(f"[{k}/{len(call)}] {c[1]} {c[2]} s{c[3]}: best F1 {best:.2f} "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)
    rows.sort(key=lambda r: (r["half"], r["family"], r["sensor"], r["seed"], r["detector"]))
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in FIELDS})
    text = (f"# Robustness: {args.label}\n\nstrict F1 per cell (mean over seeds)\n\n{matrix(rows)}\n\n"
            f"{errors(rows)}\n")
    (out / "matrix.md").write_text(text)
    print(text)
    print(f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
