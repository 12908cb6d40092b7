"""Reader of the r2v floor plans (Raster-to-Vector, Liu et al. ICCV 2017) into
the simulator's external-plan format.

Input (``../shared/data/r2v/plans/NNNN.txt``, see its SOURCE.txt): one element
per line, tab separated ``x1 y1 x2 y2 category extra1 extra2`` in PIXELS of
the original image (y down). ``wall`` lines are wall centre lines, ``door``
lines are openings lying on walls, icons (bathtub, cooking_counter, toilet,
washing_basin, closet, ...) are boxes, everything else (room labels) is
ignored.

Scale: no scale is stored, so each plan is scaled from its median door
length, taken to be ``door_width_m`` (0.8 m; the doors of these flats are
0.75-0.85 m): metres per pixel = door_width_m / median door length [px].
A plan without doors falls back to ``default_m_per_px`` (0.019, the median
over all plans), and a door-based scale is clamped to [0.35, 2.5] × that
default: some plans label sliding and double doors "door" too, which would
otherwise shrink the flat (``"scale_source"`` says which case applied). Map frame: x = x_px·s, y = −y_px·s (y up), then shifted so
the plan's bounding box starts at (0, 0).

Output: a dict in the external-plan JSON format of
``include/bevstruct/sim/floorplan.hpp`` (walls with thickness, doors that the
C++ side cuts as openings, boxes), ready for ``bevstruct.sim.simulate_plan``
or the YOLO generator.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

PathLike = Union[str, Path]

#: Heights [m] of the r2v icon categories turned into boxes.
ICON_HEIGHTS_M = {
    "bathtub": 0.55, "cooking_counter": 0.9, "toilet": 0.45, "washing_basin": 0.85, "closet": 2.0,
    "refrigerator": 1.8, "washing_machine": 0.9, "stairs": 0.3,
}


def _parse(path: Path) -> List[tuple]:
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        f = line.split()
        if not f:
            continue
        if len(f) < 5:
            raise RuntimeError(f"{path}:{n}: expected 'x1 y1 x2 y2 category ...', got {line!r}")
        try:
            x1, y1, x2, y2 = (float(v) for v in f[:4])
        except ValueError as e:
            raise RuntimeError(f"{path}:{n}: non-numeric coordinates") from e
        rows.append((x1, y1, x2, y2, f[4]))
    return rows


def r2v_scale_m_per_px(rows: List[tuple], door_width_m: float = 0.8, default_m_per_px: float = 0.019,
                       clamp: Tuple[float, float] = (0.35, 2.5)) -> Tuple[float, str]:
    """(metres per pixel, source): door_width_m / median door length [px],
    clamped to clamp × default_m_per_px; the default when there is no door."""
    doors = [np.hypot(r[2] - r[0], r[3] - r[1]) for r in rows if r[4] == "door"]
    doors = [d for d in doors if d > 0]
    if not doors:
        return float(default_m_per_px), "default"
    s = float(door_width_m) / float(np.median(doors))
    lo, hi = clamp[0] * default_m_per_px, clamp[1] * default_m_per_px
    if s < lo or s > hi:
        return float(min(max(s, lo), hi)), "doors_clamped"
    return s, "doors"


def read_r2v_plan(path: PathLike, door_width_m: float = 0.8, wall_thickness_m: float = 0.12,
                  ceiling_height_m: float = 2.4, default_m_per_px: float = 0.019,
                  icons: bool = True) -> Dict[str, Any]:
    """One r2v plan → external-plan dict (metres, y up, origin at the bbox corner).

    Extra keys: ``"source"`` (the file), ``"m_per_px"`` (the scale used),
    ``"scale_source"`` ("doors", "doors_clamped" or "default"), ``"origin_px"``
    (the image point (x, y) that is the metric origin: the left and bottom of the
    walls of non-zero length; metres = ((x − x₀)·s, (y₁ − y)·s))."""
    p = Path(path)
    rows = _parse(p)
    s, source = r2v_scale_m_per_px(rows, door_width_m, default_m_per_px)
    walls = [r for r in rows if r[4] == "wall" and (r[0], r[1]) != (r[2], r[3])]
    if not walls:
        raise RuntimeError(f"{p}: no walls")
    xs = [v for r in walls for v in (r[0], r[2])]
    ys = [v for r in walls for v in (r[1], r[3])]
    x0, y1 = min(xs), max(ys)

    def m(x: float, y: float) -> List[float]:
        return [round((x - x0) * s, 6), round((y1 - y) * s, 6)]

    plan: Dict[str, Any] = {
        "units": "m", "ceiling_height": float(ceiling_height_m), "source": str(p), "m_per_px": s, "scale_source": source,
        "origin_px": [float(x0), float(y1)],
        "walls": [{"p1": m(r[0], r[1]), "p2": m(r[2], r[3]), "thickness": float(wall_thickness_m)} for r in walls],
        "doors": [{"p1": m(r[0], r[1]), "p2": m(r[2], r[3])} for r in rows
                  if r[4] == "door" and (r[0], r[1]) != (r[2], r[3])],
        "boxes": [],
    }
    if icons:
        for r in rows:
            h = ICON_HEIGHTS_M.get(r[4])
            if h is None:
                continue
            a, b = m(min(r[0], r[2]), max(r[1], r[3])), m(max(r[0], r[2]), min(r[1], r[3]))
            sx, sy = b[0] - a[0], b[1] - a[1]
            if sx < 0.1 or sy < 0.1:
                continue
            plan["boxes"].append({"center": [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2], "size": [sx, sy], "height": h})
    return plan


def read_r2v_plans(folder: PathLike, limit: Optional[int] = None, **kw: Any) -> List[Dict[str, Any]]:
    """Every ``*.txt`` plan of ``folder`` (sorted), converted with
    :func:`read_r2v_plan`; plans that cannot be read are skipped."""
    out: List[Dict[str, Any]] = []
    for f in sorted(Path(folder).glob("*.txt")):
        if limit is not None and len(out) >= limit:
            break
        try:
            out.append(read_r2v_plan(f, **kw))
        except RuntimeError:
            continue
    return out
