"""CARMEN 2D laser logs (plain or .gz): FLASER and ROBOTLASER1 lines.

    FLASER n r_1 .. r_n  x y theta  odom_x odom_y odom_theta  timestamp host logger_timestamp
    ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode
                n r_1 .. r_n  m rem_1 .. rem_m  laser_x laser_y laser_theta  robot_x ...

Each scan becomes a Frame with (N, 2) float32 points in the laser frame (a 2D
scan: the pipeline skips flattening) and pose T_map_sensor built from the
laser pose (x, y, theta) of the line (SLAM-corrected in the -corrected logs).

FLASER beam angles (no angles are stored): n beams over 180° starting at −90°;
for n = 180 or 360 beam i is at −π/2 + iπ/n, for n = 181 or 361 (a closed
interval) at −π/2 + iπ/(n − 1). Other n are spread over the closed interval.

No-return readings sit at the sensor's maximum range (81.91, 50, ≈51 or
32.77 m depending on the robot) and are dropped: with max_range_m=None the
marker is the log's largest reading when it occurs at least `min_marker_count`
times (to 1 mm: a saturated value, not a real return); every reading ≥ marker − marker_tol_m is
dropped. Non-positive readings are dropped too.

Timestamps are unreliable in some logs (6 significant digits), so Frame.timestamp
is None (use the frame order); the logged value is in extras["log_timestamp"].
"""
from __future__ import annotations

import gzip
import math
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from ._base import DatasetError, Frame, PathLike, SequenceBase


def flaser_angles(n: int) -> np.ndarray:
    """Beam angles [rad] of an n-beam FLASER scan (see the module doc)."""
    if n <= 0:
        raise DatasetError(f"FLASER: beam count must be positive, got {n}")
    if n in (180, 360):
        return -math.pi / 2 + np.arange(n) * (math.pi / n)
    if n == 1:
        return np.zeros(1)
    return -math.pi / 2 + np.arange(n) * (math.pi / (n - 1))


def pose_matrix(x: float, y: float, theta: float) -> np.ndarray:
    """SE(2) (x, y, yaw) as a 4x4 T_map_sensor."""
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 3], T[1, 3] = x, y
    return T


class CarmenLog(SequenceBase):
    """All laser scans of a CARMEN log, in line order."""

    name = "carmen"

    def __init__(self, path: PathLike, max_range_m: Optional[float] = None, marker_tol_m: float = 0.25,
                 min_marker_count: int = 10):
        p = Path(path)
        self.path = p
        opener = gzip.open if p.suffix == ".gz" else open
        self._ranges: List[np.ndarray] = []
        self._angles: List[np.ndarray] = []
        self._poses: List[Tuple[float, float, float]] = []
        self._stamps: List[float] = []
        try:
            with opener(p, "rt", errors="replace") as f:
                for lineno, line in enumerate(f, 1):
                    if line.startswith("FLASER"):
                        self._parse_flaser(line, p, lineno)
                    elif line.startswith("ROBOTLASER1"):
                        self._parse_robotlaser(line, p, lineno)
        except (OSError, EOFError) as e:
            raise DatasetError(f"cannot read CARMEN log {p}: {e}") from e
        if not self._ranges:
            raise DatasetError(f"{p}: no FLASER or ROBOTLASER1 lines (not a CARMEN laser log?)")
        if max_range_m is None:
            max_range_m = self._detect_marker(marker_tol_m, min_marker_count)
        self.max_range_m = max_range_m
        self.marker_tol_m = marker_tol_m

    def _parse_flaser(self, line: str, p: Path, lineno: int) -> None:
        tok = line.split()
        try:
            n = int(tok[1])
            if len(tok) < 2 + n + 3:
                raise DatasetError(f"{p}:{lineno}: FLASER line has {len(tok)} fields, needs at least {5 + n} (truncated?)")
            r = np.array(tok[2 : 2 + n], dtype=np.float64)
            x, y, th = (float(v) for v in tok[2 + n : 5 + n])
            stamp = float(tok[8 + n]) if len(tok) > 8 + n else float("nan")
        except (ValueError, IndexError) as e:
            raise DatasetError(f"{p}:{lineno}: malformed FLASER line ({e})") from e
        self._append(r, flaser_angles(n), (x, y, th), stamp, p, lineno)

    def _parse_robotlaser(self, line: str, p: Path, lineno: int) -> None:
        tok = line.split()
        try:
            start, fov = float(tok[2]), float(tok[3])
            n = int(tok[8])
            r = np.array(tok[9 : 9 + n], dtype=np.float64)
            m = int(tok[9 + n])
            k = 10 + n + m
            x, y, th = (float(v) for v in tok[k : k + 3])
            stamp = float(tok[k + 11]) if len(tok) > k + 11 else float("nan")
        except (ValueError, IndexError) as e:
            raise DatasetError(f"{p}:{lineno}: malformed ROBOTLASER1 line ({e})") from e
        angles = start + np.arange(n) * (fov / (n - 1) if n > 1 else 0.0)
        self._append(r, angles, (x, y, th), stamp, p, lineno)

    def _append(self, r, angles, pose, stamp, p, lineno) -> None:
        if not (np.isfinite(pose).all()):
            raise DatasetError(f"{p}:{lineno}: laser pose is not finite")
        self._ranges.append(r.astype(np.float32))
        self._angles.append(angles)
        self._poses.append(pose)
        self._stamps.append(stamp)

    def _detect_marker(self, tol: float, min_count: int) -> Optional[float]:
        allr = np.concatenate(self._ranges)
        allr = allr[np.isfinite(allr)]
        if allr.size == 0:
            return None
        rmax = float(allr.max())
        # a marker is a saturated value: the largest reading, repeated (to 1 mm)
        return rmax if int((allr >= rmax - 1e-3).sum()) >= min_count else None

    def __len__(self) -> int:
        return len(self._ranges)

    @property
    def poses(self) -> np.ndarray:
        """(F, 4, 4) T_map_sensor of every scan."""
        return np.stack([pose_matrix(*q) for q in self._poses])

    def _get(self, i: int) -> Frame:
        r = self._ranges[i].astype(np.float64)
        a = self._angles[i]
        keep = np.isfinite(r) & (r > 0)
        if self.max_range_m is not None:
            keep &= r < self.max_range_m - self.marker_tol_m
        pts = np.stack([r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])], axis=1)
        return Frame(points=pts, pose=pose_matrix(*self._poses[i]), timestamp=None, index=i,
                     extras={"log_timestamp": self._stamps[i], "beams": len(r)})


def guess(p: Path) -> int:
    name = p.name.lower()
    if not p.is_file():
        return 0
    if name.endswith((".log", ".log.gz", ".clf", ".clf.gz", ".carmen", ".carmen.gz")):
        try:
            opener = gzip.open if name.endswith(".gz") else open
            with opener(p, "rt", errors="replace") as f:
                head = f.read(1 << 16)
            return 20 if ("FLASER" in head or "ROBOTLASER1" in head) else 5
        except OSError:
            return 0
    return 0
