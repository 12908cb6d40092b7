#!/usr/bin/env python3
"""Where a CARMEN map loses explained points and supported length.

    .venv/bin/python benchmarks/carmen_trace.py --out build/c10 --log orebro --detector hough

Reads OUT/<log>/<detector>/map_completed.json (or --map NAME), written by
``real_carmen.py --refine --complete``, and prints, in sample (every scan):

* the two measures, as in the table;
* the static endpoints by distance to the nearest wall, and how many of them
  lie beside a wall (projection inside it) rather than past an end;
* the offsets from the fitted line along the longest walls (is there a second
  face to map, or is the band just wide?);
* explained share by the range the endpoint was seen from;
* the unsupported length by the length of its gap runs;
* two oracles for line placement: every wall at its best offset within
  ±3 cm, and every wall cut into pieces of <= 1.5 m and refitted;
* a second completion pass (10 cm grid), which trades supported for explained.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("BEVSTRUCT_SHARED_DATA", ROOT.parent / "shared" / "data"))


def nearest_wall(P: np.ndarray, W: np.ndarray, chunk: int = 2000):
    """(distance to the nearest wall segment, whether its projection is inside that wall) per point."""
    a, ab = W[:, :2], W[:, 2:4] - W[:, :2]
    L2 = np.maximum((ab ** 2).sum(1), 1e-18)
    dist = np.empty(len(P))
    inside = np.empty(len(P), bool)
    for i in range(0, len(P), chunk):
        q = P[i:i + chunk]
        t = ((q[:, None, :] - a[None]) * ab[None]).sum(-1) / L2[None]
        c = a[None] + np.clip(t, 0, 1)[..., None] * ab[None]
        d = np.hypot(*(q[:, None] - c).transpose(2, 0, 1))
        j = d.argmin(1)
        k = np.arange(len(q))
        dist[i:i + chunk] = d[k, j]
        inside[i:i + chunk] = (t[k, j] > 0) & (t[k, j] < 1)
    return dist, inside


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="the real_carmen.py output folder")
    ap.add_argument("--log", required=True)
    ap.add_argument("--detector", required=True)
    ap.add_argument("--map", default="map_completed.json", help="map file in OUT/<log>/<detector>/")
    ap.add_argument("--longest", type=int, default=25, help="walls in the offset histogram")
    a = ap.parse_args()

    import bevstruct as b
    from bevstruct import realdata as rd

    path = Path(a.out) / a.log / a.detector / a.map
    if not path.is_file():
        raise SystemExit(f"carmen_trace: no map at {path} (run real_carmen.py --refine --complete first)")
    ds = b.open_dataset(DATA / "carmen" / f"{a.log}-corrected.log.gz")
    pts, ids = rd.carmen_endpoints(ds, 1)
    org = np.array([ds[i].pose[:2, 3] for i in range(len(ds))])
    st = rd.static_mask(pts, ids)
    P, S, R = pts[st], ids[st], np.hypot(*(pts - org[ids]).T)[st]
    m = json.loads(path.read_text())
    W = rd.walls_array(m)
    if len(W) == 0:
        raise SystemExit(f"carmen_trace: {path} has no walls")
    sc = rd.score_map(m, pts, ids)
    print(f"{a.log} / {a.detector} ({a.map}): explained {sc.explained:.1%}, supported {sc.supported:.1%}, "
          f"{sc.walls} walls, {sc.wall_length_m:.1f} m, {sc.static_points} static endpoints")

    d, inside = nearest_wall(P, W)
    print("static endpoints by distance to the nearest wall (share; of them beside a wall, not past an end):")
    for lo, hi in [(0.1, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, np.inf)]:
        s = (d > lo) & (d <= hi)
        print(f"  {lo:.1f}-{hi:.1f} m: {s.mean():6.1%}  beside {inside[s].mean() if s.any() else float('nan'):.0%}")

    L = np.hypot(W[:, 2] - W[:, 0], W[:, 3] - W[:, 1])
    edges = np.arange(-0.30, 0.31, 0.05)
    hist = np.zeros(len(edges) - 1)
    for j in np.argsort(-L)[:a.longest]:
        u = (W[j, 2:4] - W[j, :2]) / L[j]
        t, o = (P - W[j, :2]) @ u, (P - W[j, :2]) @ np.array([-u[1], u[0]])
        s = (t > 0.2) & (t < L[j] - 0.2) & (np.abs(o) < 0.3)
        hist += np.histogram(o[s], edges)[0]
    hist /= max(1.0, hist.sum())
    print(f"offsets from the line along the {a.longest} longest walls, 5 cm bins over ±30 cm:")
    print("  " + " ".join(f"{x:.3f}" for x in hist) + f"   beyond ±10 cm: {hist[:4].sum() + hist[-4:].sum():.1%}")

    print("explained by the range the endpoint was seen from (share of endpoints; explained):")
    for lo, hi in [(0, 2), (2, 5), (5, 10), (10, 20), (20, np.inf)]:
        s = (R >= lo) & (R < hi)
        if s.any():
            print(f"  {lo:>2}-{hi:<3} m: {s.mean():6.1%}  {(d[s] <= 0.1).mean():6.1%}")

    bins = rd.supported_bins(P, W)
    runs = []
    for bb in bins:
        r = 0
        for x in list(bb) + [True]:
            if not x:
                r += 1
            elif r:
                runs.append(r)
                r = 0
    runs = np.array(runs, dtype=float) * 0.05
    uns = runs.sum()
    print(f"unsupported length {uns:.1f} m of {L.sum():.1f} m, by gap run length:")
    for lo, hi in [(0.0, 0.1), (0.1, 0.2), (0.2, 0.5), (0.5, np.inf)]:
        s = (runs > lo + 1e-9) & (runs <= hi + 1e-9)
        print(f"  {lo:.1f}-{hi:.1f} m: {int(s.sum()):4d} runs, {runs[s].sum():5.1f} m")

    nb = np.array([len(bb) for bb in bins])
    best = np.array([bb.sum() for bb in bins])
    u = (W[:, 2:4] - W[:, :2]) / np.maximum(L, 1e-12)[:, None]
    n = np.c_[-u[:, 1], u[:, 0]]
    for off in np.arange(-0.03, 0.031, 0.01):
        best = np.maximum(best, [bb.sum() for bb in rd.supported_bins(P, W + np.c_[n * off, n * off])])
    print(f"oracle, every wall at its best offset within ±3 cm: supported (bins) {best.sum() / nb.sum():.1%} "
          f"(as mapped {np.array([bb.sum() for bb in bins]).sum() / nb.sum():.1%})")
    pieces = []
    for w, l in zip(W, L):
        k = max(1, int(np.ceil(l / 1.5)))
        for i in range(k):
            pieces.append({"id": len(pieces), "p1": (w[:2] + (w[2:4] - w[:2]) * i / k).tolist(),
                           "p2": (w[:2] + (w[2:4] - w[:2]) * (i + 1) / k).tolist()})
    cut = rd.score_map(rd.refine_map({"walls": pieces}, P, scan_ids=S, extend_m=0.0), pts, ids)
    print(f"walls cut into <= 1.5 m pieces and refitted: explained {cut.explained:.1%}, supported {cut.supported:.1%} "
          f"({cut.walls} walls)")
    m2 = rd.complete_map(m, pts, ids, resolution_m=0.10, votes_m=0.8)
    s2 = rd.score_map(m2, pts, ids)
    print(f"second completion pass (10 cm, 0.8 m of votes): explained {s2.explained:.1%}, supported "
          f"{s2.supported:.1%} (+{m2['complete']['added']} walls)")


if __name__ == "__main__":
    main()
