"""Offline steps on a finished map, against the laser endpoints of its
recording accumulated in the map frame (e.g. ``realdata.carmen_endpoints``):

* :func:`refine_map` refines the map's walls (``bevstruct._core.refine_walls``,
  ``include/bevstruct/offline/wall_refine.hpp``): an orthogonal refit of each
  wall's line, then its extent trimmed and split to the stretches the points
  support.
* :func:`complete_map` adds walls where the static endpoints that no wall
  explains show straight structure: the library's Hough detector (0.8 m of
  votes) on a 5 cm raster of those endpoints, each line then refined against
  them (``min_scans`` distinct scans per support bin).

Refine or complete with one set of scans and measure (``bevstruct.realdata``)
with another, or the measures are partly true by construction.

The helpers they share with the measures live here too:

* **static endpoints** (:func:`static_mask`, C++ ``_core.static_mask``,
  ``include/bevstruct/offline/static_points.hpp``): an endpoint is static when
  the ``cell_m`` grid cell that holds it, or one of its 8 neighbours, was hit
  by at least ``min_scans`` distinct scans whose indices span at least
  ``min_span`` scans of the log (in the original line order); defaults 10 cm,
  3 scans, span 2. The corrected CARMEN logs keep only the SLAM key scans
  (about 0.3-1 m of travel apart), so a walking person is in the same
  30 x 30 cm block in 3 key scans only when standing still, while a wall is
  hit by every key scan that sees it. A stricter span (e.g. 10 scans) was
  tried and rejected: walls passed once along a long corridor are seen over
  fewer than 10 key scans, and a quarter of the endpoints of belgioioso,
  mostly walls, were called dynamic. (So "static" means static while it was
  in view: furniture that stays put is static too.)
* :func:`distance_to_walls` (C++ ``_core.distance_to_walls``,
  ``include/bevstruct/offline/wall_distance.hpp``): the exact distance of
  each point to the nearest wall segment within a radius, candidates from a
  segment grid of the walls, so not O(N·M).

The completion itself is C++ too (``_core.complete_walls``,
``include/bevstruct/offline/map_complete.hpp``); this module turns its
segments into map.json walls.
"""
from __future__ import annotations

from typing import Any, Dict, List, Mapping, Sequence, Union

import numpy as np

from . import _core
from .config import set_fields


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


def points_array(points: Any, name: str = "points") -> np.ndarray:
    """(N, 2) float64 x y [m] of (N, 2+) points (the first two columns); ValueError on a bad shape or NaN."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"{name}: expected shape (N, 2), got {p.shape}")
    p = p[:, :2]
    if not np.isfinite(p).all():
        raise ValueError(f"{name}: non-finite coordinates")
    return p


def point_segment_distance(points: Any, segs: Any) -> np.ndarray:
    """Exact distance [m] of points[i] to segs[i] (row-wise; (N, 2) and (N, 4)).

    d = |p − (a + clamp(t, 0, 1)(b − a))| with t = (p − a)·(b − a)/|b − a|²
    (a zero-length segment is its point); ``_core.point_segment_distance``."""
    return _core.point_segment_distance(np.asarray(points, dtype=np.float64), np.asarray(segs, dtype=np.float64))


def distance_to_walls(points: Any, walls: Any, max_m: float) -> np.ndarray:
    """Exact distance [m] of each point to the nearest wall segment, or +inf
    when it is farther than max_m (``_core.distance_to_walls``)."""
    p = points_array(points)
    w = walls_array(walls)
    return _core.distance_to_walls(p, w, float(max_m))


def static_mask(points: Any, scan_ids: Any, cell_m: float = 0.10, min_scans: int = 3,
                min_span: int = 2) -> np.ndarray:
    """Static endpoints (module doc): the 3x3 cell block around the point was
    hit by ≥ min_scans distinct scans whose ids span ≥ min_span."""
    p = points_array(points)
    sid = np.asarray(scan_ids, dtype=np.int64).reshape(-1)
    if len(sid) != len(p):
        raise ValueError(f"scan_ids: {len(sid)} ids for {len(p)} points")
    if cell_m <= 0 or min_scans < 1 or min_span < 0:
        raise ValueError(f"cell_m > 0, min_scans >= 1, min_span >= 0 required, got {cell_m}, {min_scans}, {min_span}")
    cfg = _core.StaticPointsConfig()
    cfg.cell_m, cfg.min_scans, cfg.min_span = cell_m, min_scans, min_span
    return _core.static_mask(p, sid, cfg)


def _refine_config(config: Any, overrides: Mapping[str, Any]) -> Any:
    """``config`` (default: a new ``_core.WallRefineConfig``) with the keyword overrides set, validated."""
    cfg = set_fields(config if config is not None else _core.WallRefineConfig(), overrides, "refine_map")
    cfg.validate()
    return cfg


def refine_map(map_data: Mapping[str, Any], points: Any, config: Any = None, scan_ids: Any = None,
               **overrides: Any) -> Dict[str, Any]:
    """A copy of a map.json dict whose walls are refined against ``points``
    ((N, 2) map frame, e.g. :func:`carmen_endpoints`), see
    ``include/bevstruct/offline/wall_refine.hpp``. ``scan_ids`` ((N,) int, the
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
    if not isinstance(map_data, Mapping):
        raise TypeError(f"map_data: expected a map.json dict, got {type(map_data).__name__}")
    cfg = _refine_config(config, overrides)
    walls = list(map_data.get("walls", []) or [])
    w = walls_array(map_data)
    p = points_array(points)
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
    the refiner of :func:`refine_map` (``min_scans`` distinct scans per support bin,
    ``refine_overrides`` for the rest of ``WallRefineConfig``): a line that
    the refiner cannot refit (too few points) is dropped, the rest are cut to
    their supported stretches. Added walls are ``status`` "confirmed",
    ``added_by`` "complete", ``hits`` 0, with new ids above every id of the
    map; the map's own walls are left as they are.

    This is an offline step on a finished map: it sees every scan at once,
    which the per-frame pipeline does not. Add walls with one set of scans and
    measure with another (``benchmarks/real_carmen.py --complete``), or the
    explained share is partly true by construction. ``map_data["complete"]``
    records the settings and counts.

    The steps run in C++ (``_core.complete_walls``,
    ``include/bevstruct/offline/map_complete.hpp``); this function checks the
    arguments and turns the added segments into map.json walls."""
    if not isinstance(map_data, Mapping):
        raise TypeError(f"map_data: expected a map.json dict, got {type(map_data).__name__}")
    for name, v in (("tol_m", tol_m), ("resolution_m", resolution_m), ("min_length_m", min_length_m),
                    ("votes_m", votes_m)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"complete_map: {name} must be finite and > 0, got {v}")
    if resolution_m > 0.5:
        raise ValueError(f"complete_map: resolution_m {resolution_m} m is too coarse for walls (at most 0.5 m)")
    p = points_array(points)
    if scan_ids is None:
        raise ValueError("complete_map: scan_ids are required (the static rule and min_scans need them)")
    sid = np.asarray(scan_ids)
    if sid.shape != (len(p),):
        raise ValueError(f"complete_map: scan_ids shape {sid.shape}, expected ({len(p)},)")
    walls = list(map_data.get("walls", []) or [])
    cfg = _core.MapCompleteConfig()
    cfg.tol_m, cfg.resolution_m, cfg.min_length_m, cfg.votes_m = tol_m, resolution_m, min_length_m, votes_m
    cfg.refine = _refine_config(None, {"min_scans": min_scans, **refine_overrides})
    if detector_config is not None:
        cfg.hough = detector_config
    res = _core.complete_walls(walls_array(map_data), p, sid, cfg)
    info: Dict[str, Any] = {"tol_m": tol_m, "resolution_m": resolution_m, "min_length_m": min_length_m,
                            "min_scans": min_scans, "hough_threshold": int(res["hough_threshold"]),
                            "candidates": int(res["candidates"]), "added": 0}
    out = dict(map_data)
    out["complete"] = info
    if info["candidates"] == 0:
        return out
    next_id = _next_id(map_data)
    added: List[Dict[str, Any]] = []
    for x1, y1, x2, y2 in res["walls"]:
        p1, p2 = [float(x1), float(y1)], [float(x2), float(y2)]
        ps = _core.PolarSegment.from_endpoints(np.array(p1), np.array(p2))
        added.append({"id": next_id, "category": "wall", "status": "confirmed", "p1": p1, "p2": p2,
                      "rho": float(ps.rho), "alpha": float(ps.alpha), "d1": float(ps.d1), "d2": float(ps.d2),
                      "hits": 0, "misses": 0, "rooms": [], "added_by": "complete"})
        next_id += 1
    out["walls"] = walls + added
    info["added"] = len(added)
    info["added_length_m"] = float(sum(np.hypot(w["p2"][0] - w["p1"][0], w["p2"][1] - w["p1"][1]) for w in added))
    return out
