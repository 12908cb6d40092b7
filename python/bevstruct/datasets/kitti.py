"""KITTI-style sequence folders (the simulator's output format, CONTRACTS.md):

    SEQ/velodyne/000000.bin   float32 x y z intensity per point, sensor frame
    SEQ/poses.txt             one line per frame: 12 numbers, T_map_sensor (3x4, row-major)
    SEQ/times.txt             optional: one timestamp [s] per frame
    SEQ/gt.json               optional ground truth

A sequence without poses.txt is a static sensor (every pose is None).
Scans are in the order of their numbers when every name is a number
(000009.bin before 000010.bin, and 9.bin before 10.bin), else by name. This
is the one Python reader of the format (``bevstruct.sim.read_kitti_sequence``
reads through it); every problem is a :class:`DatasetError` naming the file.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

import numpy as np

from ._base import DatasetError, Frame, PathLike, SequenceBase
from .poses import read_kitti_poses, write_kitti_poses


def read_kitti_bin(path: PathLike, columns: int = 4) -> np.ndarray:
    """(N, columns) float32 from a raw float32 .bin scan (KITTI: x y z intensity)."""
    p = Path(path)
    if columns < 1:
        raise DatasetError(f"{p}: columns must be >= 1, got {columns}")
    nbytes = p.stat().st_size
    # The byte count, not the float count: np.fromfile silently drops a trailing partial float.
    if nbytes % (4 * columns):
        raise DatasetError(f"{p}: {nbytes} bytes is not a whole number of {columns}-float32 points (truncated?)")
    raw = np.fromfile(p, dtype="<f4")
    return raw.reshape(-1, columns)


class KittiSequence(SequenceBase):
    """A KITTI-style folder (path = SEQ, or SEQ/velodyne)."""

    name = "kitti"

    def __init__(self, path: PathLike, columns: int = 4):
        p = Path(path)
        if p.name == "velodyne" and p.is_dir():
            p = p.parent
        self.path = p
        self.columns = columns
        vel = p / "velodyne"
        if not vel.is_dir():
            raise DatasetError(f"{p}: not a KITTI-style sequence (no velodyne/ folder)")
        self.files = sorted(vel.glob("*.bin"))
        if all(f.stem.isdigit() for f in self.files):
            self.files.sort(key=lambda f: int(f.stem))
        if not self.files:
            raise DatasetError(f"{vel}: no .bin scans")
        self.poses: Optional[np.ndarray] = None
        if (p / "poses.txt").is_file():
            self.poses = read_kitti_poses(p / "poses.txt")
            if len(self.poses) != len(self.files):
                raise DatasetError(f"{p}: {len(self.files)} scans but {len(self.poses)} poses in poses.txt")
        self.timestamps: Optional[np.ndarray] = None
        if (p / "times.txt").is_file():
            ts = np.loadtxt(p / "times.txt", ndmin=1, dtype=np.float64)
            if len(ts) != len(self.files):
                raise DatasetError(f"{p}: {len(self.files)} scans but {len(ts)} lines in times.txt")
            self.timestamps = ts
        self.gt_path: Optional[Path] = p / "gt.json" if (p / "gt.json").is_file() else None

    def __len__(self) -> int:
        return len(self.files)

    def _get(self, i: int) -> Frame:
        raw = read_kitti_bin(self.files[i], self.columns)
        extras = {"intensity": raw[:, 3].copy()} if self.columns >= 4 else {}
        return Frame(
            points=raw[:, :3],
            pose=None if self.poses is None else self.poses[i],
            timestamp=None if self.timestamps is None else float(self.timestamps[i]),
            index=i,
            extras=extras,
        )


def write_kitti_sequence(path: PathLike, clouds: Sequence[np.ndarray], poses: Optional[np.ndarray] = None,
                         ground_truth: Optional[Dict[str, Any]] = None) -> Path:
    """Writes clouds ((N, 3) or (N, 4) each, sensor frame), optional (F, 4, 4)
    T_map_sensor poses and an optional gt.json dict as a KITTI folder (scans
    of an earlier sequence in the folder are removed first). Returns the folder."""
    p = Path(path)
    (p / "velodyne").mkdir(parents=True, exist_ok=True)
    for f in (p / "velodyne").glob("*.bin"):
        f.unlink()
    for i, c in enumerate(clouds):
        c = np.asarray(c, dtype=np.float32)
        if c.ndim != 2 or c.shape[1] not in (3, 4):
            raise ValueError(f"clouds[{i}]: expected (N, 3) or (N, 4), got {c.shape}")
        if c.shape[1] == 3:
            c = np.concatenate([c, np.zeros((len(c), 1), np.float32)], axis=1)
        c.astype("<f4").tofile(p / "velodyne" / f"{i:06d}.bin")
    if poses is not None:
        if len(poses) != len(clouds):
            raise ValueError(f"poses: {len(poses)} poses for {len(clouds)} clouds")
        write_kitti_poses(p / "poses.txt", poses)
    if ground_truth is not None:
        (p / "gt.json").write_text(json.dumps(ground_truth, indent=1))
    return p


class RawBinFile(SequenceBase):
    """One raw float32 scan file (e.g. a single KITTI .bin, or ScanNet's (N, 6)
    x y z r g b): `columns` float32 per point, the first three are x y z [m];
    the rest go to extras["columns"]."""

    name = "bin"

    def __init__(self, path: PathLike, columns: int = 4):
        p = Path(path)
        if not p.is_file():
            raise DatasetError(f"{p}: not a file")
        if int(columns) < 2:
            raise DatasetError(f"columns must be >= 2, got {columns}")
        self.path, self.columns = p, int(columns)
        read_kitti_bin(p, self.columns)  # fail early on a size that is not a whole number of points

    def __len__(self) -> int:
        return 1

    def _get(self, i: int) -> Frame:
        raw = read_kitti_bin(self.path, self.columns)
        pts = raw[:, : min(3, self.columns)]
        ok = np.isfinite(pts).all(axis=1)
        return Frame(points=pts[ok], index=0, extras={"columns": raw[ok, 3:]} if self.columns > 3 else {})


def guess_bin(p: Path) -> int:
    return 5 if p.is_file() and p.suffix.lower() == ".bin" else 0


def guess(p: Path) -> int:
    if p.is_dir() and (p / "velodyne").is_dir():
        return 20
    if p.is_dir() and p.name == "velodyne" and any(p.glob("*.bin")):
        return 20
    return 0
