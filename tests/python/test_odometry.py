"""Poses for input without them (bevstruct.odometry): the choice of the pose
source, KISS-ICP on a synthetic moving sensor against the true motion, the
trajectory error measure, and the KITTI pose file."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bevstruct.datasets import Frame, SequenceBase
from bevstruct.datasets.poses import read_kitti_poses
from bevstruct.odometry import (
    EstimatedPoses,
    choose_pose_source,
    kiss_icp_poses,
    kiss_max_range,
    trajectory_errors,
    write_poses,
)


def _room_points(rng: np.random.Generator) -> np.ndarray:
    """Points on the walls, floor and ceiling of a 12 x 8 x 3 m room with two pillars (map frame)."""
    pts = []
    n = 6000
    for x in (-6.0, 6.0):
        pts.append(np.c_[np.full(n, x), rng.uniform(-4, 4, n), rng.uniform(0, 3, n)])
    for y in (-4.0, 4.0):
        pts.append(np.c_[rng.uniform(-6, 6, n), np.full(n, y), rng.uniform(0, 3, n)])
    for z in (0.0, 3.0):
        pts.append(np.c_[rng.uniform(-6, 6, n), rng.uniform(-4, 4, n), np.full(n, z)])
    for cx, cy in ((-2.0, 1.5), (2.5, -1.0)):
        a = rng.uniform(0, 2 * np.pi, n // 2)
        pts.append(np.c_[cx + 0.3 * np.cos(a), cy + 0.3 * np.sin(a), rng.uniform(0, 3, n // 2)])
    return np.vstack(pts)


class MovingSensor(SequenceBase):
    """The room seen from a sensor moving 0.1 m and turning 1 deg per frame; no poses."""

    def __init__(self, frames: int = 20):
        rng = np.random.default_rng(0)
        self.world = _room_points(rng)
        self.true = np.tile(np.eye(4), (frames, 1, 1))
        for i in range(frames):
            yaw = np.radians(i)
            self.true[i, :2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
            self.true[i, :3, 3] = [-2.0 + 0.1 * i, 0.05 * i, 1.0]
        self.noise = np.random.default_rng(1)

    def __len__(self) -> int:
        return len(self.true)

    def _get(self, i: int) -> Frame:
        T = np.linalg.inv(self.true[i])
        local = self.world @ T[:3, :3].T + T[:3, 3]
        local += np.random.default_rng(i).normal(0, 0.005, local.shape)
        return Frame(points=local.astype(np.float32), index=i)


def _frame(pose=None, two_d: bool = False) -> Frame:
    return Frame(points=np.zeros((3, 2 if two_d else 3), np.float32), pose=pose)


def test_choose_pose_source() -> None:
    pytest.importorskip("kiss_icp")
    assert choose_pose_source(_frame(np.eye(4))).source == "input"
    c = choose_pose_source(_frame())
    assert c.source == "kiss-icp" and "without poses" in c.reason
    assert choose_pose_source(_frame(), "identity").source == "identity"
    assert choose_pose_source(_frame(np.eye(4)), "kiss-icp").source == "kiss-icp"
    assert choose_pose_source(_frame(two_d=True)).source == "identity"
    with pytest.raises(ValueError, match="--pose-source input: the input's frames carry no pose"):
        choose_pose_source(_frame(), "input")
    with pytest.raises(ValueError, match="2D scans"):
        choose_pose_source(_frame(two_d=True), "kiss-icp")
    with pytest.raises(ValueError, match="expected one of"):
        choose_pose_source(_frame(), "gps")


def test_kiss_icp_follows_a_moving_sensor(tmp_path: Path) -> None:
    pytest.importorskip("kiss_icp")
    ds = MovingSensor(20)
    est, note = kiss_icp_poses(ds, progress=False)
    want = int(np.ceil(np.percentile(np.linalg.norm(ds[0].points.astype(np.float64), axis=1), 99)))
    assert f"max_range {want} m" in note and "deskew off" in note
    np.testing.assert_allclose(est[0], np.eye(4), atol=1e-12)  # the map frame is the first scan's
    err = trajectory_errors(est, ds.true)
    assert err["length_m"] == pytest.approx(19 * np.hypot(0.1, 0.05))
    assert err["ate_max_m"] < 0.03, err
    yaw_est = np.degrees(np.arctan2(est[-1, 1, 0], est[-1, 0, 0]))
    assert yaw_est == pytest.approx(19.0, abs=0.3)
    wrapped = EstimatedPoses(ds, est, "kiss-icp")
    assert len(wrapped) == 20 and np.array_equal(wrapped[5].pose, est[5])
    np.testing.assert_array_equal(wrapped[5].points, ds[5].points)
    path = write_poses(tmp_path / "poses.txt", est)
    assert len(path.read_text().splitlines()) == 20
    np.testing.assert_allclose(read_kitti_poses(path), est, atol=1e-9)


def test_trajectory_errors_anchor_and_detect_drift() -> None:
    true = np.tile(np.eye(4), (5, 1, 1))
    true[:, 0, 3] = np.arange(5.0)
    offset = np.eye(4)
    offset[:3, 3] = [10.0, -3.0, 0.0]
    same = trajectory_errors(offset @ true, true)   # another start frame, the same motion
    assert same["ate_rmse_m"] == pytest.approx(0.0, abs=1e-12) and same["length_m"] == 4.0
    drift = true.copy()
    drift[:, 1, 3] = 0.1 * np.arange(5.0)
    e = trajectory_errors(drift, true)
    assert e["final_m"] == pytest.approx(0.4) and e["rpe_mean_m"] == pytest.approx(0.1)


def test_kiss_max_range() -> None:
    pts = np.zeros((100, 3))
    pts[:, 0] = np.linspace(0, 50, 100)
    assert kiss_max_range(pts) == 50.0
    assert kiss_max_range(pts * 0.01) == 5.0      # floor
    assert kiss_max_range(pts * 10) == 100.0      # KISS-ICP's own default as the ceiling
