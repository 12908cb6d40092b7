"""NumPy inputs.

* ``.npy``: (N, 2), (N, 3) or (N, >3) (the first three columns are x y z) is
  one frame; (F, N, 2|3|>3) is F frames.
* ``.npz``: ``points`` (one frame (N, D) or frames (F, N, D)), or one array
  per frame named ``points_<i>`` or ``frame_<i>`` (frames may differ in N);
  optional ``poses`` (F, 4, 4) T_map_sensor and ``timestamps`` (F,) [s].
  An archive with a single array of another name is read as ``points``.
* a folder of ``.npy`` frames (sorted by name), with an optional poses file
  as for PCD folders.
Arrays are memory-mapped where possible, so a large .npy is not read whole.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import List, Optional

import numpy as np

from ._base import DatasetError, Frame, PathLike, SequenceBase


def _frame_points(a: np.ndarray, where: str) -> np.ndarray:
    if a.ndim != 2 or a.shape[1] < 2:
        raise DatasetError(f"{where}: expected (N, 2), (N, 3) or (N, >3) points, got shape {a.shape}")
    if a.dtype.kind not in "fiu":
        raise DatasetError(f"{where}: expected a numeric array, got dtype {a.dtype}")
    return a[:, :3] if a.shape[1] >= 3 else a


class NumpyDataset(SequenceBase):
    """A .npy/.npz file or a folder of .npy frames."""

    name = "numpy"

    def __init__(self, path: PathLike, poses: Optional[PathLike] = None):
        p = Path(path)
        self.path = p
        self._frames: List = []  # arrays, or callables for lazy per-file reads
        self.poses: Optional[np.ndarray] = None
        self.timestamps: Optional[np.ndarray] = None
        try:
            if p.is_dir():
                files = sorted(p.glob("*.npy"))
                if not files:
                    raise DatasetError(f"{p}: no .npy files")
                self._frames = [f for f in files]
            elif p.suffix.lower() in (".npy", ".npz") and p.is_file() and p.stat().st_size == 0:
                raise DatasetError(f"{p}: the file is empty (0 bytes)")
            elif p.suffix.lower() == ".npy":
                a = np.load(p, mmap_mode="r", allow_pickle=False)
                self._frames = self._split(a, str(p))
            elif p.suffix.lower() == ".npz":
                self._read_npz(p)
            else:
                raise DatasetError(f"{p}: not a .npy or .npz file")
        except (ValueError, OSError, EOFError) as e:
            if isinstance(e, DatasetError):
                raise
            raise DatasetError(f"{p}: cannot read as NumPy data ({e})") from e
        if poses is not None:
            from .poses import read_poses

            ts, T = read_poses(poses)
            self.poses, self.timestamps = T, ts if ts is not None else self.timestamps
        elif p.is_dir():
            from .clouds import POSE_NAMES
            from .poses import read_poses

            pose_path = next((p / n for n in POSE_NAMES if (p / n).is_file()), None)
            if pose_path is not None:
                self.timestamps, self.poses = read_poses(pose_path)
        if self.poses is not None:
            self.poses = np.asarray(self.poses, dtype=np.float64)
            if self.poses.shape != (len(self._frames), 4, 4):
                raise DatasetError(f"{p}: poses have shape {self.poses.shape}, expected ({len(self._frames)}, 4, 4)")
        if self.timestamps is not None and len(self.timestamps) != len(self._frames):
            raise DatasetError(f"{p}: {len(self.timestamps)} timestamps for {len(self._frames)} frames")

    @staticmethod
    def _split(a: np.ndarray, where: str) -> List[np.ndarray]:
        if a.ndim == 2:
            return [_frame_points(a, where)]
        if a.ndim == 3:
            return [_frame_points(a[i], f"{where}[{i}]") for i in range(a.shape[0])]
        raise DatasetError(f"{where}: expected (N, D) or (F, N, D) points, got shape {a.shape}")

    def _read_npz(self, p: Path) -> None:
        z = np.load(p, allow_pickle=False)
        keys = list(z.keys())
        per_frame = sorted(
            ((int(m.group(2)), k) for k in keys if (m := re.fullmatch(r"(points|frame)_(\d+)", k))), key=lambda t: t[0]
        )
        if "points" in keys:
            self._frames = self._split(z["points"], f"{p}:points")
        elif per_frame:
            self._frames = [_frame_points(z[k], f"{p}:{k}") for _, k in per_frame]
        elif len(keys) == 1:
            self._frames = self._split(z[keys[0]], f"{p}:{keys[0]}")
        else:
            raise DatasetError(f"{p}: .npz needs 'points' or 'points_<i>' arrays; it has {', '.join(keys) or 'none'}")
        if "poses" in keys:
            self.poses = z["poses"]
        if "timestamps" in keys:
            self.timestamps = np.asarray(z["timestamps"], dtype=np.float64)

    def __len__(self) -> int:
        return len(self._frames)

    def _get(self, i: int) -> Frame:
        a = self._frames[i]
        if isinstance(a, Path):
            try:
                a = _frame_points(np.load(a, allow_pickle=False), str(a))
            except (ValueError, OSError) as e:
                raise DatasetError(f"{a}: cannot read as NumPy data ({e})") from e
        a = np.asarray(a)
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            a = a[np.isfinite(a).all(axis=1)]  # holes (NaN) of organised clouds
        return Frame(
            points=a,
            pose=None if self.poses is None else self.poses[i],
            timestamp=None if self.timestamps is None else float(self.timestamps[i]),
            index=i,
        )


def guess(p: Path) -> int:
    if p.is_file():
        return 10 if p.suffix.lower() in (".npy", ".npz") else 0
    if p.is_dir():
        try:
            return 12 if any(p.glob("*.npy")) else 0
        except OSError:
            return 0
    return 0
