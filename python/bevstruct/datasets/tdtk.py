"""3DTK / slam6d "uos" scans: scanNNN.3d (ASCII ``x y z [...]`` per line) with
scanNNN.pose (a line ``x y z`` and a line of Euler angles ``θx θy θz``).

Units and frame (3DTK's own): centimetres and degrees, left-handed with
x right, y up, z forward. We return REP-103 metres (x forward, y left, z up):

    p_rep = C p_3dtk / 100,   C = [[0, 0, 1], [-1, 0, 0], [0, 1, 0]]   (det C = −1)

3DTK applies a pose as p_world = R p + t with R = Rx(θx) Ry(θy) Rz(θz)
(slam6d's EulerToMatrix4, angles in degrees in the file), all in its own
left-handed coordinates. The same motion in REP-103 is

    T_map_sensor = [[C R Cᵀ, C t / 100], [0, 1]]

(conjugating by C, so det(C R Cᵀ) = +1: a proper rotation again).
Readings at the scanner's out-of-range value (3276.6 cm from the origin) and
at the origin are dropped.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import List, Optional

import numpy as np

from ._base import DatasetError, Frame, PathLike, SequenceBase

#: 3DTK (x right, y up, z forward) → REP-103 (x forward, y left, z up).
C_REP_3DTK = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def euler_3dtk(theta_rad) -> np.ndarray:
    """R = Rx(θx) Ry(θy) Rz(θz), slam6d's EulerToMatrix4 (3DTK frame)."""
    sx, sy, sz = (math.sin(a) for a in theta_rad)
    cx, cy, cz = (math.cos(a) for a in theta_rad)
    return np.array(
        [
            [cy * cz, -cy * sz, sy],
            [sx * sy * cz + cx * sz, -sx * sy * sz + cx * cz, -sx * cy],
            [-cx * sy * cz + sx * sz, cx * sy * sz + sx * cz, cx * cy],
        ]
    )


def read_3dtk_pose(path: PathLike) -> np.ndarray:
    """4x4 T_map_sensor (REP-103, metres) from a 3DTK .pose file."""
    p = Path(path)
    try:
        vals = [float(v) for v in p.read_text().split()]
    except (OSError, ValueError) as e:
        raise DatasetError(f"{p}: cannot read a 3DTK pose ({e})") from e
    if len(vals) != 6 or not np.all(np.isfinite(vals)):
        raise DatasetError(f"{p}: a 3DTK pose is 6 finite numbers (x y z in cm, then θx θy θz in degrees), got {len(vals)}")
    R = euler_3dtk([math.radians(a) for a in vals[3:]])
    T = np.eye(4)
    T[:3, :3] = C_REP_3DTK @ R @ C_REP_3DTK.T
    T[:3, 3] = C_REP_3DTK @ np.array(vals[:3]) / 100.0
    return T


def read_3dtk_scan(path: PathLike, max_range_cm: float = 3270.0) -> np.ndarray:
    """(N, 3) float32 REP-103 metres from a 3DTK .3d file (drops out-of-range
    readings, ≥ max_range_cm from the origin, and points at the origin)."""
    p = Path(path)
    try:
        a = np.loadtxt(p, usecols=(0, 1, 2), ndmin=2, comments="#", dtype=np.float64)
    except (OSError, ValueError, IndexError) as e:
        raise DatasetError(f"{p}: not a 3DTK ASCII scan of 'x y z' lines (truncated file?): {e}") from e
    a = a[np.isfinite(a).all(axis=1)]
    r = np.linalg.norm(a, axis=1)
    a = a[(r < max_range_cm) & (r > 1e-6)]
    return (a @ C_REP_3DTK.T / 100.0).astype(np.float32)


class TdtkScans(SequenceBase):
    """A folder of scanNNN.3d (+ scanNNN.pose) files, or one .3d file."""

    name = "3dtk"

    def __init__(self, path: PathLike, max_range_cm: float = 3270.0):
        p = Path(path)
        self.path = p
        self.max_range_cm = max_range_cm
        if p.is_file():
            self.files: List[Path] = [p]
        else:
            self.files = sorted(p.glob("scan*.3d"), key=lambda f: int(re.sub(r"\D", "", f.stem) or 0))
            if not self.files:
                raise DatasetError(f"{p}: no scanNNN.3d files")
        pose_files = [f.with_suffix(".pose") for f in self.files]
        have = [f.is_file() for f in pose_files]
        if any(have) and not all(have):
            missing = [str(f.name) for f, h in zip(pose_files, have) if not h]
            raise DatasetError(f"{p}: some scans have no .pose file: {', '.join(missing)}")
        self.poses: Optional[np.ndarray] = np.stack([read_3dtk_pose(f) for f in pose_files]) if all(have) else None

    def __len__(self) -> int:
        return len(self.files)

    def _get(self, i: int) -> Frame:
        pts = read_3dtk_scan(self.files[i], self.max_range_cm)
        return Frame(points=pts, pose=None if self.poses is None else self.poses[i], index=i)


def guess(p: Path) -> int:
    if p.is_file():
        return 10 if p.suffix == ".3d" else 0
    if p.is_dir():
        try:
            return 20 if any(p.glob("scan*.3d")) else 0
        except OSError:
            return 0
    return 0
