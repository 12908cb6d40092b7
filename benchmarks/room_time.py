#!/usr/bin/env python3
"""The time of the room stage: `Pipeline.map()` after a walk, with the
free-space rooms (the default, RoomMethod.kAuto) against the wall graph's
faces (kWallGraph, the alternative), in the same run.

    .venv/bin/python benchmarks/room_time.py --plans 0010 0011 0012 --sensor os2-64
    .venv/bin/python benchmarks/room_time.py --plans --seqs build/robustness/cache/garage_os1-64_s0

`--seqs` times recorded sequences as they are (e.g. the robustness
benchmark's cached buildings, far larger than an apartment); `--set
KEY=VALUE` (repeatable) changes the config of both methods.

Per plan: the walk of benchmarks/rooms.py simulated into --work (kept, so a
second run reuses it), `bevstruct run`'s settings chosen from the data, the
whole walk fed to one pipeline per method, then --repeat calls of map()
(the output stages: filters, Manhattan, rooms). Prints the median of each
and their ratio, and the free-space grid's median per frame (it runs every
frame; the room stage only when a map is asked for).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import real_r2v  # noqa: E402  (walk_waypoints, frame_count)
import rooms as room_bench  # noqa: E402  (DATA)


def main() -> int:
    from bevstruct import autoconfig, load_config, open_dataset, r2v, sim
    from bevstruct.runner import make_pipeline, pose_arg

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plans", nargs="*", default=["0010", "0011", "0012"], help="r2v plan numbers (none: only --seqs)")
    ap.add_argument("--sensor", default="os2-64", help="simulated sensor (bevstruct.sim names)")
    ap.add_argument("--repeat", type=int, default=7, help="map() calls per method")
    ap.add_argument("--work", default="build/room_time", help="where the simulated walks are kept")
    ap.add_argument("--seqs", nargs="*", default=[], help="sequence folders to time as they are")
    ap.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                    help="config override for both methods (repeatable)")
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error("--repeat must be >= 1")
    print("| plan | frames | free-space grid / frame | map(), free-space rooms | map(), wall graph | ratio |")
    print("|---|---:|---:|---:|---:|---:|")
    import yaml

    sets = {}
    for kv in a.set:
        k, sep, v = kv.partition("=")
        if not sep:
            ap.error(f"--set {kv!r}: expected KEY=VALUE")
        sets[k.strip()] = yaml.safe_load(v)
    for pid in [*a.plans, *a.seqs]:
        if pid in a.seqs:
            seq = Path(pid)
            if not seq.is_dir():
                raise SystemExit(f"no sequence folder {seq}")
        else:
            f = room_bench.DATA / "r2v" / "plans" / f"{pid}.txt"
            if not f.exists():
                raise SystemExit(f"no plan {f}")
            plan, rows = r2v.read_r2v_plan(f), r2v._parse(f)
            wp = real_r2v.walk_waypoints(plan, rows)
            if wp is None:
                print(f"| {pid} | no walk (fewer than 2 reachable rooms) | | | | |")
                continue
            seq = Path(a.work) / f"{pid}_{a.sensor}"
            if not (seq / "poses.txt").exists():
                path_m = float(np.hypot(*np.diff(wp, axis=0).T).sum())
                sim.simulate_plan(plan, seq, waypoints=wp, frames=real_r2v.frame_count(path_m, 0, 0.25), sensor=a.sensor)
        ds = open_dataset(seq)
        base = autoconfig.auto_config(ds).base_config()
        med, fs_ms = {}, []
        for method in ("kAuto", "kWallGraph"):
            pipe = make_pipeline(load_config(None, overrides={**sets, "post.rooms.method": method}, base=base))
            for i in range(len(ds)):
                fr = ds[i]
                res = pipe.process(fr.points, pose_arg(fr.points, fr.pose))
                if method == "kAuto":
                    fs_ms.append(res.timings.free_space_ms)
            ts = []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                m = pipe.map()
                ts.append(1e3 * (time.perf_counter() - t0))
            med[method] = (statistics.median(ts), len(m.rooms))
        (fa, na), (fw, nw) = med["kAuto"], med["kWallGraph"]
        print(f"| {Path(pid).name} | {len(ds)} | {statistics.median(fs_ms):.2f} ms | {fa:.2f} ms ({na} rooms) | "
              f"{fw:.2f} ms ({nw} rooms) | {fa / fw:.1f}× |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
