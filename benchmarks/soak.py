"""Soak benchmark: many frames streamed through the whole Pipeline,
with pedestrians and glass (the simulated hallway), watching memory, map size
and id stability.

    PYTHONPATH=<dir of built bevstruct/> .venv/bin/python benchmarks/soak.py --frames 20000

The scenario's trajectory is simulated once (``--distinct`` scans spread over
it, each at its own time so the pedestrians walk) and then looped, frame after
frame with its true pose, for ``--frames`` frames: the sensor keeps driving the
same loop, so a healthy mapper's memory, map size and set of confirmed ids must
plateau. Checked after ``--warmup`` frames:

* peak RSS after warm-up (the resident set sampled every 50 frames; the
  process-lifetime ru_maxrss is reported too, but it includes the simulation)
  exceeds the RSS at the end of warm-up by at most ``--rss-tolerance`` (5 %);
* the map (confirmed + candidate walls and columns) stays bounded: its size
  never exceeds ``--map-factor`` times its size at the end of warm-up;
* ids are stable: the confirmed wall ids alive at the end of warm-up are still
  alive at the end (reported as a fraction), and the highest id ever issued
  grows by at most a few per loop (churn per 1000 frames is reported).

The alternative a user would pick, restarting the mapper every loop, is not a
soak; instead the script reports the per-frame cost at the start and at the
end (a mapper whose work grows with time shows it there). Prints a table at
checkpoints and a JSON summary (``--json PATH`` writes it). Exit status 1 when
a check fails.
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from typing import Any, Dict, List

import numpy as np


def rss_now_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def rss_peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def simulate(scenario: str, distinct: int, seed: int):
    import bevstruct._core as c

    sc = c.sim.make_scenario(scenario, seed=seed)
    sim = c.sim.LidarSimulator()
    n = len(sc.poses)
    idx = np.linspace(0, n - 1, min(distinct, n)).round().astype(int)
    frames = []
    for i in idx:
        s = sim.scan(sc.scene, sc.poses[int(i)], sc.time_s(int(i)), int(i))
        frames.append((np.ascontiguousarray(s["points"][:, :3]), np.asarray(sc.poses[int(i)])))
    return frames, len(sc.plan.pedestrians)


def main(argv: List[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=20000, help="frames to stream (default 20000)")
    ap.add_argument("--warmup", type=int, default=0, help="warm-up frames (default: 5 loops or frames/10)")
    ap.add_argument("--distinct", type=int, default=40, help="distinct simulated scans looped (default 40)")
    ap.add_argument("--scenario", default="hallway", help="simulated scenario (hallway: glass + 2 pedestrians)")
    ap.add_argument("--detector", default="hough")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--checkpoints", type=int, default=10, help="rows in the progress table")
    ap.add_argument("--rss-tolerance", type=float, default=0.05)
    ap.add_argument("--map-factor", type=float, default=1.5)
    ap.add_argument("--json", default="", help="write the summary here")
    a = ap.parse_args(argv)

    import bevstruct._core as c

    t0 = time.time()
    frames, peds = simulate(a.scenario, a.distinct, a.seed)
    sim_s = time.time() - t0
    warmup = a.warmup or max(min(5 * len(frames), a.frames // 2), a.frames // 10)
    cfg = c.PipelineConfig()
    cfg.detector = a.detector
    pipe = c.Pipeline(cfg)
    print(f"soak: {a.frames} frames of {a.scenario} ({len(frames)} distinct scans, {peds} pedestrians, "
          f"~{len(frames[0][0])} points), detector {a.detector}, warm-up {warmup}; simulation {sim_s:.1f} s",
          flush=True)

    def map_state():
        m = pipe.map(True)
        ids = {int(w.id) for w in m.walls if w.status == c.ElementStatus.kConfirmed}
        return len(m.walls), len(m.columns), ids, max([int(w.id) for w in m.walls] + [0])

    rows: List[Dict[str, Any]] = []
    every = max(1, a.frames // a.checkpoints)
    warm: Dict[str, Any] = {}
    max_id = 0
    max_map = 0
    peak_after = 0.0  # highest RSS sampled (every 50 frames) after warm-up
    # Per-frame times and RSS samples in preallocated arrays: a Python list of
    # floats grows by ~32 bytes a frame, which this benchmark would then measure
    # as the pipeline's RSS creep (see RELIABILITY.md, Soak).
    ms = np.zeros(a.frames)
    rss_k = np.zeros(a.frames // 50 + 2)  # RSS (MB) sampled after warm-up, every 50 frames
    rss_f = np.zeros_like(rss_k)
    n_rss = 0
    t_run = time.time()
    for k in range(a.frames):
        pts, pose = frames[k % len(frames)]
        t = time.perf_counter()
        pipe.process(pts, pose)
        ms[k] = 1e3 * (time.perf_counter() - t)
        if k % 50 == 0 or k == a.frames - 1 or k == warmup - 1:
            nw, nc, ids, top = map_state()
            max_id = max(max_id, top)
            if k >= warmup:
                max_map = max(max_map, nw + nc)
                r = rss_now_mb()
                peak_after = max(peak_after, r)
                rss_f[n_rss], rss_k[n_rss] = k + 1, r
                n_rss += 1
            if k == warmup - 1:
                warm = dict(frame=k + 1, rss_mb=rss_now_mb(), peak_mb=rss_peak_mb(), walls=nw, columns=nc,
                            ids=ids, max_id=max_id)
        if (k + 1) % every == 0 or k == a.frames - 1:
            nw, nc, ids, top = map_state()
            row = dict(frame=k + 1, rss_mb=round(rss_now_mb(), 1), peak_mb=round(rss_peak_mb(), 1), walls=nw,
                       columns=nc, confirmed=len(ids), max_id=max(max_id, top),
                       ms_median=round(float(np.median(ms[k + 1 - every:k + 1])), 1))
            rows.append(row)
            print("  " + "  ".join(f"{k2}={v}" for k2, v in row.items()), flush=True)
            if a.json:  # progress so far, in case a long run is stopped early
                with open(a.json, "w") as f:
                    json.dump(dict(summary=None, rows=rows), f, indent=1)
    run_s = time.time() - t_run
    nw, nc, ids, top = map_state()
    max_id = max(max_id, top)
    summary: Dict[str, Any] = dict(frames=a.frames, distinct=len(frames), scenario=a.scenario, detector=a.detector,
                                   warmup=warmup, seconds=round(run_s, 1), fps=round(a.frames / run_s, 2))
    ok = True
    if warm:
        peak_after = max(peak_after, rss_now_mb())
        growth = (peak_after - warm["rss_mb"]) / warm["rss_mb"]
        kept = len(warm["ids"] & ids) / max(1, len(warm["ids"]))
        loops_after = (a.frames - warmup) / len(frames)
        summary.update(
            rss_at_warmup_mb=round(warm["rss_mb"], 1), peak_rss_after_warmup_mb=round(peak_after, 1),
            ru_maxrss_mb=round(rss_peak_mb(), 1),
            peak_rss_growth_pct=round(100 * growth, 2),
            # least-squares slope of the post-warm-up RSS samples
            rss_slope_kb_per_1000_frames=(round(float(np.polyfit(rss_f[:n_rss], rss_k[:n_rss], 1)[0]) * 1024e3, 2)
                                          if n_rss >= 3 else None),
            map_at_warmup=warm["walls"] + warm["columns"], map_max_after_warmup=max_map, map_end=nw + nc,
            confirmed_at_warmup=len(warm["ids"]), confirmed_end=len(ids), confirmed_ids_kept=round(kept, 3),
            new_ids_after_warmup=max_id - warm["max_id"],
            new_ids_per_1000_frames=round(1000 * (max_id - warm["max_id"]) / max(1, a.frames - warmup), 2),
            loops_after_warmup=round(loops_after, 1),
            ms_median_first=round(float(np.median(ms[:every])), 1), ms_median_last=round(float(np.median(ms[-every:])), 1))
        checks = {
            "rss": growth <= a.rss_tolerance,
            "map_bounded": max_map <= a.map_factor * max(1, summary["map_at_warmup"]),
            "ids_kept": kept >= 0.9,
        }
        summary["checks"] = checks
        ok = all(checks.values())
    else:
        summary["checks"] = "frames <= warm-up: nothing checked"
    print(json.dumps(summary, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(dict(summary=summary, rows=rows), f, indent=1)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
