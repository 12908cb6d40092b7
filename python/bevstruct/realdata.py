"""Floor-plan-free measures of a map against real laser data.

A real recording has poses but no floor plan, so the map is checked against
the laser endpoints themselves, accumulated in the map frame with the given
poses:

* **static endpoints** (:func:`static_mask`): an endpoint is static when the
  ``cell_m`` grid cell that holds it, or one of its 8 neighbours, was hit by
  at least ``min_scans`` distinct scans whose indices span at least
  ``min_span`` scans of the log (in the original line order); defaults 10 cm,
  3 scans, span 2. The corrected CARMEN logs keep only the SLAM key scans
  (about 0.3-1 m of travel apart), so a walking person is in the same
  30 x 30 cm block in 3 key scans only when standing still, while a wall is
  hit by every key scan that sees it. A stricter span (e.g. 10 scans) was
  tried and rejected: walls passed once along a long corridor are seen over
  fewer than 10 key scans, and a quarter of the endpoints of belgioioso,
  mostly walls, were called dynamic. (So "static" means static while it was
  in view: furniture that stays put is static too.)
* **explained points** (:func:`explained_share`): the share of static
  endpoints whose exact Euclidean distance to the nearest mapped wall segment
  is ≤ ``tol_m`` (0.10 m).
* **offset between two maps** (:func:`wall_offset`): dominant directions, then
  a vote over wall offsets per normal (used for the two pcl_room scans).
* **supported length** (:func:`supported_share`): each mapped wall is cut
  into samples of ``bin_m`` (0.05 m) along its length (the last one shorter);
  a sample is supported when at least one static endpoint lies within
  ``tol_m`` (0.05 m) of the wall's line (perpendicular distance) and within
  ``along_m`` (0.15 m) of the sample's centre along it. The slack along the
  wall forgives the spacing between neighbouring returns, which grows with
  the range (1 deg beams are 17 cm apart at 10 m); a doorway of 0.6 m or more
  still leaves at least 0.3 m unsupported. Supported length = supported
  sample length / total wall length (over all walls of the map, so long walls
  weigh more).

Both use a k-d tree (scipy ``cKDTree``) for the candidate search, then an
exact point-segment test, so they are O((N + S) log) rather than O(N·M).

:func:`refine_map` refines a finished map's walls against accumulated points
(``bevstruct._core.refine_walls``, ``include/bevstruct/map/wall_refine.hpp``):
an orthogonal refit of each wall's line, then its extent trimmed and split to
the stretches the points support. Refine with one set of scans and measure
with another, or the supported length is partly true by construction.

:func:`complete_map` adds walls to a finished (refined) map where the static
endpoints that no wall explains show straight structure: the library's Hough
detector (0.8 m of votes) on a 5 cm raster of those endpoints, each line then refined against
them (``min_scans`` distinct scans per support bin). The same caution holds:
add with one set of scans, measure with another.

:func:`carmen_endpoints` accumulates the endpoints of a CARMEN (or any 2D)
dataset; :func:`run_and_measure` runs the pipeline on a dataset and returns
both measures plus the map.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Sequence, Tuple, Union

import numpy as np

PathLike = Union[str, Path]


def walls_array(map_data: Union[Mapping[str, Any], np.ndarray, Sequence]) -> np.ndarray:
    """(M, 4) float64 x1 y1 x2 y2 [m] of a map.json dict (its "walls") or an array."""
    if isinstance(map_data, Mapping):
        rows = [[*w["p1"], *w["p2"]] for w in map_data.get("walls", []) or []]
        a = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
    else:
        a = np.asarray(map_data, dtype=np.float64).reshape(-1, 4)
    if not np.isfinite(a).all():
        raise ValueError("walls: non-finite coordinates")
    return a


def refine_map(map_data: Mapping[str, Any], points: Any, config: Any = None, scan_ids: Any = None,
               **overrides: Any) -> Dict[str, Any]:
    """A copy of a map.json dict whose walls are refined against ``points``
    ((N, 2) map frame, e.g. :func:`carmen_endpoints`), see
    ``include/bevstruct/map/wall_refine.hpp``. ``scan_ids`` ((N,) int, the
    scan of each point) lets ``min_scans=k`` require k distinct scans per
    support bin.

    ``config`` is a ``_core.WallRefineConfig`` (default: its defaults);
    keyword overrides set its fields (``max_gap_m=1.0``). Each output wall
    keeps its source wall's fields with new ``p1``, ``p2``, ``rho``, ``alpha``
    and two more: ``refined_from`` (the source id) and ``refit`` (whether the
    line was refitted). The first piece of a wall keeps its id; further pieces
    (a wall split at a door) get new ids above every id of the map, in order.
    Walls with too few points nearby are kept as they are. Rooms and relations
    are left as they were (they name the source ids). ``map_data["refine"]``
    records the config and the counts."""
    from bevstruct import _core

    if not isinstance(map_data, Mapping):
        raise TypeError(f"map_data: expected a map.json dict, got {type(map_data).__name__}")
    cfg = config if config is not None else _core.WallRefineConfig()
    for k, v in overrides.items():
        if not hasattr(cfg, k):
            raise ValueError(f"refine_map: WallRefineConfig has no field {k!r}")
        setattr(cfg, k, v)
    cfg.validate()
    walls = list(map_data.get("walls", []) or [])
    w = walls_array(map_data)
    p = _points(points)
    ids_arr = None if scan_ids is None else np.asarray(scan_ids)
    rows = _core.refine_walls(w, p, cfg, ids_arr)
    ids = [int(x.get("id", i)) for i, x in enumerate(walls)]
    next_id = _next_id(map_data)
    seen: set = set()
    out_walls = []
    for x1, y1, x2, y2, src, _npts, refit in rows:
        src = int(src)
        wall = dict(walls[src])
        ps = _core.PolarSegment.from_endpoints(np.array([x1, y1]), np.array([x2, y2]))
        wall.update(p1=[float(x1), float(y1)], p2=[float(x2), float(y2)], rho=float(ps.rho), alpha=float(ps.alpha),
                    d1=float(ps.d1), d2=float(ps.d2), refined_from=ids[src], refit=bool(refit))
        if src in seen:
            wall["id"] = next_id
            next_id += 1
        seen.add(src)
        out_walls.append(wall)
    out = dict(map_data)
    out["walls"] = out_walls
    fields = ("fit_band_m", "extend_m", "min_points", "max_shift_m", "support_band_m", "bin_m", "max_gap_m",
              "min_length_m", "cell_m", "min_scans")
    out["refine"] = {"config": {k: getattr(cfg, k) for k in fields}, "points": int(len(p)), "walls_in": len(walls),
                     "walls_out": len(out_walls), "dropped": len(walls) - len(seen)}
    return out


def _next_id(map_data: Mapping[str, Any]) -> int:
    """An id above every wall and column id of a map.json dict (new walls get it, then the next ones)."""
    ids = [int(x.get("id", i)) for i, x in enumerate(map_data.get("walls", []) or [])]
    ids += [int(x.get("id", 0)) for x in map_data.get("columns", []) or []]
    return max(ids, default=-1) + 1


def complete_map(map_data: Mapping[str, Any], points: Any, scan_ids: Any, tol_m: float = 0.10,
                 resolution_m: float = 0.05, min_length_m: float = 0.6, min_scans: int = 2,
                 votes_m: float = 0.8, detector_config: Any = None, **refine_overrides: Any) -> Dict[str, Any]:
    """A copy of a finished map with walls added where the accumulated static
    endpoints show straight structure that no mapped wall explains.

    The static endpoints (:func:`static_mask` with ``scan_ids``) farther than
    ``tol_m`` from every mapped wall are rasterised on a ``resolution_m`` grid
    and the library's Hough detector (``_core.HoughDetector``) runs on that
    image once: its defaults with the vote threshold set to ``votes_m`` of
    occupied pixels along a line (0.8 m: the frame detector's 40 votes at
    2 cm/px, so 16 at 5 cm), or ``detector_config`` as given. Each line of
    at least ``min_length_m`` is then refined against the same points with
    :func:`refine_map` (``min_scans`` distinct scans per support bin,
    ``refine_overrides`` for the rest of ``WallRefineConfig``): a line that
    the refiner cannot refit (too few points) is dropped, the rest are cut to
    their supported stretches. Added walls are ``status`` "confirmed",
    ``added_by`` "complete", ``hits`` 0, with new ids above every id of the
    map; the map's own walls are left as they are.

    This is an offline step on a finished map: it sees every scan at once,
    which the per-frame pipeline does not. Add walls with one set of scans and
    measure with another (``benchmarks/real_carmen.py --complete``), or the
    explained share is partly true by construction. ``map_data["complete"]``
    records the settings and counts."""
    from bevstruct import _core

    if not isinstance(map_data, Mapping):
        raise TypeError(f"map_data: expected a map.json dict, got {type(map_data).__name__}")
    for name, v in (("tol_m", tol_m), ("resolution_m", resolution_m), ("min_length_m", min_length_m),
                    ("votes_m", votes_m)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"complete_map: {name} must be finite and > 0, got {v}")
    if resolution_m > 0.5:
        raise ValueError(f"complete_map: resolution_m {resolution_m} m is too coarse for walls (at most 0.5 m)")
    p = _points(points)
    if scan_ids is None:
        raise ValueError("complete_map: scan_ids are required (the static rule and min_scans need them)")
    sid = np.asarray(scan_ids)
    if sid.shape != (len(p),):
        raise ValueError(f"complete_map: scan_ids shape {sid.shape}, expected ({len(p)},)")
    walls = list(map_data.get("walls", []) or [])
    W = walls_array(map_data)
    if detector_config is None:
        detector_config = _core.HoughConfig()
        detector_config.threshold = max(2, int(round(votes_m / resolution_m)))
    info: Dict[str, Any] = {"tol_m": tol_m, "resolution_m": resolution_m, "min_length_m": min_length_m,
                            "min_scans": min_scans, "hough_threshold": int(detector_config.threshold),
                            "candidates": 0, "added": 0}
    out = dict(map_data)
    out["complete"] = info
    if len(p) == 0:
        return out
    st = static_mask(p, sid)
    P, S = p[st], sid[st]
    far = distance_to_walls(P, W, 2 * tol_m) > tol_m if len(W) else np.ones(len(P), bool)
    U = P[far]
    if len(U) < 2:
        return out
    c = 0.5 * (U.min(axis=0) + U.max(axis=0))
    half = float(np.abs(U - c).max()) + 4 * resolution_m
    if half / resolution_m > 8192:
        raise ValueError(f"complete_map: the points span {2 * half:.0f} m, over 16384 px at {resolution_m} m/px")
    grid = _core.BevGrid.centered(resolution_m, half)
    px = np.floor(np.asarray(grid.metric_to_pixel(U - c))).astype(np.int64)
    ok = (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] < grid.width_px) & (px[:, 1] < grid.height_px)
    img = np.zeros((grid.height_px, grid.width_px), np.uint8)
    img[px[ok, 1], px[ok, 0]] = 255
    det = _core.HoughDetector(detector_config)
    lines = np.asarray(det.run(image=img, grid=grid)["walls"], dtype=np.float64).reshape(-1, 4)
    lines = lines[np.hypot(lines[:, 2] - lines[:, 0], lines[:, 3] - lines[:, 1]) >= min_length_m] + np.r_[c, c]
    info["candidates"] = int(len(lines))
    if len(lines) == 0:
        return out
    cand = {"walls": [{"id": i, "p1": [float(ln[0]), float(ln[1])], "p2": [float(ln[2]), float(ln[3])]}
                      for i, ln in enumerate(lines)]}
    ref = refine_map(cand, P, scan_ids=S, min_scans=min_scans, **refine_overrides)
    next_id = _next_id(map_data)
    added = []
    for w in ref["walls"]:
        if not w.get("refit"):
            continue  # too few points to refit: not evidence of a wall
        ps = _core.PolarSegment.from_endpoints(np.array(w["p1"]), np.array(w["p2"]))
        added.append({"id": next_id, "category": "wall", "status": "confirmed", "p1": w["p1"], "p2": w["p2"],
                      "rho": float(ps.rho), "alpha": float(ps.alpha), "d1": float(ps.d1), "d2": float(ps.d2),
                      "hits": 0, "misses": 0, "rooms": [], "added_by": "complete"})
        next_id += 1
    out["walls"] = walls + added
    info["added"] = len(added)
    info["added_length_m"] = float(sum(np.hypot(w["p2"][0] - w["p1"][0], w["p2"][1] - w["p1"][1]) for w in added))
    return out


def _points(points: Any, name: str = "points") -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"{name}: expected shape (N, 2), got {p.shape}")
    p = p[:, :2]
    if not np.isfinite(p).all():
        raise ValueError(f"{name}: non-finite coordinates")
    return p


def point_segment_distance(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Exact distance [m] of points[i] to segs[i] (row-wise; (N, 2) and (N, 4)).

    d = |p − (a + clamp(t, 0, 1)(b − a))| with t = (p − a)·(b − a)/|b − a|²
    (a zero-length segment is its point)."""
    a, b = segs[:, :2], segs[:, 2:]
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", points - a, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
    return np.hypot(*(points - (a + t[:, None] * ab)).T)


def _wall_samples(walls: np.ndarray, step_m: float) -> Tuple[np.ndarray, np.ndarray]:
    """Points every ≤ step_m along each wall, endpoints included, and their wall index."""
    pts, idx = [], []
    for k, (x1, y1, x2, y2) in enumerate(walls):
        n = max(1, int(np.ceil(np.hypot(x2 - x1, y2 - y1) / step_m)))
        t = np.linspace(0.0, 1.0, n + 1)
        pts.append(np.column_stack([x1 + t * (x2 - x1), y1 + t * (y2 - y1)]))
        idx.append(np.full(n + 1, k))
    return np.concatenate(pts), np.concatenate(idx)


def distance_to_walls(points: Any, walls: Any, max_m: float) -> np.ndarray:
    """Exact distance [m] of each point to the nearest wall segment, or +inf
    when it is farther than max_m.

    Candidates: every wall with a sample (spacing h = max_m/2, endpoints
    included) within r = sqrt(max_m² + (h/2)²) of the point; a wall within
    max_m has its nearest point within h/2 of a sample, so within r of it."""
    p = _points(points)
    w = walls_array(walls)
    out = np.full(len(p), np.inf)
    if len(p) == 0 or len(w) == 0:
        return out
    from scipy.spatial import cKDTree

    h = max_m / 2.0
    samples, owner = _wall_samples(w, h)
    tree = cKDTree(samples)
    r = float(np.hypot(max_m, h / 2)) + 1e-9
    pairs = tree.query_ball_point(p, r)
    lens = np.fromiter((len(x) for x in pairs), dtype=np.int64, count=len(p))
    if lens.sum() == 0:
        return out
    pi = np.repeat(np.arange(len(p)), lens)
    si = np.fromiter((s for x in pairs for s in x), dtype=np.int64, count=int(lens.sum()))
    wi = owner[si]
    key = np.unique(pi * len(w) + wi)  # (point, wall) pairs once each
    pi, wi = key // len(w), key % len(w)
    d = point_segment_distance(p[pi], w[wi])
    np.minimum.at(out, pi, d)
    out[out > max_m] = np.inf
    return out


def explained_share(points: Any, walls: Any, tol_m: float = 0.10) -> float:
    """Share of `points` (static endpoints, map frame) within tol_m of a wall
    segment (exact distance); NaN for no points."""
    p = _points(points)
    if len(p) == 0:
        return float("nan")
    return float(np.mean(distance_to_walls(p, walls, tol_m) <= tol_m))


def supported_bins(points: Any, walls: Any, tol_m: float = 0.05, bin_m: float = 0.05,
                   along_m: float = 0.15) -> list:
    """Per wall, a bool array: sample k (along the wall, from p1, width bin_m,
    the last one shorter) has an endpoint with perpendicular distance ≤ tol_m
    to the wall's line whose projection lies on the wall within along_m of
    the sample's centre (along_m = 0: inside the sample)."""
    p = _points(points)
    w = walls_array(walls)
    if tol_m <= 0 or bin_m <= 0 or along_m < 0:
        raise ValueError(f"tol_m and bin_m must be positive and along_m >= 0, got {tol_m}, {bin_m}, {along_m}")
    out = []
    tree = None
    if len(p):
        from scipy.spatial import cKDTree

        tree = cKDTree(p)
    # a qualifying point is within r of its sample's centre
    r = float(np.hypot(tol_m, max(bin_m / 2, along_m))) + 1e-9
    for x1, y1, x2, y2 in w:
        L = float(np.hypot(x2 - x1, y2 - y1))
        n = max(1, int(np.ceil(L / bin_m - 1e-9)))
        sup = np.zeros(n, dtype=bool)
        if tree is None or L == 0:
            out.append(sup)
            continue
        u = np.array([x2 - x1, y2 - y1]) / L
        nrm = np.array([-u[1], u[0]])
        centres_s = np.minimum((np.arange(n) + 0.5) * bin_m, L)
        centres = np.array([x1, y1]) + centres_s[:, None] * u
        cand = tree.query_ball_point(centres, r)
        ids = np.unique(np.fromiter((i for c in cand for i in c), dtype=np.int64))
        if len(ids):
            q = p[ids] - np.array([x1, y1])
            s, dperp = q @ u, np.abs(q @ nrm)
            ok = (dperp <= tol_m) & (s >= 0) & (s <= L)
            if along_m == 0:
                sup[np.minimum((s[ok] / bin_m).astype(np.int64), n - 1)] = True
            else:
                so = np.sort(s[ok])
                j = np.searchsorted(so, centres_s)  # the nearest projection on either side of each centre
                near = np.full(n, np.inf)
                has_r, has_l = j < len(so), j > 0
                near[has_r] = so[j[has_r]] - centres_s[has_r]
                near[has_l] = np.minimum(near[has_l], centres_s[has_l] - so[j[has_l] - 1])
                sup = near <= along_m + 1e-12
        out.append(sup)
    return out


def supported_share(points: Any, walls: Any, tol_m: float = 0.05, bin_m: float = 0.05,
                    along_m: float = 0.15) -> float:
    """Supported wall length / total wall length (see the module doc); NaN for no walls."""
    w = walls_array(walls)
    bins = supported_bins(points, w, tol_m, bin_m, along_m)
    total = sup_len = 0.0
    for (x1, y1, x2, y2), b in zip(w, bins):
        L = float(np.hypot(x2 - x1, y2 - y1))
        widths = np.full(len(b), bin_m)
        widths[-1] = L - bin_m * (len(b) - 1)
        total += L
        sup_len += float(widths[b].sum())
    return float("nan") if total == 0 else sup_len / total


def static_mask(points: Any, scan_ids: Any, cell_m: float = 0.10, min_scans: int = 3,
                min_span: int = 2) -> np.ndarray:
    """Static endpoints (module doc): the 3x3 cell block around the point was
    hit by ≥ min_scans distinct scans whose ids span ≥ min_span."""
    p = _points(points)
    sid = np.asarray(scan_ids, dtype=np.int64).reshape(-1)
    if len(sid) != len(p):
        raise ValueError(f"scan_ids: {len(sid)} ids for {len(p)} points")
    if cell_m <= 0 or min_scans < 1 or min_span < 0:
        raise ValueError(f"cell_m > 0, min_scans >= 1, min_span >= 0 required, got {cell_m}, {min_scans}, {min_span}")
    if len(p) == 0:
        return np.zeros(0, dtype=bool)
    c = np.floor(p / cell_m).astype(np.int64)
    c -= c.min(axis=0) - 1  # room for the neighbours
    W = int(c[:, 0].max()) + 2
    cell = c[:, 1] * W + c[:, 0]
    pair = np.unique(np.column_stack([cell, sid]), axis=0)  # (cell, scan) once each
    # each (cell, scan) pair votes for the 3x3 block around it; distinct
    # (block centre, scan) pairs give the exact distinct-scan count per block
    offs = np.array([dy * W + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    blk = (pair[:, 0][:, None] + offs[None, :]).reshape(-1)
    bsid = np.repeat(pair[:, 1], len(offs))
    bp = np.unique(np.column_stack([blk, bsid]), axis=0)
    bcell, binv = np.unique(bp[:, 0], return_inverse=True)
    bcnt = np.bincount(binv)
    blo = np.full(len(bcell), np.iinfo(np.int64).max)
    bhi = np.full(len(bcell), np.iinfo(np.int64).min)
    np.minimum.at(blo, binv, bp[:, 1])
    np.maximum.at(bhi, binv, bp[:, 1])
    good = (bcnt >= min_scans) & (bhi - blo >= min_span)
    j = np.searchsorted(bcell, cell)  # every occupied cell is a block centre
    return good[j]


def carmen_endpoints(dataset: Any, every: int = 1) -> Tuple[np.ndarray, np.ndarray]:
    """((N, 2) endpoints in the map frame, (N,) scan index in the log) of every
    `every`-th frame of a 2D dataset with poses (no-return readings are already
    dropped by the loader)."""
    pts, ids = [], []
    for i in range(0, len(dataset), every):
        f = dataset[i]
        if f.pose is None:
            raise ValueError(f"frame {i} has no pose; the measures need poses")
        q = f.points[:, :2].astype(np.float64) @ f.pose[:2, :2].T + f.pose[:2, 3]
        pts.append(q)
        ids.append(np.full(len(q), i))
    if not pts:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    return np.concatenate(pts), np.concatenate(ids)


def dominant_angle(walls: Any) -> float:
    """Length-weighted dominant wall direction mod π/2 [rad], in (−π/4, π/4]:
    arg(Σ L·e^{4iθ}) / 4 (the angle is taken ×4 so that θ, θ + π/2, θ + π and
    θ + 3π/2 vote alike)."""
    walls = walls_array(walls)
    d = walls[:, 2:] - walls[:, :2]
    L = np.hypot(d[:, 0], d[:, 1])
    a = np.arctan2(d[:, 1], d[:, 0])
    z = (L * np.exp(4j * a)).sum()
    return float(np.angle(z) / 4)


def wall_offset(w1: Any, w2: Any, tol_m: float = 0.05, angle_tol_rad: float = float(np.radians(5))) -> Tuple[float, float, float, float]:
    """SE(2) (x, y, yaw) of scan 2 in scan 1's frame from walls alone: a point
    p of scan 2 is R(yaw) p + (x, y) in scan 1.

    Yaw: difference of the dominant directions (mod π/2; the smallest of the
    four candidates, then all four tried). Translation: for each of the two
    dominant normals n, every pair (wall i of map 1, wall j of map 2, both
    ⟂ n) proposes the shift δ = n·m1_i − n·m2_j (m = wall midpoint); the δ
    with the most matched wall length (|δ' − δ| ≤ tol_m) wins; along a normal
    without perpendicular walls in both maps the shift stays 0 (unobservable).
    Returns (x, y, yaw, score), score = matched length share of map 2; the
    yaw candidate with the best score wins. O(K²) in the walls K per normal."""
    w1, w2 = walls_array(w1), walls_array(w2)
    if len(w1) == 0 or len(w2) == 0:
        raise ValueError("wall_offset: both maps need walls")
    best = None
    base = dominant_angle(w1) - dominant_angle(w2)
    for k in range(4):
        yaw = float(np.angle(np.exp(1j * (base + k * np.pi / 2))))
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s], [s, c]])
        r2 = np.hstack([w2[:, :2] @ R.T, w2[:, 2:] @ R.T])
        t = np.zeros(2)
        score = 0.0
        th = dominant_angle(w1)
        for nrm in (np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])):
            def perp(w, n):
                d = w[:, 2:] - w[:, :2]
                L = np.hypot(d[:, 0], d[:, 1])
                cosang = np.abs(d @ n) / np.maximum(L, 1e-9)
                sel = cosang < np.sin(angle_tol_rad)  # wall direction ⟂ n
                return ((w[:, :2] + w[:, 2:]) / 2)[sel] @ n, L[sel]
            o1, l1 = perp(w1, nrm)
            o2, l2 = perp(r2, nrm)
            if not len(o1) or not len(o2):
                continue
            cand = (o1[:, None] - o2[None, :]).ravel()
            sc = [(l2 * (np.abs((o2[:, None] + dlt) - o1[None, :]).min(axis=1) <= tol_m)).sum() for dlt in cand]
            j = int(np.argmax(sc))
            t += cand[j] * nrm
            score += sc[j]
        total = np.hypot(*(w2[:, 2:] - w2[:, :2]).T).sum()
        res = (float(t[0]), float(t[1]), yaw, float(score / total))
        if best is None or res[3] > best[3]:
            best = res
    assert best is not None  # set by the first of the four yaw candidates
    return best


@dataclass
class RealScore:
    """Measures of one map against the endpoints of its recording."""

    explained: float
    supported: float
    walls: int
    wall_length_m: float
    static_points: int
    points: int

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


def score_map(map_data: Any, points: Any, scan_ids: Any, explained_tol_m: float = 0.10,
              support_tol_m: float = 0.05, bin_m: float = 0.05, support_along_m: float = 0.15,
              **static_kw: Any) -> RealScore:
    """Both measures of a map against accumulated endpoints (static rule: static_kw → :func:`static_mask`)."""
    p = _points(points)
    w = walls_array(map_data)
    st = p[static_mask(p, scan_ids, **static_kw)]
    return RealScore(explained=explained_share(st, w, explained_tol_m),
                     supported=supported_share(st, w, support_tol_m, bin_m, support_along_m), walls=len(w),
                     wall_length_m=float(np.hypot(w[:, 2] - w[:, 0], w[:, 3] - w[:, 1]).sum()),
                     static_points=len(st), points=len(p))


class _Every:
    """Every k-th frame of a dataset, as a dataset."""

    def __init__(self, ds: Any, k: int):
        self.ds, self.k = ds, k

    def __len__(self) -> int:
        return (len(self.ds) + self.k - 1) // self.k

    def __getitem__(self, i: int) -> Any:
        return self.ds[i * self.k]


def run_and_measure(dataset: Any, cfg: Any, out_dir: PathLike, every: int = 1, title: str = "",
                    **score_kw: Any) -> Dict[str, Any]:
    """Runs the pipeline on every `every`-th frame (runner.run_dataset writes
    map.json and pictures to out_dir), scores the map against the same frames'
    endpoints, writes realdata.json and realdata.png (map over all endpoints,
    static ones dark) and returns the score dict (plus seconds and frames)."""
    from . import runner
    from .plot import _plt, plot_map

    out = Path(out_dir)
    t0 = time.perf_counter()
    res = runner.run_dataset(_Every(dataset, every), cfg, out, progress=False)
    secs = time.perf_counter() - t0
    pts, ids = carmen_endpoints(dataset, every)
    sc = score_map(res.map, pts, ids, **score_kw)
    d = {**sc.to_dict(), "frames": res.frames, "every": every, "seconds": secs}
    (out / "realdata.json").write_text(json.dumps(d, indent=1))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 8))
    m = static_mask(pts, ids, **{k: v for k, v in score_kw.items() if k in ("cell_m", "min_scans", "min_span")})
    ax.scatter(pts[~m, 0], pts[~m, 1], s=0.2, c="tab:orange", linewidths=0, rasterized=True)
    plot_map(res.map, ax=ax, points=pts[m][::2],
             title=f"{title}  explained {sc.explained:.1%}  supported {sc.supported:.1%}  walls {sc.walls}")
    fig.tight_layout()
    fig.savefig(out / "realdata.png", dpi=130)
    plt.close(fig)
    return d
