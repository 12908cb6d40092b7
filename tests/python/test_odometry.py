"""Poses for input without them (bevstruct.odometry): the choice of the pose
source, KISS-ICP on a synthetic moving sensor and the 2D scan matcher on a
synthetic planar laser against the true motion, the trajectory error
measure, and the KITTI pose file."""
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
    scan_matcher_poses,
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


# ----------------------------------------------------------------------------- 2D scans

_ROOM_2D = np.array([[-5, -3, 5, -3], [5, -3, 5, 3], [5, 3, -5, 3], [-5, 3, -5, -3],  # a 10 x 6 m room
                     [1, 0.5, 2.5, 0.5], [2.5, 0.5, 2.5, 1.5], [-3, -1, -2, -1.8]], dtype=float)  # an L and a slab


def _scan_2d(T: np.ndarray, rng: np.random.Generator, beams: int = 720) -> np.ndarray:
    """A planar laser at T (4x4 T_map_sensor) ray-cast against _ROOM_2D: (N, 2) sensor-frame points, 1 cm noise."""
    a = np.linspace(-np.pi, np.pi, beams, endpoint=False) + np.arctan2(T[1, 0], T[0, 0])
    d = np.c_[np.cos(a), np.sin(a)]
    o = T[:2, 3]
    p, q = _ROOM_2D[:, :2], _ROOM_2D[:, 2:]
    e = q - p
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    w = p[None, :, :] - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
        s = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1), t, np.inf).min(axis=1)
    hit = np.isfinite(t)
    world = o + d[hit] * (t[hit, None] + rng.normal(0, 0.01, (int(hit.sum()), 1)))
    return ((world - o) @ T[:2, :2]).astype(np.float32)  # R^T (world - o), row-wise


def _walk_2d(frames: int) -> np.ndarray:
    true = np.tile(np.eye(4), (frames, 1, 1))
    for i in range(frames):
        yaw = np.radians(2.0 * i)
        true[i, :2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        true[i, :2, 3] = [-3.5 + 0.15 * i, -1.5 + 0.05 * i]
    return true


class MovingScanner2D(SequenceBase):
    """A planar laser moving 0.16 m and turning 2 deg per scan in _ROOM_2D; no poses."""

    def __init__(self, frames: int = 30):
        self.true = _walk_2d(frames)

    def __len__(self) -> int:
        return len(self.true)

    def _get(self, i: int) -> Frame:
        return Frame(points=_scan_2d(self.true[i], np.random.default_rng(i)), index=i)


def test_pose_source_for_2d_scans() -> None:
    c = choose_pose_source(_frame(two_d=True))
    assert c.source == "scan-matcher" and "2D scans without poses" in c.reason
    assert choose_pose_source(_frame(np.eye(4), two_d=True), "scan-matcher").source == "scan-matcher"
    assert choose_pose_source(_frame(two_d=True), "identity").source == "identity"
    with pytest.raises(ValueError, match="registers 2D scans"):
        choose_pose_source(_frame(), "scan-matcher")


def test_scan_matcher_follows_a_moving_2d_scanner() -> None:
    ds = MovingScanner2D(30)
    est, note = scan_matcher_poses(ds, progress=False)
    assert "30 scans" in note and "0 with too few correspondences" in note
    np.testing.assert_allclose(est[0], np.eye(4), atol=1e-12)
    err = trajectory_errors(est, ds.true)
    assert err["length_m"] == pytest.approx(29 * np.hypot(0.15, 0.05))
    assert err["ate_max_m"] < 0.03, err
    yaw_est = np.degrees(np.arctan2(est[-1, 1, 0], est[-1, 0, 0]))
    assert yaw_est == pytest.approx(58.0, abs=0.3)
    # Stacked at the identity instead, the last scan would be off by its whole motion.
    assert trajectory_errors(np.tile(np.eye(4), (30, 1, 1)), ds.true)["ate_max_m"] > 4.0


def test_scan_matcher_errors_name_the_frame() -> None:
    class Bad(MovingScanner2D):
        def _get(self, i: int) -> Frame:
            f = super()._get(i)
            if i == 2:
                f.points[3] = np.nan
            return f

    with pytest.raises(ValueError, match="frame 2: .*scan point 3 is not finite"):
        scan_matcher_poses(Bad(4), progress=False)
    with pytest.raises(ValueError, match="frame 0 is a 3D frame"):
        scan_matcher_poses(MovingSensor(2), progress=False)


def test_cli_run_2d_scans_without_poses_uses_the_scan_matcher(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from bevstruct.cli import main

    ds = MovingScanner2D(12)
    path = tmp_path / "scans.npz"
    np.savez(path, **{f"frame_{i}": ds[i].points for i in range(len(ds))})
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "poses: 2D scans without poses: the 2D scan matcher estimates them" in text
    assert "scan matcher: 12 scans" in text
    est = read_kitti_poses(out / "poses.txt")
    assert est.shape == (12, 4, 4) and (out / "map.json").is_file()
    assert trajectory_errors(est, ds.true)["ate_max_m"] < 0.03
