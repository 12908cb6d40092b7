#!/usr/bin/env python3
"""The pipeline on the real CARMEN logs, scored with the
floor-plan-free measures of bevstruct.realdata (explained points, supported
length).

    .venv/bin/python benchmarks/real_carmen.py --detectors hough lsd ransac --out build/carmen

With no --config, each run takes the settings `bevstruct run LOG` would
choose from the data (bevstruct.autoconfig; --no-auto for the plain
defaults). Every log also gets the trivial offline baseline in the same run:
one probabilistic Hough over all its static endpoints (5 cm BEV, no fusion;
offline_baseline.py). The logs are split in robustness/split.yaml
(real_logs): choices are made on the tuning logs only.

Each (log, detector) runs in its own process (a crash in one run is a row,
not the end of the table) and writes OUT/<log>/<detector>/ with map.json,
map.png, realdata.png (the map over the endpoints: grey static, orange not
static) and realdata.json. The table goes to stdout and OUT/summary.json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("BEVSTRUCT_SHARED_DATA", ROOT.parent / "shared" / "data"))
LOGS = ["aces", "csail", "freiburg-101", "belgioioso", "orebro", "seattle", "edmonton"]
BASELINE = "offline-hough"


def parse_set(items):
    out = {}
    for it in items or []:
        k, v = it.split("=", 1)
        try:
            v = json.loads(v)
        except ValueError:
            pass
        out[k] = v
    return out


def one(log: str, det: str, every: int, config: str, sets: dict, out: Path, auto: bool = True) -> dict:
    import bevstruct as b
    from bevstruct import autoconfig, realdata

    ds = b.open_dataset(DATA / "carmen" / f"{log}-corrected.log.gz")
    ov = {"detector": det}
    # what `bevstruct run LOG` does: the settings chosen from the data, under --config and --set
    base = autoconfig.auto_config(ds).base_config() if auto else None
    cfg = b.load_config(config or None, overrides={**ov, **sets}, base=base)
    return realdata.run_and_measure(ds, cfg, out, every=every, title=f"{log} / {det}")


def baseline(log: str, every: int) -> dict:
    """The offline Hough over all static endpoints of the log (offline_baseline.py), scored the same way."""
    import bevstruct as b
    from bevstruct import realdata

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from offline_baseline import hough_over_points

    ds = b.open_dataset(DATA / "carmen" / f"{log}-corrected.log.gz")
    t0 = time.perf_counter()
    pts, ids = realdata.carmen_endpoints(ds, every)
    m = hough_over_points(pts[realdata.static_mask(pts, ids)])
    sc = realdata.score_map(m, pts, ids)
    return {**sc.to_dict(), "frames": (len(ds) + every - 1) // every, "every": every,
            "seconds": time.perf_counter() - t0}


def rescore(out: Path, logs, detectors, every: int) -> list:
    """Diagnostics of finished runs (OUT/<log>/<det>/map.json): supported
    length with all endpoints instead of the static ones, and with a 10 cm
    instead of a 5 cm band; says whether unsupported length is missing
    evidence (the static rule), small offsets (pose/noise), or phantom walls."""
    import bevstruct as b
    from bevstruct import realdata as rd

    rows = []
    for log in logs:
        ds = b.open_dataset(DATA / "carmen" / f"{log}-corrected.log.gz")
        pts, ids = rd.carmen_endpoints(ds, every)
        st = pts[rd.static_mask(pts, ids)]
        for det in detectors:
            f = out / log / det / "map.json"
            if not f.is_file():
                continue
            w = rd.walls_array(json.loads(f.read_text()))
            sc = rd.score_map(w, pts, ids)
            row = {"log": log, "detector": det, **sc.to_dict(), "static_share": len(st) / max(1, len(pts)),
                   "supported_all_5cm": rd.supported_share(pts, w, 0.05), "supported_static_10cm": rd.supported_share(st, w, 0.10),
                   "explained_all_10cm": rd.explained_share(pts, w, 0.10)}
            print(json.dumps(row), flush=True)
            rows.append(row)
    (out / "diagnostics.json").write_text(json.dumps(rows, indent=1))
    return rows


def refine(out: Path, logs, detectors, every: int, sets: dict, complete: bool = False) -> list:
    """Wall refinement against the endpoints (bevstruct.realdata.refine_map)
    of finished runs, measured on held-out scans: the map is refined with the
    endpoints of the even scans and both maps (raw and refined) are measured
    against the static endpoints of the odd scans (the static rule applied to
    the odd scans alone), so a refined wall is not supported by the very
    points it was trimmed to. Also reports the in-sample measures (all scans)
    of the map refined with all scans. Writes OUT/<log>/<det>/map_refined.json
    (refined with all scans) and OUT/refine.json. Support bins need points of
    2 distinct scans (WallRefineConfig.min_scans; --set min_scans=1 for any
    point). complete: then add walls where the endpoints show straight
    structure no wall explains (bevstruct.realdata.complete_map, same split:
    added from the even scans for the held-out score; writes
    map_completed.json and complete.json instead)."""
    import bevstruct as b
    from bevstruct import realdata as rd

    kw = {"min_scans": 2, **sets}  # a support bin needs 2 distinct scans (a person passing once does not count)
    rows = []
    for log in logs:
        ds = b.open_dataset(DATA / "carmen" / f"{log}-corrected.log.gz")
        pts, ids = rd.carmen_endpoints(ds, every)
        even = (ids // every) % 2 == 0
        odd_pts, odd_ids = pts[~even], ids[~even]
        for det in detectors:
            f = out / log / det / "map.json"
            if not f.is_file():
                continue
            m = json.loads(f.read_text())
            t0 = time.perf_counter()
            m_even = rd.refine_map(m, pts[even], scan_ids=ids[even], **kw)
            if complete:
                m_even = rd.complete_map(m_even, pts[even], ids[even], min_scans=kw["min_scans"])
            t_refine = time.perf_counter() - t0
            m_all = rd.refine_map(m, pts, scan_ids=ids, **kw)
            if complete:
                m_all = rd.complete_map(m_all, pts, ids, min_scans=kw["min_scans"])
            (out / log / det / ("map_completed.json" if complete else "map_refined.json")).write_text(json.dumps(m_all))
            if complete:
                picture_completed(m_all, pts, ids, out / log / det / "realdata_completed.png", f"{log} / {det}")
            raw_odd = rd.score_map(m, odd_pts, odd_ids)
            ref_odd = rd.score_map(m_even, odd_pts, odd_ids)
            raw_all = rd.score_map(m, pts, ids)
            ref_all = rd.score_map(m_all, pts, ids)
            row = {"log": log, "detector": det, "refine_s": round(t_refine, 3),
                   "heldout_raw": raw_odd.to_dict(), "heldout_refined": ref_odd.to_dict(),
                   "all_raw": raw_all.to_dict(), "all_refined": ref_all.to_dict(),
                   "refine": m_even["refine"], **({"complete": m_even["complete"]} if complete else {})}
            print(f"{log:14s} {det:6s} held-out expl./supp. {raw_odd.explained:6.1%} / {raw_odd.supported:6.1%} -> "
                  f"{ref_odd.explained:6.1%} / {ref_odd.supported:6.1%} ({raw_odd.walls} -> {ref_odd.walls} walls); "
                  f"all scans {raw_all.explained:6.1%} / {raw_all.supported:6.1%} -> "
                  f"{ref_all.explained:6.1%} / {ref_all.supported:6.1%}; refine {t_refine * 1e3:.0f} ms", flush=True)
            rows.append(row)
    (out / ("complete.json" if complete else "refine.json")).write_text(json.dumps(rows, indent=1))
    return rows


def picture_completed(m: dict, pts, ids, path: Path, title: str) -> None:
    """The completed map over the static endpoints: the pipeline's (refined)
    walls in red, the walls complete_map added in blue."""
    from bevstruct import realdata as rd
    from bevstruct.plot import _plt

    plt = _plt()
    st = rd.static_mask(pts, ids)
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.scatter(pts[st, 0], pts[st, 1], s=0.2, c="0.6", linewidths=0, rasterized=True)
    for w in m["walls"]:
        added = w.get("added_by") == "complete"
        ax.plot([w["p1"][0], w["p2"][0]], [w["p1"][1], w["p2"][1]], "-", lw=0.9,
                c="tab:blue" if added else "tab:red")
    sc = rd.score_map(m, pts, ids)
    n_add = sum(w.get("added_by") == "complete" for w in m["walls"])
    ax.set_title(f"{title}: refined (red) + completed (blue, {n_add})  explained {sc.explained:.1%}  "
                 f"supported {sc.supported:.1%}", fontsize=9)
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(out: Path) -> str:
    """Markdown table of OUT/diagnostics.json (one row per log, a column pair per detector)."""
    rows = json.loads((out / "diagnostics.json").read_text())
    dets = list(dict.fromkeys(r["detector"] for r in rows))
    logs = list(dict.fromkeys(r["log"] for r in rows))
    by = {(r["log"], r["detector"]): r for r in rows}
    head = "| log | static share | " + " | ".join(f"{d} expl. / supp. (walls)" for d in dets) + " |"
    lines = [head, "|---|---:|" + "---:|" * len(dets)]
    for log in logs:
        cells = []
        for d in dets:
            r = by.get((log, d))
            cells.append("—" if r is None else f"{r['explained']:.1%} / {r['supported']:.1%} ({r['walls']})")
        st = next(by[(log, d)]["static_share"] for d in dets if (log, d) in by)
        lines.append(f"| {log} | {st:.0%} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--logs", nargs="+", default=LOGS)
    ap.add_argument("--detectors", nargs="+", default=["hough", "lsd", "ransac"])
    ap.add_argument("--every", type=int, default=1, help="use every k-th scan")
    ap.add_argument("--config", default="", help="config file (e.g. configs/carmen.yaml)")
    ap.add_argument("--set", action="append", help="KEY=VALUE config override (dotted)")
    ap.add_argument("--no-auto", action="store_true", help="without the settings chosen from the data")
    ap.add_argument("--no-baseline", action="store_true", help="skip the offline Hough baseline")
    ap.add_argument("--out", default="/tmp/real_carmen")
    ap.add_argument("--rescore", action="store_true", help="diagnostics of the runs already in --out")
    ap.add_argument("--table", action="store_true", help="markdown table of OUT/diagnostics.json")
    ap.add_argument("--refine", action="store_true",
                    help="refine the maps already in --out against the endpoints, measured on held-out scans "
                         "(--set then sets WallRefineConfig fields, e.g. --set max_gap_m=1.0)")
    ap.add_argument("--complete", action="store_true",
                    help="with --refine: also add walls where the endpoints show straight structure that no "
                         "mapped wall explains (bevstruct.realdata.complete_map), held out the same way")
    ap.add_argument("--one", nargs=2, metavar=("LOG", "DET"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    sets = parse_set(a.set)
    out = Path(a.out)
    if a.table:
        print(table(out))
        return 0
    if a.refine:
        if not any((out / log / det / "map.json").is_file() for log in a.logs for det in a.detectors):
            ap.error(f"--refine post-processes the maps of an earlier run: {out} holds none for these logs and "
                     f"detectors (run the same command without --refine/--complete first)")
        refine(out, a.logs, a.detectors, a.every, sets, complete=a.complete)
        return 0
    if a.rescore:
        rescore(out, a.logs, a.detectors, a.every)
        return 0
    if a.one and a.one[1] == BASELINE:
        print(json.dumps(baseline(a.one[0], a.every)))
        return 0
    if a.one:
        d = one(a.one[0], a.one[1], a.every, a.config, sets, out / a.one[0] / a.one[1], auto=not a.no_auto)
        print(json.dumps(d))
        return 0
    rows = []
    print(f"{'log':14s} {'detector':8s} {'frames':>6s} {'walls':>5s} {'length_m':>8s} {'explained':>9s} {'supported':>9s} {'s':>6s}")
    for log in a.logs:
        for det in [*a.detectors, *([] if a.no_baseline else [BASELINE])]:
            cmd = [sys.executable, __file__, "--one", log, det, "--every", str(a.every), "--out", str(out)]
            if a.config:
                cmd += ["--config", a.config]
            if a.no_auto:
                cmd += ["--no-auto"]
            for it in a.set or []:
                cmd += ["--set", it]
            t0 = time.time()
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode != 0:
                row = {"log": log, "detector": det, "error": (p.stderr.strip().splitlines() or [f"rc {p.returncode}"])[-1]}
                print(f"{log:14s} {det:8s} FAILED rc={p.returncode}: {row['error']}", flush=True)
            else:
                row = {"log": log, "detector": det, **json.loads(p.stdout.strip().splitlines()[-1])}
                print(f"{log:14s} {det[:8]:8s} {row['frames']:6d} {row['walls']:5d} {row['wall_length_m']:8.1f} "
                      f"{row['explained']:9.1%} {row['supported']:9.1%} {time.time() - t0:6.1f}", flush=True)
            rows.append(row)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({"every": a.every, "config": a.config, "set": sets, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
