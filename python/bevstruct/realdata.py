"""Floor-plan-free measures of a map against real laser data.

A real recording has poses but no floor plan, so the map is checked against
the laser endpoints themselves, accumulated in the map frame with the given
poses, and only the static ones (``bevstruct.refine.static_mask``: seen by
several distinct scans, so not a person walking by):

* **explained points** (:func:`explained_share`): the share of static
  endpoints whose exact Euclidean distance to the nearest mapped wall segment
  is ≤ ``tol_m`` (0.10 m).
* **offset between two maps** (:func:`wall_offset`, C++
  ``include/bevstruct/offline/map_align.hpp``): dominant directions, then a
  vote over wall offsets per normal (used for the two pcl_room scans).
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

The explained share takes its distances from :func:`distance_to_walls` (C++,
a segment grid of the walls), the supported length its candidates from a
k-d tree of the points (scipy ``cKDTree``); both then test exactly, so
neither is O(N·M).

The offline steps on a finished map, :func:`refine_map` and
:func:`complete_map`, live in ``bevstruct.refine`` (the runner calls them
too) and are re-exported here: refine or complete with one set of scans and
measure with another, or the measures are partly true by construction.

:func:`carmen_endpoints` accumulates the endpoints of a CARMEN (or any 2D)
dataset; :func:`run_and_measure` runs the pipeline on a dataset and returns
both measures plus the map.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, Tuple, Union

import numpy as np

from . import _core
from .refine import (  # noqa: F401  (complete_map, refine_map, point_segment_distance: re-exported)
    complete_map,
    distance_to_walls,
    point_segment_distance,
    points_array,
    refine_map,
    static_mask,
    walls_array,
)

PathLike = Union[str, Path]


def explained_share(points: Any, walls: Any, tol_m: float = 0.10) -> float:
    """Share of `points` (static endpoints, map frame) within tol_m of a wall
    segment (exact distance); NaN for no points."""
    p = points_array(points)
    if len(p) == 0:
        return float("nan")
    return float(np.mean(distance_to_walls(p, walls, tol_m) <= tol_m))


def supported_bins(points: Any, walls: Any, tol_m: float = 0.05, bin_m: float = 0.05,
                   along_m: float = 0.15) -> list:
    """Per wall, a bool array: sample k (along the wall, from p1, width bin_m,
    the last one shorter) has an endpoint with perpendicular distance ≤ tol_m
    to the wall's line whose projection lies on the wall within along_m of
    the sample's centre (along_m = 0: inside the sample)."""
    p = points_array(points)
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


def wall_offset(w1: Any, w2: Any, tol_m: float = 0.05, angle_tol_rad: float = float(np.radians(5))) -> Tuple[float, float, float, float]:
    """SE(2) (x, y, yaw) of scan 2 in scan 1's frame from walls alone: a point
    p of scan 2 is R(yaw) p + (x, y) in scan 1 (``_core.wall_offset``,
    ``include/bevstruct/offline/map_align.hpp``).

    Yaw: difference of the dominant directions (``_core.dominant_direction``,
    the Manhattan optimiser's; known mod π/2, so all four quarter-turn
    candidates are tried). Translation: for each of the two dominant normals
    n, every pair (wall i of map 1, wall j of map 2, both ⟂ n) proposes the
    shift δ = n·m1_i − n·m2_j (m = wall midpoint); the δ with the most matched
    wall length (|δ' − δ| ≤ tol_m) wins; along a normal without perpendicular
    walls in both maps the shift stays 0 (unobservable). Returns (x, y, yaw,
    score), score = matched length share of map 2; the yaw candidate with the
    best score wins. ValueError when a map has no walls."""
    cfg = _core.WallAlignConfig()
    cfg.tol_m, cfg.angle_tol_rad = tol_m, angle_tol_rad
    x, y, yaw, score = _core.wall_offset(walls_array(w1), walls_array(w2), cfg)
    return float(x), float(y), float(yaw), float(score)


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
    p = points_array(points)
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
