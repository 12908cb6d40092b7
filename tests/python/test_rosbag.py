"""The ROS bag loader on bags the tests write with the rosbags writer (ROS 1,
ROS 2 sqlite3 and ROS 2 MCAP): point-cloud layouts, laser scans, the pose
sources and their interpolation, and the bad inputs."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
import pytest

pytest.importorskip("rosbags")
from _bags import KINDS, T0, BagBuilder, S  # noqa: E402
from bevstruct.datasets import DatasetError, guess_loader, open_dataset  # noqa: E402
from bevstruct.datasets.rosbag import RosBag, describe_bag  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402


def yaw_of(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


def pose_xyz_yaw(xyz: Sequence[float], yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    T[:3, 3] = xyz
    return T


# --------------------------------------------------------------------------- point clouds

@pytest.mark.parametrize("kind", KINDS)
def test_organized_cloud_with_nans_padding_and_extras(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-5, 5, (8, 3)).astype(np.float32)
    xyz[1] = np.nan          # is_dense false: a NaN return
    xyz[5, 2] = np.inf
    xyz[6] = 0.0             # a driver's missing return
    vals = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "intensity": np.arange(8, dtype=np.float32) * 10,
            "ring": np.arange(8) % 2, "t": np.arange(8, dtype=np.uint32) * 1000}
    fields = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4"), ("ring", "u2"), ("t", "u4")]
    b.cloud("/points", T0, "os_lidar", fields, vals, (2, 4), point_step=32, row_pad=8, dense=False)
    ds = open_dataset(b.write(tmp_path))
    assert isinstance(ds, RosBag) and len(ds) == 1
    f = ds[0]
    keep = np.array([0, 2, 3, 4, 7])
    np.testing.assert_array_equal(f.points, xyz[keep])
    assert f.extras["dropped_nonfinite"] == 2 and f.extras["dropped_zero"] == 1
    np.testing.assert_array_equal(f.extras["intensity"], vals["intensity"][keep])
    np.testing.assert_array_equal(f.extras["ring"], vals["ring"][keep])
    np.testing.assert_array_equal(f.extras["point_time"], vals["t"][keep])
    assert f.extras["organized_shape"] == (2, 4)
    assert f.pose is None and f.timestamp == pytest.approx(T0 / S)


@pytest.mark.parametrize("kind", KINDS)
def test_float64_xyz_in_any_field_order(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    xyz = np.array([[1.25, -2.5, 0.125], [3.0, 4.0, 5.0]], dtype=np.float64)
    fields = [("intensity", "u1"), ("z", "f8"), ("x", "f8"), ("y", "f8")]
    b.cloud("/cloud", T0, "lidar", fields, {"intensity": [7, 9], "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]},
            (1, 2))
    f = open_dataset(b.write(tmp_path))[0]
    np.testing.assert_array_equal(f.points, xyz.astype(np.float32))
    np.testing.assert_array_equal(f.extras["intensity"], [7, 9])


@pytest.mark.parametrize("kind", KINDS)
def test_big_endian_and_missing_fields_name_topic_and_stamp(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    b.cloud("/be", T0 + S, "lidar", [("x", "f4"), ("y", "f4"), ("z", "f4")], {"x": [1], "y": [2], "z": [3]}, (1, 1),
            bigendian=True)
    b.cloud("/noz", T0 + 2 * S, "lidar", [("x", "f4"), ("y", "f4")], {"x": [1], "y": [2]}, (1, 1))
    b.cloud("/intxyz", T0 + 3 * S, "lidar", [("x", "i2"), ("y", "i2"), ("z", "i2")], {"x": [1], "y": [2], "z": [3]},
            (1, 1))
    path = b.write(tmp_path)
    with pytest.raises(DatasetError, match=r"/be at 1700000001\.0+ s: the PointCloud2 is big-endian"):
        RosBag(path, topic="/be")[0]
    with pytest.raises(DatasetError, match=r"/noz at 1700000002\.0+ s: the PointCloud2 has no z field \(fields: x, y\)"):
        RosBag(path, topic="/noz")[0]
    with pytest.raises(DatasetError, match=r"/intxyz .*'x' is <i2; x, y and z must be float32 or float64"):
        RosBag(path, topic="/intxyz")[0]


@pytest.mark.parametrize("kind", KINDS)
def test_laserscan_gives_2d_points(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    r = np.array([1.0, 2.0, np.inf, 0.05, 40.0, 3.0], dtype=np.float32)
    b.scan("/scan", T0, r, angle_min=-math.pi / 2, inc=math.pi / 5)
    f = open_dataset(b.write(tmp_path))[0]
    a = -math.pi / 2 + np.arange(6) * math.pi / 5
    keep = [0, 1, 5]
    want = np.stack([r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])], axis=1)
    assert f.is_2d
    np.testing.assert_allclose(f.points, want, atol=1e-6)
    assert f.extras["dropped_range"] == 3
    np.testing.assert_array_equal(f.extras["intensity"], [0, 1, 5])


# --------------------------------------------------------------------------- topics

@pytest.mark.parametrize("kind", KINDS)
def test_default_topic_most_messages_and_topic_option(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    one = np.array([[1.0, 0.0, 0.0]], np.float32)
    for i in range(3):
        b.xyz_cloud("/a", T0 + i * S // 10, one)
    for i in range(5):
        b.xyz_cloud("/b", T0 + i * S // 10 + 1, 2 * one)
    for i in range(9):   # more messages, but a 2D scan: clouds come first
        b.scan("/scan", T0 + i * S // 10 + 2, np.array([1.0]), 0.0, 0.1)
    path = b.write(tmp_path)
    ds = open_dataset(path)
    assert ds.topic == "/b" and len(ds) == 5
    assert open_dataset(path, topic="/a")[2].points[0, 0] == 1.0
    assert open_dataset(path, topic="/scan")[0].is_2d
    with pytest.raises(DatasetError, match=r"no topic '/nope'; topics: /a \(PointCloud2, 3\), /b"):
        open_dataset(path, topic="/nope")
    lines = describe_bag(path)
    assert any(line.startswith("/b: sensor_msgs/msg/PointCloud2, 5 messages, 10.00 Hz, frame lidar") for line in lines)
    assert any(line.startswith("/scan: sensor_msgs/msg/LaserScan, 9 messages") for line in lines)


@pytest.mark.parametrize("kind", KINDS)
def test_random_and_sequential_access_agree(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    for i in range(6):
        b.xyz_cloud("/p", T0 + i * S // 10, np.array([[float(i), 0.0, 1.0]], np.float32))
    ds = open_dataset(b.write(tmp_path))
    seq = [f.points[0, 0] for f in ds]
    assert seq == [0, 1, 2, 3, 4, 5]
    assert [ds[i].points[0, 0] for i in (4, 1, 5, 0, 0, 3)] == [4, 1, 5, 0, 0, 3]


def test_no_scan_topic_and_empty_bag(tmp_path: Path) -> None:
    b = BagBuilder("mcap")
    b.pose("/pose", T0, "map", (0, 0, 0), 0.0)
    with pytest.raises(DatasetError, match=r"no PointCloud2 or LaserScan topic with messages; topics: /pose \(PoseStamped, 1\)"):
        open_dataset(b.write(tmp_path))
    empty = BagBuilder("ros1").write(tmp_path, "empty")
    with pytest.raises(DatasetError, match="the bag holds no topic"):
        open_dataset(empty)


@pytest.mark.parametrize("kind", KINDS)
def test_truncated_bag_is_a_dataset_error(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    rng = np.random.default_rng(1)
    for i in range(20):
        b.xyz_cloud("/p", T0 + i * S // 10, rng.normal(size=(500, 3)).astype(np.float32))
    path = b.write(tmp_path)
    f = path if kind == "ros1" else next(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match=rf"{f.name if kind != 'sqlite3' else 'rec'}|truncated"):
        ds = open_dataset(f if kind != "sqlite3" else path)
        for _ in ds:
            pass


def test_guess(tmp_path: Path) -> None:
    for kind in KINDS:
        b = BagBuilder(kind)
        b.xyz_cloud("/p", T0, np.ones((1, 3), np.float32))
        path = b.write(tmp_path / kind) if (tmp_path / kind).mkdir() is None else None
        assert path is not None and guess_loader(path) == "rosbag"
        if kind != "ros1":
            raw = next(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
            assert guess_loader(raw) == "rosbag"
            assert len(open_dataset(raw)) == 1  # a bare storage file, without metadata.yaml
    (tmp_path / "fake.bag").write_text("not a bag")
    assert guess_loader(tmp_path / "fake.bag") == "rosbag"   # by its suffix, at a lower score
    with pytest.raises(DatasetError, match="cannot read the bag"):
        open_dataset(tmp_path / "fake.bag")


# --------------------------------------------------------------------------- poses

@pytest.mark.parametrize("kind", KINDS)
def test_tf_chain_interpolated_with_slerp(tmp_path: Path, kind: str) -> None:
    """map -> odom (static) -> base_link (dynamic, 10 Hz) -> lidar (static):
    a scan between two samples gets the interpolated pose."""
    b = BagBuilder(kind)
    b.tf(T0, "map", "odom", (10.0, 0.0, 0.0), 0.0, static=True)
    b.tf(T0, "base_link", "lidar", (0.5, 0.0, 1.0), math.pi, static=True)
    for k in range(11):
        b.tf(T0 + k * S // 10, "odom", "base_link", (k * 0.1, 0.0, 0.0), k * 0.05)
    stamps = [T0 + S // 20, T0 + 3 * S // 10, T0 + S]
    for ns in stamps:
        b.xyz_cloud("/points", ns, np.ones((1, 3), np.float32))
    ds = open_dataset(b.write(tmp_path))
    assert ds.pose.name == "tf" and ds.pose.source == "tf map -> odom -> base_link -> lidar"
    for f, ns in zip(ds, stamps):
        s = (ns - T0) / S
        want = pose_xyz_yaw((10.0, 0.0, 0.0), 0.0) @ pose_xyz_yaw((s, 0.0, 0.0), 0.5 * s) @ pose_xyz_yaw((0.5, 0, 1.0), math.pi)
        np.testing.assert_allclose(f.pose, want, atol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_odometry_with_static_extrinsic(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    b.tf(T0, "base_link", "lidar", (0.2, 0.0, 0.5), 0.0, static=True)
    for k in range(6):
        b.odom("/odom", T0 + k * S // 5, "odom", "base_link", (k * 0.2, k * 0.1, 0.0), -k * 0.1)
    b.xyz_cloud("/points", T0 + S // 2, np.ones((1, 3), np.float32))
    ds = open_dataset(b.write(tmp_path))
    assert ds.pose.name == "odometry"
    want = pose_xyz_yaw((0.5, 0.25, 0.0), -0.25) @ pose_xyz_yaw((0.2, 0.0, 0.5), 0.0)
    np.testing.assert_allclose(ds[0].pose, want, atol=1e-9)
    assert yaw_of(ds[0].pose) == pytest.approx(-0.25)


@pytest.mark.parametrize("kind", KINDS)
def test_posestamped_is_the_sensor_pose(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    b.pose("/slam_pose", T0, "map", (0.0, 0.0, 0.0), 0.0)
    b.pose("/slam_pose", T0 + S, "map", (1.0, -1.0, 0.0), 1.0)
    b.scan("/scan", T0 + S // 4, np.array([1.0, 2.0]), 0.0, 0.5)
    ds = open_dataset(b.write(tmp_path))
    assert ds.pose.name == "pose"
    np.testing.assert_allclose(ds[0].pose, pose_xyz_yaw((0.25, -0.25, 0.0), 0.25), atol=1e-9)


def test_tf_is_preferred_over_odometry_and_pose_source_forces(tmp_path: Path) -> None:
    b = BagBuilder("mcap")
    for k in range(3):
        b.tf(T0 + k * S, "odom", "lidar", (float(k), 0.0, 0.0), 0.0)
        b.odom("/odom", T0 + k * S, "odom", "lidar", (0.0, float(k), 0.0), 0.0)
    b.xyz_cloud("/p", T0 + S, np.ones((1, 3), np.float32))
    path = b.write(tmp_path)
    assert open_dataset(path)[0].pose[:3, 3].tolist() == [1.0, 0.0, 0.0]
    assert open_dataset(path, pose_source="odometry")[0].pose[:3, 3].tolist() == [0.0, 1.0, 0.0]
    assert open_dataset(path, pose_source="none")[0].pose is None
    with pytest.raises(DatasetError, match="pose_source=pose: the bag has no such topic"):
        open_dataset(path, pose_source="pose")


@pytest.mark.parametrize("kind", KINDS)
def test_scan_outside_the_pose_stream_is_reported(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    for k in range(3):
        b.odom("/odom", T0 + S + k * S // 10, "odom", "lidar", (k * 0.1, 0.0, 0.0), 0.0)
    b.xyz_cloud("/p", T0 + S // 2, np.ones((1, 3), np.float32))       # before the first pose
    b.xyz_cloud("/p", T0 + S + S // 10, 2 * np.ones((1, 3), np.float32))
    path = b.write(tmp_path)
    with pytest.raises(DatasetError, match=r"scan 0 of /p at 1700000000\.50+ s: /odom: no pose at 1700000000\.50+ s, "
                                           r"outside the stream's range 1700000001\.0+ s \.\. 1700000001\.2"):
        open_dataset(path)
    with pytest.warns(RuntimeWarning, match="1 of 2 scans of /p have no pose and are skipped"):
        ds = open_dataset(path, out_of_range="skip")
    assert len(ds) == 1 and ds[0].points[0, 0] == 2.0
    np.testing.assert_allclose(ds[0].pose[:3, 3], [0.1, 0.0, 0.0], atol=1e-12)
    assert ds.skipped[0].startswith("scan 0 at 1700000000.5")


@pytest.mark.parametrize("kind", KINDS)
def test_pose_gap_and_jump(tmp_path: Path, kind: str) -> None:
    b = BagBuilder(kind)
    for k in (0, 1, 2, 30, 31):  # 10 Hz with a 2.8 s gap
        b.odom("/odom", T0 + k * S // 10, "odom", "lidar", (k * 0.01, 0.0, 0.0), 0.0)
    b.xyz_cloud("/p", T0 + S, np.ones((1, 3), np.float32))
    path = b.write(tmp_path / "gap") if (tmp_path / "gap").mkdir() is None else None
    assert path is not None
    with pytest.raises(DatasetError, match=r"/odom: the stamp 1700000001\.0+ s falls in a 2\.800 s gap"):
        open_dataset(path)
    assert len(open_dataset(path, max_gap_s=3.0)) == 1

    j = BagBuilder(kind)
    for k in range(5):
        j.odom("/odom", T0 + k * S // 10, "odom", "lidar", (0.0 if k < 3 else 50.0, 0.0, 0.0), 0.0)
    j.xyz_cloud("/p", T0 + S // 10, np.ones((1, 3), np.float32))
    path = j.write(tmp_path / "jump") if (tmp_path / "jump").mkdir() is None else None
    assert path is not None
    with pytest.raises(DatasetError, match=r"/odom: the pose jumps 50\.00 m between 1700000000\.20+ s and "
                                           r"1700000000\.30+ s \(500\.0 m/s"):
        open_dataset(path)
    assert len(open_dataset(path, max_speed_m_s=None)) == 1


def test_odometry_child_without_tf_to_the_sensor(tmp_path: Path) -> None:
    b = BagBuilder("sqlite3")
    b.odom("/odom", T0, "odom", "base_link", (0, 0, 0), 0.0)
    b.odom("/odom", T0 + S, "odom", "base_link", (1, 0, 0), 0.0)
    b.xyz_cloud("/p", T0 + S // 2, np.ones((1, 3), np.float32))
    with pytest.raises(DatasetError, match=r"/odom gives the pose of 'base_link', but tf has no transform from the scan "
                                           r"frame 'lidar' to it"):
        open_dataset(b.write(tmp_path))


def test_cli_info_lists_topics(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from bevstruct.cli import main

    b = BagBuilder("ros1")
    b.tf(T0, "base_link", "lidar", (0, 0, 0), 0.0, static=True)
    for i in range(4):
        b.xyz_cloud("/points", T0 + i * S // 10, np.ones((2, 3), np.float32))
    path = b.write(tmp_path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "/points: sensor_msgs/msg/PointCloud2, 4 messages, 10.00 Hz, frame lidar" in out
    assert "tf_static base_link -> lidar: 1 transforms" in out
    assert "topic /points (PointCloud2), poses: none" in out
    assert main(["info", str(path), "--topic", "/missing"]) == 2


def test_cli_run_bag_without_poses_uses_kiss_icp(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("kiss_icp")
    from bevstruct.cli import main
    from bevstruct.datasets.poses import read_kitti_poses

    rng = np.random.default_rng(0)
    n = 3000
    walls = np.vstack([np.c_[np.full(n, 5.0), rng.uniform(-3, 3, n), rng.uniform(-0.7, 1.5, n)],
                       np.c_[np.full(n, -5.0), rng.uniform(-3, 3, n), rng.uniform(-0.7, 1.5, n)],
                       np.c_[rng.uniform(-5, 5, n), np.full(n, 3.0), rng.uniform(-0.7, 1.5, n)],
                       np.c_[rng.uniform(-5, 5, n), np.full(n, -3.0), rng.uniform(-0.7, 1.5, n)],
                       np.c_[rng.uniform(-5, 5, n), rng.uniform(-3, 3, n), np.full(n, -0.7)]])
    b = BagBuilder("mcap")
    for i in range(6):   # the sensor moves +x 0.1 m a frame: the room moves -x in its frame
        b.xyz_cloud("/ouster/points", T0 + i * S // 10, (walls - [0.1 * i, 0.0, 0.0]).astype(np.float32))
    path = b.write(tmp_path)
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "poses: 3D frames without poses: KISS-ICP odometry estimates them" in text
    assert f"estimated poses -> {out}/poses.txt" in text
    est = read_kitti_poses(out / "poses.txt")
    assert est.shape == (6, 4, 4) and (out / "map.json").is_file()
    np.testing.assert_allclose(est[:, 0, 3], 0.1 * np.arange(6), atol=0.02)
    assert main(["run", str(path), "--out", str(tmp_path / "id"), "--pose-source", "identity", "--quiet"]) == 0
    assert not (tmp_path / "id" / "poses.txt").exists()
