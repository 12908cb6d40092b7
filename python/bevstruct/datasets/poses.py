"""Pose files: KITTI (12 numbers, 3x4 row-major T_map_sensor per line) and TUM
(``timestamp tx ty tz qx qy qz qw`` per line, Hamilton quaternion)."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from ._base import DatasetError, PathLike


def _numeric_rows(path: Path) -> List[List[float]]:
    rows = []
    try:
        text = path.read_text()
    except OSError as e:
        raise DatasetError(f"cannot read pose file {path}: {e}") from e
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.replace(",", " ").split()]
        except ValueError as e:
            raise DatasetError(f"{path}:{lineno}: not a line of numbers: {line[:60]!r}") from e
        if not np.all(np.isfinite(vals)):
            raise DatasetError(f"{path}:{lineno}: pose holds a non-finite number")
        rows.append(vals)
    return rows


def quat_to_matrix(qx: float, qy: float, qz: float, qw: float) -> np.ndarray:
    """Unit quaternion (normalised here) → 3x3 rotation matrix."""
    q = np.array([qw, qx, qy, qz], dtype=np.float64)
    n = np.linalg.norm(q)
    if not n > 0:
        raise DatasetError("zero quaternion in pose file")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def read_kitti_poses(path: PathLike) -> np.ndarray:
    """(F, 4, 4) float64 T_map_sensor from a KITTI poses file."""
    p = Path(path)
    rows = _numeric_rows(p)
    for i, r in enumerate(rows):
        if len(r) != 12:
            raise DatasetError(f"{p}: pose {i} has {len(r)} numbers, a KITTI pose has 12 (3x4 row-major)")
    out = np.tile(np.eye(4), (len(rows), 1, 1))
    if rows:
        out[:, :3, :] = np.asarray(rows, dtype=np.float64).reshape(-1, 3, 4)
    return out


def read_tum_poses(path: PathLike) -> Tuple[np.ndarray, np.ndarray]:
    """(timestamps (F,), T_map_sensor (F, 4, 4)) from a TUM trajectory file."""
    p = Path(path)
    rows = _numeric_rows(p)
    for i, r in enumerate(rows):
        if len(r) != 8:
            raise DatasetError(f"{p}: pose {i} has {len(r)} numbers, a TUM pose has 8 (t tx ty tz qx qy qz qw)")
    ts = np.array([r[0] for r in rows], dtype=np.float64)
    out = np.tile(np.eye(4), (len(rows), 1, 1))
    for i, r in enumerate(rows):
        out[i, :3, :3] = quat_to_matrix(*r[4:8])
        out[i, :3, 3] = r[1:4]
    return ts, out


def read_poses(path: PathLike) -> Tuple[Optional[np.ndarray], np.ndarray]:
    """Reads KITTI or TUM poses, told apart by the number of columns.

    Returns (timestamps or None, (F, 4, 4) T_map_sensor)."""
    p = Path(path)
    rows = _numeric_rows(p)
    if not rows:
        return None, np.zeros((0, 4, 4))
    if len(rows[0]) == 12:
        return None, read_kitti_poses(p)
    if len(rows[0]) == 8:
        return read_tum_poses(p)
    raise DatasetError(f"{p}: {len(rows[0])} numbers per line; expected 12 (KITTI) or 8 (TUM)")


def write_kitti_poses(path: PathLike, poses: np.ndarray) -> None:
    """Writes (F, 4, 4) poses as KITTI lines (12 numbers, row-major 3x4)."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses: expected shape (F, 4, 4), got {poses.shape}")
    np.savetxt(path, poses[:, :3, :].reshape(-1, 12), fmt="%.12e")
