#!/usr/bin/env python3
"""The per-stage latency breakdown.

For each detector on the garage scenario, on 1 and on 2 threads: run the
whole pipeline with poses, take the per-frame stage timings that the
pipeline reports (flatten, bev, detector, local fusion, global fusion), and
report the median and p95 per stage and of the frame, the CPU % (process CPU
time / wall time of the frame loop), the peak RSS of the process and the time
of the one final Pipeline.map() (the output stages, rooms included, which run
when a map is asked for, not per frame).

Each (detector, threads) runs in its own process, pinned to `threads` cores
(sched_setaffinity) with the thread pools capped, so RSS and CPU are its own.
The first --warmup frames are not counted.

    .venv/bin/python benchmarks/latency_breakdown.py --frames 60 --out results/latency

Writes OUT/latency.csv, OUT/latency.md and OUT/latency_breakdown.png (stacked
bars of the stage medians against the 100 ms line of 10 Hz).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy_common as ac  # noqa: E402

#: Targets on one thread: frame median [ms].
TARGET_MS = {"hough": 15.0, "ransac": 20.0, "lsd": 40.0, "yolo": 60.0}
TARGET_FUSION_FRACTION = 0.05
TARGET_YOLO_RSS_MB = 200.0


def worker(a: argparse.Namespace) -> int:
    """One (detector, threads) measurement; prints one JSON line."""
    n = a.threads
    try:
        os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:n]))
    except (AttributeError, OSError):
        pass
    ac.limit_threads(n)
    rss_before_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    overrides = {"threads": n} if a.threads_key else {}
    for kv in a.set:  # A/B of a config change in the same run (e.g. height.enabled=false)
        k, v = kv.split("=", 1)
        overrides[k] = ac.parse_value(v)
    run = ac.run_pipeline(Path(a.seq), a.detector, a.frames, overrides or None)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    t = run.timings[a.warmup:] if len(run.timings) > a.warmup else run.timings
    rec: Dict[str, Any] = {"detector": a.detector, "threads": n, "frames": len(t)}
    for s in ac.STAGES + ("total",):
        vals = [f[s] for f in t]
        rec[f"{s}_median_ms"] = ac.percentile(vals, 50)
        rec[f"{s}_p95_ms"] = ac.percentile(vals, 95)
    fusion = [f["local_fusion"] + f["global_fusion"] + f["height"] for f in t]
    totals = [f["total"] for f in t]
    # Median based, so that a frame pre-empted by another process on a shared
    # machine does not decide the ratio.
    rec["fusion_fraction"] = ac.percentile(fusion, 50) / max(1e-12, ac.percentile(totals, 50))
    rec["fusion_fraction_of_sums"] = sum(fusion) / max(1e-12, sum(totals))
    rec["cpu_percent"] = 100.0 * run.cpu_s / max(1e-12, run.wall_s)
    rec["loop_ms_per_frame"] = 1000.0 * run.wall_s / max(1, run.frames)
    # Process CPU time per frame (all frames, all threads): close to the
    # uncontended latency of a one-thread run even when the machine is shared.
    rec["cpu_ms_per_frame"] = 1000.0 * run.cpu_s / max(1, run.frames)
    rec["load_average_1min"] = os.getloadavg()[0]
    rec["peak_rss_mb"] = usage.ru_maxrss / 1024.0
    rec["map_ms"] = run.map_ms
    rec["rss_before_pipeline_mb"] = rss_before_kb / 1024.0
    print("RESULT " + json.dumps(rec), flush=True)
    return 0


def plot(recs: List[Dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"flatten": "#4c72b0", "bev": "#55a868", "detector": "#c44e52", "local_fusion": "#8172b2",
               "global_fusion": "#ccb974", "height": "#64b5cd", "free_space": "#8c8c8c"}
    labels = [f"{r['detector']}\n{r['threads']} thr" for r in recs]
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(recs)), 4.5))
    bottom = [0.0] * len(recs)
    for s in ac.STAGES:
        vals = [r[f"{s}_median_ms"] for r in recs]
        ax.bar(labels, vals, bottom=bottom, color=colours[s], label=s.replace("_", " "))
        bottom = [b + v for b, v in zip(bottom, vals)]
    for i, r in enumerate(recs):
        ax.plot([i - 0.4, i + 0.4], [r["total_p95_ms"]] * 2, color="k", lw=1, ls=":")
        tgt = TARGET_MS.get(r["detector"])
        if tgt is not None and r["threads"] == 1:
            ax.plot([i - 0.45, i + 0.45], [tgt] * 2, color="#e377c2", lw=2, ls="--")
        ax.plot([i], [r["cpu_ms_per_frame"]], marker="x", color="k", ms=7)
    ax.axhline(100.0, color="k", lw=1.5)
    ax.text(len(recs) - 0.5, 101, "100 ms (10 Hz)", ha="right", va="bottom", fontsize=8)
    ax.set_ylabel("median per frame [ms]")
    ax.set_title("Garage: stage medians (stacked)\ndotted = frame p95, pink dashed = 1-thread target, x = CPU ms/frame",
                 fontsize=9)
    ax.set_ylim(0, max(110.0, 1.1 * max(r["total_p95_ms"] for r in recs)))
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_md(recs: List[Dict[str, Any]], out: Path, frames: int, warmup: int) -> str:
    lines = [f"Garage, seed 0, {frames} frames ({warmup} warm-up frames not counted); wall-clock medians [p95] "
             f"in ms as the pipeline reports them; CPU ms/frame = process CPU time / frames; load = 1-min load "
             f"average of the machine during the run.", ""]
    lines.append("| Detector | Threads | Flatten | BEV | Detector | Local fusion | Global fusion | Height | Free space | "
                 "**Frame** | Fusion % | CPU % | CPU ms/frame | Peak RSS [MB] | Load | map() [ms] |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in recs:
        cells = [f"{r[f'{s}_median_ms']:.2f} [{r[f'{s}_p95_ms']:.2f}]" for s in ac.STAGES]
        lines.append(f"| {r['detector']} | {r['threads']} | " + " | ".join(cells) +
                     f" | **{r['total_median_ms']:.2f}** [{r['total_p95_ms']:.2f}] | "
                     f"{100 * r['fusion_fraction']:.1f} | {r['cpu_percent']:.0f} | {r['cpu_ms_per_frame']:.1f} | "
                     f"{r['peak_rss_mb']:.0f} | {r['load_average_1min']:.1f} | {r['map_ms']:.1f} |")
    lines += ["", "**Targets (one thread)**", ""]
    by = {(r["detector"], r["threads"]): r for r in recs}
    for det, tgt in TARGET_MS.items():
        r = by.get((det, 1))
        if r is None:
            lines.append(f"- {det}: not measured")
            continue
        ok = r["total_median_ms"] <= tgt
        lines.append(f"- {det} ≤ {tgt:.0f} ms: {r['total_median_ms']:.2f} ms median ({'met' if ok else 'NOT met'}); "
                     f"fusion {100 * r['fusion_fraction']:.1f} % of the frame "
                     f"({'met' if r['fusion_fraction'] < TARGET_FUSION_FRACTION else 'NOT met'})")
    r = by.get(("yolo", 1))
    if r is not None:
        lines.append(f"- YOLO peak RSS ≤ {TARGET_YOLO_RSS_MB:.0f} MB: {r['peak_rss_mb']:.0f} MB "
                     f"({'met' if r['peak_rss_mb'] <= TARGET_YOLO_RSS_MB else 'NOT met'}; the Python process "
                     f"before the pipeline: {r['rss_before_pipeline_mb']:.0f} MB)")
    for det in TARGET_MS:
        r1, r2 = by.get((det, 1)), by.get((det, 2))
        if r1 and r2:
            lines.append(f"- {det}: 2 threads vs 1: ×{r1['total_median_ms'] / max(1e-9, r2['total_median_ms']):.2f} "
                         f"speed-up of the frame median")
    md = "\n".join(lines) + "\n"
    (out / "latency.md").write_text(md)
    return md


def main(argv: List[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--detectors", nargs="+", default=list(ac.DETECTORS), choices=ac.DETECTORS)
    ap.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--scenario", default="garage", choices=ac.SCENARIOS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ac.ROOT / "results" / "latency")
    ap.add_argument("--threads-key", action="store_true",
                    help="also pass {'threads': N} as a pipeline config override")
    ap.add_argument("--set", nargs="*", default=[], help="config overrides KEY=VALUE for every run")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--detector", help=argparse.SUPPRESS)
    ap.add_argument("--seq", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        a.threads = a.threads[0]
        return worker(a)
    a.out.mkdir(parents=True, exist_ok=True)
    seq = ac.simulate_sequence(a.scenario, a.seed, a.frames, a.out / "sequences")
    recs = []
    t0 = time.perf_counter()
    for det in a.detectors:
        for n in a.threads:
            cmd = [sys.executable, __file__, "--worker", "--detector", det, "--threads", str(n), "--seq", str(seq),
                   "--frames", str(a.frames), "--warmup", str(a.warmup)] + (["--threads-key"] if a.threads_key else []) + \
                  (["--set", *a.set] if a.set else [])
            p = subprocess.run(cmd, capture_output=True, text=True)
            line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
            if p.returncode != 0 or not line:
                print(f"{det} / {n} threads failed:\n{p.stderr[-2000:]}", file=sys.stderr)
                continue
            rec = json.loads(line[-1][len("RESULT "):])
            recs.append(rec)
            print(f"{det:<6} {n} thr: frame median {rec['total_median_ms']:.2f} ms p95 {rec['total_p95_ms']:.2f} "
                  f"CPU {rec['cpu_percent']:.0f}% RSS {rec['peak_rss_mb']:.0f} MB", flush=True)
    if not recs:
        return 1
    with open(a.out / "latency.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(recs[0].keys()))
        w.writeheader()
        w.writerows(recs)
    md = write_md(recs, a.out, a.frames, a.warmup)
    plot(recs, a.out / "latency_breakdown.png")
    print(md)
    print(f"wrote {a.out}/latency.md, latency.csv, latency_breakdown.png in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
