"""LAS and LAZ point clouds (ASPRS LAS 1.0-1.4, the format buildings are often
scanned in), read with ``laspy`` (extra ``las``; LAZ through its ``lazrs``
backend). A .las/.laz file, or a folder of them, is opened by the ``clouds``
loader like a PCD or PLY frame (with the same optional poses file).

x, y, z are the scaled coordinates (``X * scale + offset``) in metres.
Georeferenced files hold coordinates (UTM, national grids) too large for
float32 points (at 5e6 m float32 steps are 0.5 m): when a bound exceeds
LARGE_COORD_M the cloud is shifted by ``origin`` = the centre of its header
bounds rounded to the metre, given in ``extras["origin_m"]`` (add it back for
world coordinates). Otherwise ``extras["origin_m"]`` is zero. A file with
fewer points than its header declares, or with points beyond MAX_LOCAL_M of
that origin, is refused. ``intensity``,
``classification`` and ``return_number`` go to the extras.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Tuple

import numpy as np

from ..errors import MissingDependency
from ._base import DatasetError, PathLike

#: Coordinates beyond this [m] are shifted to a local origin (float32 keeps ~1 mm up to here).
LARGE_COORD_M = 1.0e4
#: Points farther than this from the (shifted) origin [m] are refused (the library's coordinate bound).
MAX_LOCAL_M = 1.0e9


def read_las(path: PathLike) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """(points (N, 3) float32, extras) from a .las or .laz file."""
    p = Path(path)
    try:
        import laspy
    except ImportError as e:
        raise MissingDependency(f"reading LAS/LAZ needs the laspy package: pip install 'bevstruct[las]' ({e})") from e
    try:
        las = laspy.read(p)
    except FileNotFoundError:
        raise
    except laspy.errors.LaspyException as e:
        raise DatasetError(f"{p}: not a readable LAS/LAZ file ({e})") from e
    except Exception as e:  # laspy's parser: a cut payload or a corrupt header raises struct.error, ValueError,
        # EOFError, OverflowError, ... (found by test_rosbag_fuzz)
        raise DatasetError(f"{p}: cannot read the LAS/LAZ points ({type(e).__name__}: {e}); truncated?") from e
    declared = int(las.header.point_count)
    if len(las.points) < declared:  # laspy logs this and returns the points it found
        raise DatasetError(f"{p}: the header declares {declared} points, the file holds {len(las.points)} (truncated?)")
    xyz = np.stack([np.asarray(las.x, np.float64), np.asarray(las.y, np.float64), np.asarray(las.z, np.float64)],
                   axis=1)
    origin = np.zeros(3)
    mins, maxs = np.asarray(las.header.mins, float), np.asarray(las.header.maxs, float)
    if np.any(np.abs(np.r_[mins, maxs]) > LARGE_COORD_M):
        origin = np.round((mins + maxs) / 2.0)
    pts = xyz - origin
    far = np.abs(pts[np.all(np.isfinite(pts), axis=1)])
    if far.size and float(far.max()) > MAX_LOCAL_M:
        raise DatasetError(f"{p}: points {float(far.max()):.3g} m from the origin {origin.tolist()} (beyond "
                           f"{MAX_LOCAL_M:g} m; a corrupt scale or offset in the header?)")
    extras: Dict[str, np.ndarray] = {"origin_m": origin}
    for name in ("intensity", "classification", "return_number"):
        extras[name] = np.asarray(las[name])
    ok = np.all(np.isfinite(pts), axis=1)
    if not ok.all():
        pts = pts[ok]
        extras = {k: (v[ok] if k != "origin_m" else v) for k, v in extras.items()}
    return pts.astype(np.float32), extras
