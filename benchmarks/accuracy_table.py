#!/usr/bin/env python3
"""The four-scenario accuracy table.

For every scenario × detector × seed: simulate the scenario (cached), run the
whole pipeline with the ground-truth poses, score the final map against
gt.json with bevstruct.eval at both tolerances, and write

  OUT/runs.csv               one row per (scenario, detector, seed)
  OUT/accuracy_table.csv     F1 mean ± std per scenario × detector, with the paper's F1
  OUT/accuracy_table.md      the same as markdown, plus P/R/errors and the targets
  OUT/accuracy_<scenario>.png  map over GT (seed 0), one panel per detector
  OUT/maps/<scenario>_<detector>_s<seed>.json  every final map

    .venv/bin/python benchmarks/accuracy_table.py --seeds 0 1 2 --jobs 2 --out results/accuracy

(--frames N spreads N frames over each trajectory; the default 0 takes every
frame of the scenario's own trajectory.)

Parallel over (scenario, seed) in --jobs processes, one thread each.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy_common as ac  # noqa: E402

TOLERANCES = ("loose", "strict")
METRICS = ("f1", "precision", "recall", "distance_error_m", "angle_error_deg")


def _row(scenario: str, detector: str, seed: int, frames: int, report: Any, wall_s: float) -> Dict[str, Any]:
    row: Dict[str, Any] = {"scenario": scenario, "detector": detector, "seed": seed, "frames": frames,
                           "runtime_s": round(wall_s, 3)}
    for tol in TOLERANCES:
        w, c = report[tol].walls, report[tol].columns
        row[f"{tol}_f1"] = w.f1
        row[f"{tol}_precision"] = w.precision
        row[f"{tol}_recall"] = w.recall
        row[f"{tol}_distance_error_m"] = w.distance_error_m
        row[f"{tol}_angle_error_deg"] = math.degrees(w.angle_error_rad)
        row[f"{tol}_column_precision"] = c.precision
        row[f"{tol}_column_recall"] = c.recall
    row["n_gt_walls"] = report["loose"].walls.n_gt
    row["n_map_walls"] = report["loose"].walls.n_pred
    return row


FP_CLASSES = ("wall", "clutter", "column", "phantom", "duplicate")


def _rect_distance(p: np.ndarray, center: Sequence[float], size: Sequence[float], yaw: float) -> np.ndarray:
    """Distance of points p (N, 2) to a filled rectangle (0 inside)."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    d = p - np.asarray(center, dtype=float)
    local = np.stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]], axis=1)
    q = np.abs(local) - 0.5 * np.asarray(size, dtype=float)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1)


def fp_breakdown(report: Any, plan: Dict[str, Any], tol: str = "loose", step_m: float = 0.05) -> Dict[str, float]:
    """Where the map length that is not credited to ground truth lies [m]:
    'wall' = within 0.15 m of a wall prism of the floor plan (a wall face the
    ground truth does not list, e.g. seen only through glass reflections or
    outside the z band), 'clutter' = within 0.30 m of furniture or a vehicle,
    'column' = within 0.30 m of a column, 'phantom' = none of these (glass
    reflections and other artefacts), 'duplicate' = over ground truth already
    credited to another map wall."""
    r = report[tol]
    walls = report.prediction.walls
    out = {k: 0.0 for k in FP_CLASSES}
    out["duplicate"] = float(r.walls.duplicate_pred_length_m)
    ok = np.concatenate([r.detail["pred_matched"], r.detail["pred_duplicate"]]).reshape(-1, 3)
    from bevstruct import eval as bev

    unmatched = bev._complement(walls, ok)
    if len(unmatched) == 0:
        return out
    pts, wts = [], []
    for w, s0, s1 in unmatched:
        x1, y1, x2, y2 = walls[int(w)]
        L = math.hypot(x2 - x1, y2 - y1)
        n = max(1, math.ceil((s1 - s0) / step_m))
        t = np.array([x2 - x1, y2 - y1]) / L
        ss = s0 + (np.arange(n) + 0.5) * (s1 - s0) / n
        pts.append(np.array([x1, y1]) + ss[:, None] * t)
        wts.append(np.full(n, (s1 - s0) / n))
    P, W = np.concatenate(pts), np.concatenate(wts)
    inf = np.full(len(P), np.inf)
    d_wall, d_box, d_col = inf.copy(), inf.copy(), inf.copy()
    for wl in plan.get("walls", []):
        (x1, y1), (x2, y2) = wl["p1"], wl["p2"]
        L = math.hypot(x2 - x1, y2 - y1)
        if L <= 0:
            continue
        d_wall = np.minimum(d_wall, _rect_distance(P, ((x1 + x2) / 2, (y1 + y2) / 2), (L, wl.get("thickness", 0.0)),
                                                   math.atan2(y2 - y1, x2 - x1)))
    for b in plan.get("boxes", []):
        d_box = np.minimum(d_box, _rect_distance(P, b["center"], b["size"], b.get("yaw", 0.0)))
    for c in plan.get("columns", []):
        d_col = np.minimum(d_col, np.linalg.norm(P - np.asarray(c["center"]), axis=1) - c["radius"] * math.sqrt(2))
    cls = np.where(d_wall <= 0.15, 0, np.where(d_box <= 0.30, 1, np.where(d_col <= 0.30, 2, 3)))
    for i, k in enumerate(("wall", "clutter", "column", "phantom")):
        out[k] = float(W[cls == i].sum())
    return out


def run_group(args: Dict[str, Any]) -> List[Dict[str, Any]]:
    """One (scenario, seed): simulate once, then every detector."""
    ac.limit_threads(1)
    from bevstruct import eval as bev

    scenario, seed, frames, detectors, out = (args["scenario"], args["seed"], args["frames"], args["detectors"],
                                              Path(args["out"]))
    seq = ac.simulate_sequence(scenario, seed, frames, out / "sequences")
    rows = []
    for det in detectors:
        t0 = time.perf_counter()
        try:
            run = ac.run_pipeline(seq, det, overrides=args.get("overrides") or None)
        except Exception as e:  # a detector this build lacks: a row that says so
            print(f"  {scenario:<10} {det:<6} seed {seed}: FAILED: {e}", flush=True)
            rows.append({"scenario": scenario, "detector": det, "seed": seed, "frames": 0, "error": str(e)})
            continue
        report = bev.evaluate(run.map_doc, seq / "gt.json")
        (out / "maps").mkdir(parents=True, exist_ok=True)
        (out / "maps" / f"{scenario}_{det}_s{seed}.json").write_text(json.dumps(run.map_doc))
        rows.append(_row(scenario, det, seed, run.frames, report, time.perf_counter() - t0))
        plan_path = seq / "plan.json"
        if plan_path.is_file():
            fp = fp_breakdown(report, json.loads(plan_path.read_text()))
            total = max(1e-12, report["loose"].walls.pred_length_m)
            rows[-1].update({f"fp_{k}_share": v / total for k, v in fp.items()})
        print(f"  {scenario:<10} {det:<6} seed {seed}: F1 {rows[-1]['loose_f1']:.3f} (strict "
              f"{rows[-1]['strict_f1']:.3f}) in {rows[-1]['runtime_s']:.1f} s", flush=True)
    return rows


def _mean_std(vals: Sequence[float]) -> tuple:
    v = [x for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    if not v:
        return float("nan"), float("nan")
    m = sum(v) / len(v)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
    return m, s


def aggregate(rows: List[Dict[str, Any]], scenarios: Sequence[str], detectors: Sequence[str]) -> Dict[tuple, Dict]:
    agg = {}
    for sc in scenarios:
        for det in detectors:
            rs = [r for r in rows if r["scenario"] == sc and r["detector"] == det and not r.get("error")]
            if not rs:
                continue
            a = {"n": len(rs)}
            for tol in TOLERANCES:
                for k in METRICS + ("column_precision", "column_recall"):
                    a[f"{tol}_{k}"] = _mean_std([r[f"{tol}_{k}"] for r in rs])
            for k in FP_CLASSES:
                a[f"fp_{k}_share"] = _mean_std([r.get(f"fp_{k}_share") for r in rs])
            agg[(sc, det)] = a
    return agg


def write_table(agg: Dict[tuple, Dict], scenarios: Sequence[str], detectors: Sequence[str], out: Path,
                frames: Any, seeds: Sequence[int], elapsed_s: float) -> str:
    # CSV: long form, one line per scenario × detector.
    with open(out / "accuracy_table.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["scenario", "detector", "seeds"]
        for tol in TOLERANCES:
            for k in METRICS + ("column_precision", "column_recall"):
                head += [f"{tol}_{k}_mean", f"{tol}_{k}_std"]
        head.append("paper_f1")
        w.writerow(head)
        for (sc, det), a in agg.items():
            line = [sc, det, a["n"]]
            for tol in TOLERANCES:
                for k in METRICS + ("column_precision", "column_recall"):
                    line += [f"{a[f'{tol}_{k}'][0]:.4f}", f"{a[f'{tol}_{k}'][1]:.4f}"]
            line.append(ac.PAPER_F1.get(det, {}).get(sc, ""))
            w.writerow(line)

    def cell(sc: str, det: str, key: str, fmt: str = "{:.2f}") -> str:
        a = agg.get((sc, det))
        if a is None:
            return "–"
        m, s = a[key]
        if math.isnan(m):
            return "n/a"
        return (fmt + " ± " + fmt).format(m, s)

    names = {"garage": "Garage", "corridor": "Corridor", "laboratory": "Laboratory", "hallway": "Classroom hallway"}
    lines = [f"Frames per sequence: {frames}; seeds: {', '.join(map(str, seeds))}; "
             f"wall time {elapsed_s / 60:.1f} min.", ""]
    for tol, label in (("loose", "0.30 m / 5° (the method's tolerance)"), ("strict", "0.10 m / 2°")):
        lines += [f"**Wall F1, mean ± std over seeds, at {label}** (paper's F1 in brackets)", ""]
        lines.append("| Detector | " + " | ".join(names[s] for s in scenarios) + " |")
        lines.append("|---" * (len(scenarios) + 1) + "|")
        for det in detectors:
            cells = []
            for sc in scenarios:
                c = cell(sc, det, f"{tol}_f1")
                p = ac.PAPER_F1.get(det, {}).get(sc)
                cells.append(f"{c} [{p:.2f}]" if p is not None else c)
            lines.append(f"| {det} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["**Precision / recall / distance error [m] / angle error [°] at 0.30 m / 5° (means over seeds)**", ""]
    lines.append("| Scenario | Detector | Precision | Recall | Distance [m] | Angle [°] | Column P | Column R |")
    lines.append("|---|---|---|---|---|---|---|---|")
    for sc in scenarios:
        for det in detectors:
            a = agg.get((sc, det))
            if a is None:
                continue
            f = lambda k, d=2: ("n/a" if math.isnan(a[f"loose_{k}"][0]) else f"{a[f'loose_{k}'][0]:.{d}f}")  # noqa: E731
            lines.append(f"| {names[sc]} | {det} | {f('precision')} | {f('recall')} | {f('distance_error_m', 3)} | "
                         f"{f('angle_error_deg')} | {f('column_precision')} | {f('column_recall')} |")
    lines.append("")
    lines += ["**Where the map length not credited to ground truth lies** (share of the map's wall length, "
              "loose tolerance, means over seeds): *wall* = on a wall of the floor plan that the ground truth "
              "does not list; *clutter* = on furniture or vehicles; *column* = on a column; *phantom* = "
              "none of these (glass reflections); *duplicate* = over ground truth credited to another map wall.", ""]
    lines.append("| Scenario | Detector | 1 − precision | wall | clutter | column | phantom | duplicate |")
    lines.append("|---|---|---|---|---|---|---|---|")
    for sc in scenarios:
        for det in detectors:
            a = agg.get((sc, det))
            if a is None or math.isnan(a["fp_clutter_share"][0]):
                continue
            lines.append(f"| {names[sc]} | {det} | {1 - a['loose_precision'][0]:.2f} | " +
                         " | ".join(f"{a[f'fp_{k}_share'][0]:.2f}" for k in FP_CLASSES) + " |")
    lines.append("")
    # Targets: best detector ≥ 0.90 in every scenario, every detector ≥ 0.75 (loose F1).
    lines += ["**Targets** (loose F1 means): best detector ≥ 0.90 per scenario; every detector ≥ 0.75.", ""]
    for sc in scenarios:
        vals = {det: agg[(sc, det)]["loose_f1"][0] for det in detectors if (sc, det) in agg}
        if not vals:
            continue
        best = max(vals, key=lambda d: vals[d])
        short = [f"{d} {v:.2f}" for d, v in vals.items() if v < 0.75]
        lines.append(f"- {names[sc]}: best {best} {vals[best]:.2f} ({'met' if vals[best] >= 0.90 else 'NOT met'}); "
                     f"below 0.75: {', '.join(short) if short else 'none'}")
    md = "\n".join(lines) + "\n"
    (out / "accuracy_table.md").write_text(md)
    return md


def draw_pictures(out: Path, scenarios: Sequence[str], detectors: Sequence[str], seed: int) -> List[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bevstruct import eval as bev

    paths = []
    for sc in scenarios:
        seqs = sorted((out / "sequences").glob(f"{sc}_s{seed}_f*"))
        if not seqs:
            continue
        n = len(detectors)
        cols = 2 if n > 1 else 1
        rows_ = math.ceil(n / cols)
        fig, axes = plt.subplots(rows_, cols, figsize=(7 * cols, 5 * rows_), squeeze=False)
        for ax, det in zip(axes.flat, detectors):
            mp = out / "maps" / f"{sc}_{det}_s{seed}.json"
            if not mp.is_file():
                ax.set_axis_off()
                continue
            rep = bev.evaluate(mp, seqs[-1] / "gt.json")
            w = rep.loose.walls
            bev.plot_evaluation(rep, "loose", ax=ax,
                                title=f"{sc} / {det} (seed {seed}): F1 {w.f1:.2f}  P {w.precision:.2f}  R {w.recall:.2f}")
        for ax in list(axes.flat)[n:]:
            ax.set_axis_off()
        fig.tight_layout()
        p = out / f"accuracy_{sc}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths


def main(argv: List[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=list(ac.SCENARIOS), choices=ac.SCENARIOS)
    ap.add_argument("--detectors", nargs="+", default=list(ac.DETECTORS), choices=ac.DETECTORS)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--frames", type=int, default=0,
                    help="frames per sequence, spread over the whole trajectory (0: the scenario's own count)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel processes (one thread each)")
    ap.add_argument("--out", type=Path, default=ac.ROOT / "results" / "accuracy")
    ap.add_argument("--no-pictures", action="store_true")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="config overrides (dotted keys, after the benchmark's own), e.g. post.clutter.corner_gap_m=0")
    a = ap.parse_args(argv)
    overrides: Dict[str, Any] = {}
    for kv in a.set:
        if "=" not in kv:
            ap.error(f"--set expects KEY=VALUE, got {kv!r}")
        k, v = kv.split("=", 1)
        overrides[k] = ac.parse_value(v)
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    groups = [{"scenario": sc, "seed": s, "frames": a.frames, "detectors": a.detectors, "out": str(a.out),
               "overrides": overrides}
              for sc in a.scenarios for s in a.seeds]
    rows: List[Dict[str, Any]] = []
    if a.jobs > 1:
        # One single-use spawned process per (scenario, seed, detector), driven
        # from `jobs` threads: a crash of one pipeline costs only its own row.
        tasks = [dict(g, detectors=[d]) for g in groups for d in g["detectors"]]

        def isolated(task: Dict[str, Any]) -> List[Dict[str, Any]]:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as ex:
                try:
                    return ex.submit(run_group, task).result()
                except Exception as e:
                    d = task["detectors"][0]
                    print(f"  {task['scenario']:<10} {d:<6} seed {task['seed']}: worker FAILED: {e!r}", flush=True)
                    return [{"scenario": task["scenario"], "detector": d, "seed": task["seed"], "frames": 0,
                             "error": repr(e)}]

        # Simulate every sequence first (cheap, and no two tasks race on one).
        for g in groups:
            ac.simulate_sequence(g["scenario"], g["seed"], g["frames"], a.out / "sequences")
        with ThreadPoolExecutor(max_workers=a.jobs) as tp:
            for r in tp.map(isolated, tasks):
                rows += r
    else:
        for g in groups:
            rows += run_group(g)
    fields: List[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(a.out / "runs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    agg = aggregate(rows, a.scenarios, a.detectors)
    ok = [r for r in rows if not r.get("error")]
    frames_desc = ", ".join(f"{sc} {max([r['frames'] for r in ok if r['scenario'] == sc] or [0])}" for sc in a.scenarios)
    if overrides:
        frames_desc += "; config overrides: " + ", ".join(f"{k}={v}" for k, v in overrides.items())
    md = write_table(agg, a.scenarios, a.detectors, a.out, frames_desc, a.seeds, time.perf_counter() - t0)
    if not a.no_pictures:
        draw_pictures(a.out, a.scenarios, a.detectors, a.seeds[0])
    print(md)
    print(f"wrote {a.out}/accuracy_table.md, .csv, runs.csv and pictures in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
