"""The trivial offline baseline that the benchmarks run beside the pipeline:
every point of a recording accumulated in the map frame, one 5 cm BEV of all
of them, one probabilistic Hough (bevstruct's detector with its defaults), no
fusion, no tracking. What a user with the whole recording at hand could do
in a few lines; the pipeline, which sees one frame at a time, must beat it."""
from __future__ import annotations

import math
from typing import Any, Dict

import numpy as np

RESOLUTION_M = 0.05


def hough_over_points(points_xy: np.ndarray, resolution_m: float = RESOLUTION_M) -> Dict[str, Any]:
    """A map.json-like dict of the walls one Hough finds in one BEV of `points_xy` (map frame, metres)."""
    from bevstruct import _core
    from bevstruct.detect import detect, make_detector

    pts = np.asarray(points_xy, np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return {"units": "m", "frame": "map", "walls": [], "columns": []}
    c = 0.5 * (pts.min(0) + pts.max(0))
    half = float(np.max(pts.max(0) - pts.min(0))) / 2 + 1.0
    n = int(math.ceil(2 * half / resolution_m))
    rc = _core.RasterizeConfig()
    rc.grid = _core.BevGrid(resolution_m, n, n)
    img = _core.Rasterizer(rc).rasterize(np.ascontiguousarray(pts - c, np.float32))
    det = detect(make_detector("hough"), image=img, grid=rc.grid)
    walls = [{"p1": [float(w[0] + c[0]), float(w[1] + c[1])], "p2": [float(w[2] + c[0]), float(w[3] + c[1])]}
             for w in det.walls]
    return {"units": "m", "frame": "map", "walls": walls, "columns": []}
