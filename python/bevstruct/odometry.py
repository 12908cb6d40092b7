"""Poses for recordings that have none: LiDAR odometry by KISS-ICP (extra
``odometry``; PyPI ``kiss-icp``), the field's standard one, run over the 3D
frames before mapping.

``bevstruct run`` uses it when the input's frames carry no pose
(``--pose-source auto``, the default), prints that it did and why, and writes
the estimated T_map_sensor as a KITTI pose file ``poses.txt`` beside
map.json. The map frame is then the first scan's sensor frame.
``--pose-source identity`` stacks every frame at the identity pose instead
(one static sensor), ``--pose-source input`` requires the input's poses.

KISS-ICP is configured as its own ``load_config`` does (``KISSConfig``, the
voxel size max_range / 100), with ``max_range`` taken from the data: the 99th
percentile of the first frame's ranges, rounded up to the metre, within
[MIN_RANGE_M, KISS_DEFAULT_MAX_RANGE_M]. Per-point times (a bag's ``t`` field)
deskew the scans; without them deskewing is off.

2D scans ((N, 2) points) without poses are registered by the library's own
scan matcher (``_core.ScanMatcher2D``, include/bevstruct/odometry/
scan_matcher_2d.hpp: scan-to-map point-to-line ICP), ``--pose-source
scan-matcher`` or the default for such input. KISS-ICP's point-to-point ICP
is 3D, planar points leave z, roll and pitch unconstrained, and it did not
register the project's simulated 2D scans; no maintained PyPI scan matcher
for 2D scans was found that did.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional, Tuple, Union

import numpy as np

from . import _core
from .datasets import Frame, SequenceBase
from .datasets.carmen import pose_matrix
from .errors import MissingDependency

POSE_SOURCES = ("auto", "input", "kiss-icp", "scan-matcher", "identity")
#: KISS-ICP's own default max_range [m] (kiss_icp.config.config.DataConfig).
KISS_DEFAULT_MAX_RANGE_M = 100.0
#: The smallest max_range chosen from the data [m] (a 5 cm voxel).
MIN_RANGE_M = 5.0


class EstimatedPoses(SequenceBase):
    """A dataset with its poses replaced by estimated ones (frame i gets poses[i])."""

    name = "estimated-poses"

    def __init__(self, base: Any, poses: np.ndarray, source: str):
        self.base, self.poses, self.source = base, np.asarray(poses, dtype=np.float64), source
        self.path = Path(getattr(base, "path", ""))
        self.gt_path = getattr(base, "gt_path", None)  # runner.run_dataset scores against it

    def __len__(self) -> int:
        return len(self.poses)

    def _get(self, i: int) -> Frame:
        f = self.base[i]
        return Frame(points=f.points, pose=self.poses[i], timestamp=f.timestamp, index=i, extras=f.extras)


@dataclass
class PoseChoice:
    """What ``choose_pose_source`` decided."""

    source: str                      #: "input", "kiss-icp", "scan-matcher" or "identity"
    reason: str                      #: why, for printing
    warnings: List[str] = field(default_factory=list)


def choose_pose_source(first: Frame, requested: str = "auto") -> PoseChoice:
    """The pose source for a dataset whose first frame is `first`.

    Raises ValueError for an unknown request, or "input" without poses."""
    if requested not in POSE_SOURCES:
        raise ValueError(f"pose source {requested!r}: expected one of {', '.join(POSE_SOURCES)}")
    has = first.pose is not None
    if requested == "input":
        if not has:
            raise ValueError("--pose-source input: the input's frames carry no pose (give a poses file, or "
                             "--pose-source kiss-icp)")
        return PoseChoice("input", "the input's own poses (--pose-source input)")
    if requested == "identity":
        return PoseChoice("identity", "every frame at the identity pose (--pose-source identity)")
    if requested == "scan-matcher":
        if not first.is_2d:
            raise ValueError("--pose-source scan-matcher: the input is 3D frames; the scan matcher registers 2D "
                             "scans (--pose-source kiss-icp for 3D)")
        return PoseChoice("scan-matcher", "the 2D scan matcher (--pose-source scan-matcher)"
                          + ("; the input's own poses are ignored" if has else ""))
    if requested == "kiss-icp":
        if first.is_2d:
            raise ValueError("--pose-source kiss-icp: the input is 2D scans; KISS-ICP registers 3D clouds "
                             "(--pose-source scan-matcher for 2D)")
        return PoseChoice("kiss-icp", "KISS-ICP odometry (--pose-source kiss-icp)"
                          + ("; the input's own poses are ignored" if has else ""))
    if has:
        return PoseChoice("input", "the input's own poses")
    if first.is_2d:
        return PoseChoice("scan-matcher", "2D scans without poses: the 2D scan matcher estimates them "
                          "(--pose-source identity turns this off)")
    try:
        import kiss_icp  # noqa: F401
    except ImportError:
        return PoseChoice("identity", "3D frames without poses, and KISS-ICP is not installed",
                          ["the frames carry no pose and KISS-ICP is not installed (pip install "
                           "'bevstruct[odometry]'): every frame is stacked at the identity pose"])
    return PoseChoice("kiss-icp", "3D frames without poses: KISS-ICP odometry estimates them "
                      "(--pose-source identity turns this off)")


def kiss_max_range(points: np.ndarray) -> float:
    """max_range [m] for KISS-ICP from one frame: its 99th-percentile range,
    rounded up to the metre, within [MIN_RANGE_M, KISS_DEFAULT_MAX_RANGE_M]."""
    r = np.linalg.norm(np.asarray(points, dtype=np.float64)[:, :3], axis=1)
    r = r[np.isfinite(r)]
    if not len(r):
        return KISS_DEFAULT_MAX_RANGE_M
    return float(min(KISS_DEFAULT_MAX_RANGE_M, max(MIN_RANGE_M, math.ceil(np.percentile(r, 99)))))


def _point_times(f: Frame) -> np.ndarray:
    """Per-point times normalised to [0, 1] (KISS-ICP's deskew input), or an empty array."""
    t = f.extras.get("point_time")
    if t is None or len(t) != len(f.points) or not len(t):
        return np.zeros(0)
    t = np.asarray(t, dtype=np.float64)
    span = float(t.max() - t.min())
    return (t - t.min()) / span if span > 0 else np.zeros(0)


def kiss_icp_poses(dataset: Any, max_frames: Optional[int] = None, max_range_m: Optional[float] = None,
                   progress: bool = True) -> Tuple[np.ndarray, str]:
    """KISS-ICP over the first `max_frames` frames: ((F, 4, 4) T_map_sensor,
    map = the first frame's sensor frame; a line saying how it was configured).

    Raises MissingDependency without kiss-icp, ValueError on 2D or empty frames."""
    try:
        from kiss_icp.config import KISSConfig
        from kiss_icp.kiss_icp import KissICP
    except ImportError as e:
        raise MissingDependency(f"KISS-ICP odometry needs the kiss-icp package: pip install 'bevstruct[odometry]' ({e})") from e
    n = len(dataset) if max_frames is None else min(len(dataset), max_frames)
    if n == 0:
        raise ValueError("the dataset has no frames")
    first = dataset[0]
    if first.is_2d:
        raise ValueError("KISS-ICP registers 3D clouds; the frames are 2D scans")
    cfg = KISSConfig()
    cfg.data.max_range = float(max_range_m if max_range_m is not None else kiss_max_range(first.points))
    cfg.mapping.voxel_size = cfg.data.max_range / 100.0  # load_config's rule
    deskew = len(_point_times(first)) > 0
    cfg.data.deskew = deskew
    odo = KissICP(cfg)
    it: Any = range(n)
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        it = tqdm(it, desc="KISS-ICP", unit="frame")
    poses = np.zeros((n, 4, 4))
    for i in it:
        f = first if i == 0 else dataset[i]
        if f.is_2d:
            raise ValueError(f"frame {i} is a 2D scan; KISS-ICP registers 3D clouds")
        pts = np.ascontiguousarray(f.points[:, :3], dtype=np.float64)
        odo.register_frame(pts, _point_times(f) if deskew else np.zeros(0))
        poses[i] = odo.last_pose
    note = (f"KISS-ICP: max_range {cfg.data.max_range:g} m (from frame 0's ranges), voxel "
            f"{cfg.mapping.voxel_size:g} m, deskew {'on (per-point times)' if deskew else 'off (no per-point times)'}")
    return poses, note


def scan_matcher_poses(dataset: Any, max_frames: Optional[int] = None, config: Any = None,
                       progress: bool = True) -> Tuple[np.ndarray, str]:
    """The 2D scan matcher over the first `max_frames` frames: ((F, 4, 4)
    T_map_sensor, map = the first scan's sensor frame; a line saying how many
    scans kept their constant-velocity prediction or needed the rotation search).

    ``config`` is a ``_core.ScanMatcher2DConfig`` (default: its defaults).
    Raises ValueError on 3D or empty frames, a non-finite point, or a first
    scan too sparse to start a map (the message names the frame)."""
    n = len(dataset) if max_frames is None else min(len(dataset), max_frames)
    if n == 0:
        raise ValueError("the dataset has no frames")
    sm = _core.ScanMatcher2D(config if config is not None else _core.ScanMatcher2DConfig())
    it: Any = range(n)
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        it = tqdm(it, desc="scan matcher", unit="scan")
    poses = np.tile(np.eye(4), (n, 1, 1))
    unmatched: List[int] = []
    recovered = 0
    for i in it:
        f = dataset[i]
        if not f.is_2d:
            raise ValueError(f"frame {i} is a 3D frame; the scan matcher registers 2D scans")
        try:
            r = sm.run(np.ascontiguousarray(f.points[:, :2], dtype=np.float32))
        except ValueError as e:
            raise ValueError(f"frame {i}: {e}") from e
        poses[i] = pose_matrix(*r["pose"])
        if not r["matched"]:
            unmatched.append(i)
        recovered += bool(r["recovered"])
    note = (f"scan matcher: {n} scans, {recovered} turned by the rotation search, {len(unmatched)} with too few "
            f"correspondences kept their prediction" + (f" (first: frame {unmatched[0]})" if unmatched else ""))
    return poses, note


def trajectory_errors(est: np.ndarray, true: np.ndarray) -> dict:
    """Translation errors [m] of `est` against `true` ((F, 4, 4) each), both
    anchored at their first pose (est expressed as true[0] @ inv(est[0]) @ est):
    the RMSE and max of the absolute position error, the final drift, and the
    mean relative error per frame step (RPE, 1 frame)."""
    est = np.asarray(est, float)
    true = np.asarray(true, float)
    if est.shape != true.shape:
        raise ValueError(f"trajectory_errors: shapes differ, {est.shape} vs {true.shape}")
    anchored = true[0] @ np.linalg.inv(est[0]) @ est
    d = np.linalg.norm(anchored[:, :3, 3] - true[:, :3, 3], axis=1)
    rel_e = np.linalg.inv(anchored[:-1]) @ anchored[1:]
    rel_t = np.linalg.inv(true[:-1]) @ true[1:]
    rpe = np.linalg.norm(rel_e[:, :3, 3] - rel_t[:, :3, 3], axis=1) if len(est) > 1 else np.zeros(1)
    length = float(np.sum(np.linalg.norm(np.diff(true[:, :3, 3], axis=0), axis=1)))
    return {"ate_rmse_m": float(np.sqrt(np.mean(d ** 2))), "ate_max_m": float(d.max()), "final_m": float(d[-1]),
            "rpe_mean_m": float(rpe.mean()), "length_m": length}


def write_poses(path: Union[str, Path], poses: np.ndarray) -> Path:
    """Writes poses as a KITTI pose file (12 numbers a line)."""
    from .datasets.poses import write_kitti_poses

    p = Path(path)
    write_kitti_poses(p, poses)
    return p


__all__ = ["EstimatedPoses", "PoseChoice", "choose_pose_source", "kiss_icp_poses", "kiss_max_range",
           "scan_matcher_poses", "trajectory_errors", "write_poses", "POSE_SOURCES"]
