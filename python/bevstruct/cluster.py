"""DBSCAN with scikit-learn semantics and the local-fusion segment metric.

The C++ core (``bevstruct._core``) does the work; this module adds a typed
result, one :func:`dbscan` entry point for points, segments and distance
matrices, and a NumPy reference of the segment metric (to feed scikit-learn's
``DBSCAN(metric='precomputed')`` or to check the C++ metric)::

    >>> import bevstruct as bs
    >>> r = bs.cluster.dbscan(points, eps=0.15, min_samples=4)        # (N, 2) -> grid index
    >>> r = bs.cluster.dbscan(segments, metric="segment")              # (N, 4), eps = 1 on D
    >>> r.labels, r.num_clusters

Semantics (identical to sklearn's): a point counts itself towards
``min_samples``; neighbours have distance ``<= eps``; noise is ``-1``; clusters
are numbered in the order of their first core point.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Union

import numpy as np

from ._core import (  # noqa: F401  (re-exported API)
    NOISE,
    LocalFusion,
    LocalFusionConfig,
    LocalFusionResult,
    SegmentMetric,
    SegmentQuery,
    dbscan_points,
    dbscan_precomputed,
    dbscan_segments,
)

__all__ = [
    "NOISE",
    "DbscanResult",
    "LocalFusion",
    "LocalFusionConfig",
    "LocalFusionResult",
    "SegmentMetric",
    "SegmentQuery",
    "dbscan",
    "dbscan_points",
    "dbscan_precomputed",
    "dbscan_segments",
    "segment_distance_matrix_numpy",
]


@dataclasses.dataclass(frozen=True)
class DbscanResult:
    """DBSCAN output.

    Attributes:
        labels: (N,) int32 cluster 0..num_clusters-1 per element, ``NOISE`` (-1) for noise.
        core: (N,) bool, True for core points.
        num_clusters: number of clusters.
        num_neighbours: sum of the neighbourhood sizes (self pairs included), a work measure.
    """

    labels: np.ndarray
    core: np.ndarray
    num_clusters: int
    num_neighbours: int


def dbscan(
    data: np.ndarray,
    eps: Optional[float] = None,
    min_samples: int = 5,
    metric: str = "auto",
    query: Union[str, "SegmentQuery"] = "grid",
    segment_metric: Optional["SegmentMetric"] = None,
) -> DbscanResult:
    """DBSCAN of points, segments or a precomputed distance matrix.

    Args:
        data: (N, 2) points [m], (N, 4) segments x1 y1 x2 y2 [m], or (N, N) distances.
        eps: neighbourhood radius; required for points and matrices, defaults to 1.0
            for segments (the metric is normalised: neighbours have D <= 1).
        min_samples: neighbours (self included) of a core point, >= 1.
        metric: "euclidean", "segment", "precomputed", or "auto" (by the number of
            columns: 2 -> euclidean, 4 -> segment; a matrix must say "precomputed").
        query: "grid" (exact index, default), "brute_force" or "precomputed" (builds
            the full matrix); ignored for metric="precomputed".
        segment_metric: the SegmentMetric for metric="segment" (default taus).

    Returns:
        A :class:`DbscanResult`. Float64 C-contiguous input is used in place; other
        float arrays are converted once.
    """
    arr = np.asarray(data)
    if metric == "auto":
        if arr.ndim != 2 or arr.shape[1] not in (2, 4):
            raise ValueError(f"data: expected (N, 2) points or (N, 4) segments for metric='auto', got shape {arr.shape}")
        metric = "euclidean" if arr.shape[1] == 2 else "segment"
    if metric == "euclidean":
        if eps is None:
            raise ValueError("eps: required for metric='euclidean'")
        out = dbscan_points(arr, eps, min_samples, query)
    elif metric == "segment":
        out = dbscan_segments(arr, segment_metric or SegmentMetric(), 1.0 if eps is None else eps, min_samples, query)
    elif metric == "precomputed":
        if eps is None:
            raise ValueError("eps: required for metric='precomputed'")
        out = dbscan_precomputed(arr, eps, min_samples)
    else:
        raise ValueError(f"metric: expected 'auto', 'euclidean', 'segment' or 'precomputed', got {metric!r}")
    return DbscanResult(out["labels"], out["core"], int(out["num_clusters"]), int(out["num_neighbours"]))


def segment_distance_matrix_numpy(
    segments: np.ndarray,
    tau_d_m: float = 0.10,
    tau_theta_rad: float = math.radians(10.0),
    tau_o_m: float = 0.30,
    block_rows: Optional[int] = None,
) -> np.ndarray:
    """The (N, N) segment metric D = max(dd/tau_d, dtheta/tau_theta, do/tau_o) in vectorised NumPy.

    A reference of the C++ ``SegmentMetric`` (same formulas; equal up to rounding)
    and the fastest pure-Python way to build scikit-learn's precomputed matrix.
    Rows are computed in blocks of ``block_rows``; the default keeps each
    temporary (block_rows * N float64) near 128 KiB so it stays in cache, which
    measured several times faster than large blocks.

    Args:
        segments: (N, 4) x1 y1 x2 y2 [m], non-degenerate.
    """
    s = np.asarray(segments, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 4:
        raise ValueError(f"segments: expected shape (N, 4), got {s.shape}")
    p1, p2 = s[:, 0:2], s[:, 2:4]
    d = p2 - p1
    length = np.hypot(d[:, 0], d[:, 1])
    if np.any(~(length > 0)):
        raise ValueError("segments: degenerate (zero-length or non-finite) segment")
    t = d / length[:, None]
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    theta = np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)
    n = len(s)
    if block_rows is None:
        block_rows = max(1, 16384 // max(n, 1))
    out = np.empty((n, n))
    for r0 in range(0, n, block_rows):
        r1 = min(n, r0 + block_rows)
        a = slice(r0, r1)
        # dtheta = min(|ti - tj|, pi - |ti - tj|)
        dth = np.abs(theta[a, None] - theta[None, :])
        dth = np.minimum(dth, np.pi - dth)
        # dd: min of the four endpoint-to-other-line distances
        def line_dist(p, q0, nq):  # |n_q . (p - q0)|, p from one side, (q0, nq) from the other
            return np.abs((p[..., 0] - q0[..., 0]) * nq[..., 0] + (p[..., 1] - q0[..., 1]) * nq[..., 1])

        P1a, P2a, Na = p1[a, None, :], p2[a, None, :], nrm[a, None, :]
        P1b, P2b, Nb = p1[None, :, :], p2[None, :, :], nrm[None, :, :]
        dd = np.minimum(
            np.minimum(line_dist(P1a, P1b, Nb), line_dist(P2a, P1b, Nb)),
            np.minimum(line_dist(P1b, P1a, Na), line_dist(P2b, P1a, Na)),
        )
        # do: gap of the projections on the bisector u = normalise(ti + sign(ti.tj) tj)
        dot = t[a, None, 0] * t[None, :, 0] + t[a, None, 1] * t[None, :, 1]
        sgn = np.where(dot >= 0, 1.0, -1.0)
        ux = t[a, None, 0] + sgn * t[None, :, 0]
        uy = t[a, None, 1] + sgn * t[None, :, 1]
        un = np.hypot(ux, uy)
        ux /= un
        uy /= un
        a1 = ux * p1[a, None, 0] + uy * p1[a, None, 1]
        a2 = ux * p2[a, None, 0] + uy * p2[a, None, 1]
        b1 = ux * p1[None, :, 0] + uy * p1[None, :, 1]
        b2 = ux * p2[None, :, 0] + uy * p2[None, :, 1]
        gap = np.maximum(np.minimum(a1, a2), np.minimum(b1, b2)) - np.minimum(np.maximum(a1, a2), np.maximum(b1, b2))
        do = np.maximum(gap, 0.0)
        out[a] = np.maximum(np.maximum(dd / tau_d_m, dth / tau_theta_rad), do / tau_o_m)
    return out
