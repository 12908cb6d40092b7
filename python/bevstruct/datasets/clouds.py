"""Folders of PCD, PLY or LAS/LAZ frames (one file per frame, sorted by name),
or a single such file, with an optional poses file in KITTI or TUM format.

The poses file is `poses=` when given, else the first of poses.txt,
poses_kitti.txt, poses.tum, trajectory.txt, groundtruth.txt found in the
folder. It must hold one pose per frame.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import numpy as np

from ._base import DatasetError, Frame, PathLike, SequenceBase
from .poses import read_poses

CLOUD_SUFFIXES = (".pcd", ".ply", ".las", ".laz")
POSE_NAMES = ("poses.txt", "poses_kitti.txt", "poses.tum", "trajectory.txt", "groundtruth.txt")


def read_cloud(path: PathLike):
    """(points (N, 3) float32, extras) from a .pcd, .ply, .las or .laz file."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".pcd":
        from .pcd import read_pcd

        return read_pcd(p)
    if suffix == ".ply":
        from .ply import read_ply

        return read_ply(p)
    if suffix in (".las", ".laz"):
        from .las import read_las

        return read_las(p)
    raise DatasetError(f"{p}: not a .pcd, .ply, .las or .laz file")


class CloudFolder(SequenceBase):
    """PCD/PLY/LAS frames in a folder (or one file) with optional KITTI/TUM poses."""

    name = "clouds"

    def __init__(self, path: PathLike, poses: Optional[PathLike] = None):
        p = Path(path)
        self.path = p
        if p.is_file():
            self.files: List[Path] = [p]
            folder = p.parent
        else:
            self.files = sorted(f for f in p.iterdir() if f.suffix.lower() in CLOUD_SUFFIXES)
            folder = p
            if not self.files:
                raise DatasetError(f"{p}: no .pcd, .ply, .las or .laz files")
        self.poses: Optional[np.ndarray] = None
        self.timestamps: Optional[np.ndarray] = None
        pose_path = Path(poses) if poses is not None else None
        if pose_path is None and p.is_dir():
            pose_path = next((folder / n for n in POSE_NAMES if (folder / n).is_file()), None)
        if pose_path is not None:
            if not pose_path.is_file():
                raise FileNotFoundError(f"poses file does not exist: {pose_path}")
            ts, T = read_poses(pose_path)
            if len(T) != len(self.files):
                raise DatasetError(f"{pose_path}: {len(T)} poses for {len(self.files)} frames in {p}")
            self.poses, self.timestamps = T, ts
        self.poses_path = pose_path

    def __len__(self) -> int:
        return len(self.files)

    def _get(self, i: int) -> Frame:
        pts, extras = read_cloud(self.files[i])
        return Frame(
            points=pts,
            pose=None if self.poses is None else self.poses[i],
            timestamp=None if self.timestamps is None else float(self.timestamps[i]),
            index=i,
            extras=extras,
        )


def guess(p: Path) -> int:
    if p.is_file():
        return 10 if p.suffix.lower() in CLOUD_SUFFIXES else 0
    if p.is_dir():
        try:
            return 15 if any(f.suffix.lower() in CLOUD_SUFFIXES for f in p.iterdir()) else 0
        except OSError:
            return 0
    return 0
