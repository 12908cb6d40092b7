"""Dataset loaders: the protocol, the registry, every format on small files the
tests write (format corners: compressed PCD, NaN fields, max-range markers,
truncated files), and the real recordings in ../shared/data when present."""
import gzip
import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from bevstruct.datasets import DatasetError, Frame, guess_loader, open_dataset, register_loader, unregister_loader
from bevstruct.datasets import carmen, kitti, numpy_files, ouster, pcd, ply, poses, tdtk

RNG = np.random.default_rng(42)


# ----------------------------------------------------------------------------- protocol and registry

def test_frame_validates_shapes():
    f = Frame(points=np.zeros((5, 3)), pose=np.eye(4))
    assert f.points.dtype == np.float32 and f.pose.dtype == np.float64 and not f.is_2d
    assert Frame(points=np.zeros((5, 2))).is_2d
    with pytest.raises(DatasetError, match="points"):
        Frame(points=np.zeros((5, 4)))
    with pytest.raises(DatasetError, match="pose"):
        Frame(points=np.zeros((5, 3)), pose=np.eye(3))
    T = np.eye(4)
    T[:2, :2] = [[0, -1], [1, 0]]
    T[:2, 3] = [1, 2]
    assert np.allclose(Frame(points=np.zeros((1, 3)), pose=T).pose_se2, (1, 2, math.pi / 2))


def test_registry_custom_loader_wins_and_errors_are_clear(tmp_path):
    class Two:
        def __init__(self, path, scale=1.0):
            self.scale = scale

        def __len__(self):
            return 2

        def __getitem__(self, i):
            return Frame(points=np.full((3, 3), self.scale * i))

    f = tmp_path / "x.mine"
    f.write_text("hi")
    with pytest.raises(DatasetError, match="cannot tell the format"):
        open_dataset(f)
    register_loader("mine", lambda p: 50 if p.suffix == ".mine" else 0, Two, "test format")
    try:
        with pytest.raises(ValueError, match="exists"):
            register_loader("mine", lambda p: 0, Two)
        assert guess_loader(f) == "mine"
        ds = open_dataset(f, scale=2.0)
        assert len(ds) == 2 and ds[1].points[0, 0] == 2.0
    finally:
        unregister_loader("mine")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        open_dataset(tmp_path / "absent")
    with pytest.raises(DatasetError, match="unknown loader"):
        open_dataset(f, loader="nope")


def test_a_guess_that_raises_does_not_break_the_others(tmp_path):
    def bad(_p):
        raise RuntimeError("boom")

    register_loader("bad", bad, lambda p: None)
    try:
        np.save(tmp_path / "a.npy", np.zeros((4, 3), np.float32))
        assert guess_loader(tmp_path / "a.npy") == "numpy"
    finally:
        unregister_loader("bad")


# ----------------------------------------------------------------------------- poses

def test_kitti_and_tum_poses_agree(tmp_path):
    yaw = 0.7
    T = np.eye(4)
    T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T[:3, 3] = [1, 2, 3]
    poses.write_kitti_poses(tmp_path / "k.txt", np.stack([np.eye(4), T]))
    (tmp_path / "t.txt").write_text(f"0.0 0 0 0 0 0 0 1\n0.1 1 2 3 0 0 {math.sin(yaw / 2)} {math.cos(yaw / 2)}\n")
    ts_k, k = poses.read_poses(tmp_path / "k.txt")
    ts_t, t = poses.read_poses(tmp_path / "t.txt")
    assert ts_k is None and np.allclose(ts_t, [0.0, 0.1])
    assert np.allclose(k, t) and np.allclose(k[1], T)
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    with pytest.raises(DatasetError, match="12 .KITTI. or 8 .TUM."):
        poses.read_poses(tmp_path / "bad.txt")
    (tmp_path / "nan.txt").write_text(" ".join(["nan"] * 12) + "\n")
    with pytest.raises(DatasetError, match="non-finite"):
        poses.read_poses(tmp_path / "nan.txt")


# ----------------------------------------------------------------------------- KITTI

def test_kitti_round_trip(tmp_path):
    clouds = [RNG.normal(size=(100 + i, 4)).astype(np.float32) for i in range(3)]
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, 0, 3] = [0, 1, 2]
    seq = kitti.write_kitti_sequence(tmp_path / "seq", clouds, T)
    assert guess_loader(seq) == "kitti" and guess_loader(seq / "velodyne") == "kitti"
    ds = open_dataset(seq)
    assert len(ds) == 3
    for i in range(3):
        assert np.array_equal(ds[i].points, clouds[i][:, :3]) and np.array_equal(ds[i].extras["intensity"], clouds[i][:, 3])
        assert np.allclose(ds[i].pose, T[i])
    assert np.array_equal(ds[-1].points, ds[2].points)
    with pytest.raises(IndexError):
        ds[3]
    assert [f.index for f in ds] == [0, 1, 2]


def test_kitti_without_poses_is_static_and_mismatch_is_an_error(tmp_path):
    seq = kitti.write_kitti_sequence(tmp_path / "s", [np.zeros((4, 3))] * 2)
    assert open_dataset(seq)[0].pose is None
    poses.write_kitti_poses(seq / "poses.txt", np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(DatasetError, match="2 scans but 3 poses"):
        open_dataset(seq)


def test_kitti_truncated_scan(tmp_path):
    seq = kitti.write_kitti_sequence(tmp_path / "s", [np.ones((10, 4))])
    f = seq / "velodyne" / "000000.bin"
    f.write_bytes(f.read_bytes()[:-6])
    with pytest.raises(DatasetError, match="truncated"):
        open_dataset(seq)[0]


# ----------------------------------------------------------------------------- LZF and PCD

@pytest.mark.parametrize("kind", ["random", "zeros", "period1", "period3", "floats", "empty_tail"])
def test_lzf_round_trip(kind):
    n = 20000
    data = {
        "random": RNG.integers(0, 256, n).astype(np.uint8).tobytes(),
        "zeros": bytes(n),
        "period1": b"a" * n,  # overlapping back references (offset 1)
        "period3": b"xyz" * (n // 3),
        "floats": np.round(RNG.normal(size=n // 4), 1).astype(np.float32).tobytes(),
        "empty_tail": b"q",
    }[kind]
    comp = pcd.lzf_compress(data)
    assert pcd.lzf_decompress(comp, len(data)) == data


def test_lzf_decoder_on_a_hand_made_stream():
    # literal "abc" (ctrl 2), then a back reference of length 5 at distance 3
    # (ctrl = (5-2)<<5 | 0, offset byte 2): "abcabcab"; then length 9 (ext) distance 1.
    stream = bytes([2]) + b"abc" + bytes([3 << 5, 2]) + bytes([7 << 5, 9 - 2 - 7, 0])
    assert pcd.lzf_decompress(stream, 17) == b"abcabcab" + b"b" * 9
    with pytest.raises(DatasetError, match="before the start"):
        pcd.lzf_decompress(bytes([1 << 5, 5]), 3)
    with pytest.raises(DatasetError, match="truncated"):
        pcd.lzf_decompress(bytes([9]) + b"abc", 10)
    with pytest.raises(DatasetError, match="declares"):
        pcd.lzf_decompress(bytes([2]) + b"abc", 4)


def _cloud_with_nans(n=500):
    xyz = RNG.uniform(-10, 10, size=(n, 3)).astype(np.float32)
    xyz[::7, 1] = np.nan  # holes of an organised cloud
    inten = RNG.uniform(0, 1, n).astype(np.float32)
    ring = RNG.integers(0, 32, n).astype(np.uint16)
    return xyz, inten, ring


@pytest.mark.parametrize("data", ["ascii", "binary", "binary_compressed"])
def test_pcd_round_trip_drops_nan_points(tmp_path, data):
    xyz, inten, ring = _cloud_with_nans()
    f = pcd.write_pcd(tmp_path / f"c_{data}.pcd", {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "intensity": inten, "ring": ring}, data)
    pts, extras = pcd.read_pcd(f)
    ok = np.isfinite(xyz).all(axis=1)
    assert np.array_equal(pts, xyz[ok])
    assert np.array_equal(extras["intensity"], inten[ok]) and np.array_equal(extras["ring"], ring[ok])
    assert extras["ring"].dtype == np.uint16
    allpts, _ = pcd.read_pcd(f, keep_nan=True)
    assert len(allpts) == len(xyz)
    fr = open_dataset(f)[0]
    assert fr.points.shape == (ok.sum(), 3) and "intensity" in fr.extras


def test_pcd_compressed_repetitive_cloud(tmp_path):
    # A constant z plane compresses into long back references.
    xyz = np.zeros((3000, 3), np.float32)
    xyz[:, 0] = np.repeat(np.arange(30), 100)
    xyz[:, 1] = np.tile(np.arange(100), 30)
    f = pcd.write_pcd(tmp_path / "plane.pcd", xyz, "binary_compressed")
    assert f.stat().st_size < xyz.nbytes / 2
    assert np.array_equal(pcd.read_pcd(f)[0], xyz)


def test_pcd_count_and_padding_fields(tmp_path):
    # FIELDS x y z _ normal (COUNT 3) in binary: padding skipped, normal kept.
    n = 20
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("_", "u1", (4,)), ("normal", "<f4", (3,))])
    rec = np.zeros(n, dt)
    rec["x"], rec["y"], rec["z"] = np.arange(n), -np.arange(n), 1.5
    rec["normal"] = [0, 0, 1]
    head = ("VERSION 0.7\nFIELDS x y z _ normal\nSIZE 4 4 4 1 4\nTYPE F F F U F\nCOUNT 1 1 1 4 3\n"
            f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n")
    (tmp_path / "c.pcd").write_bytes(head.encode() + rec.tobytes())
    pts, extras = pcd.read_pcd(tmp_path / "c.pcd")
    assert np.array_equal(pts[:, 0], np.arange(n)) and np.all(pts[:, 2] == 1.5)
    assert extras["normal"].shape == (n, 3) and "_" not in extras


@pytest.mark.parametrize("data, cut, words", [
    ("binary_compressed", 10, "truncated"),
    ("binary_compressed", None, "truncated"),  # cut inside the size header
    ("binary", 10, "truncated"),
    ("ascii", 40, "truncated"),
])
def test_pcd_truncated_files(tmp_path, data, cut, words):
    xyz = RNG.uniform(-1, 1, size=(200, 3)).astype(np.float32)
    f = pcd.write_pcd(tmp_path / "t.pcd", xyz, data)
    raw = f.read_bytes()
    if cut is None:
        raw = raw[: raw.index(b"DATA binary_compressed\n") + len("DATA binary_compressed\n") + 5]
    else:
        raw = raw[:-cut]
    f.write_bytes(raw)
    with pytest.raises(DatasetError, match=words):
        pcd.read_pcd(f)


def test_pcd_bad_headers(tmp_path):
    f = tmp_path / "h.pcd"
    f.write_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n")
    with pytest.raises(DatasetError, match="DATA"):
        pcd.read_pcd(f)
    f.write_bytes(b"FIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2\n")
    with pytest.raises(DatasetError, match="no field.* z"):
        pcd.read_pcd(f)
    f.write_bytes(b"FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n")
    with pytest.raises(DatasetError, match="lengths differ"):
        pcd.read_pcd(f)


# ----------------------------------------------------------------------------- PLY

@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip_and_truncation(tmp_path, binary):
    xyz = RNG.uniform(-5, 5, size=(300, 3)).astype(np.float32)
    f = ply.write_ply(tmp_path / "c.ply", xyz, binary=binary)
    assert np.array_equal(ply.read_ply(f)[0], xyz)
    f.write_bytes(f.read_bytes()[:-100])
    with pytest.raises(DatasetError, match="truncated"):
        ply.read_ply(f)


def test_ply_big_endian_with_faces(tmp_path):
    xyz = np.array([[1, 2, 3], [4, 5, 6], [7, 8, np.nan]], np.float64)
    head = ("ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
            "property double z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    rec = np.zeros(3, np.dtype([("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("red", "u1")]))
    rec["x"], rec["y"], rec["z"], rec["red"] = xyz[:, 0], xyz[:, 1], xyz[:, 2], [10, 20, 30]
    (tmp_path / "m.ply").write_bytes(head.encode() + rec.tobytes() + b"\x03" + struct.pack(">iii", 0, 1, 2))
    pts, extras = ply.read_ply(tmp_path / "m.ply")
    assert np.array_equal(pts, xyz[:2].astype(np.float32)) and list(extras["red"]) == [10, 20]


# ----------------------------------------------------------------------------- folders of frames

@pytest.mark.parametrize("pose_format", ["kitti", "tum", None])
def test_cloud_folder_with_poses(tmp_path, pose_format):
    d = tmp_path / "frames"
    d.mkdir()
    clouds = [RNG.uniform(-3, 3, (50, 3)).astype(np.float32) for _ in range(3)]
    pcd.write_pcd(d / "000.pcd", clouds[0], "binary_compressed")
    ply.write_ply(d / "001.ply", clouds[1])
    pcd.write_pcd(d / "002.pcd", clouds[2], "ascii")
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, 1, 3] = [0.0, 0.5, 1.0]
    if pose_format == "kitti":
        poses.write_kitti_poses(d / "poses.txt", T)
    elif pose_format == "tum":
        (d / "poses.tum").write_text("".join(f"{10 + i} 0 {T[i, 1, 3]} 0 0 0 0 1\n" for i in range(3)))
    assert guess_loader(d) == "clouds"
    ds = open_dataset(d)
    assert len(ds) == 3
    for i in range(3):
        assert np.array_equal(ds[i].points, clouds[i])
        if pose_format is None:
            assert ds[i].pose is None
        else:
            assert np.allclose(ds[i].pose, T[i])
    if pose_format == "tum":
        assert ds[2].timestamp == 12.0


def test_cloud_folder_pose_count_mismatch(tmp_path):
    pcd.write_pcd(tmp_path / "a.pcd", np.zeros((3, 3)), "binary")
    poses.write_kitti_poses(tmp_path / "poses.txt", np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(DatasetError, match="2 poses for 1 frames"):
        open_dataset(tmp_path)


# ----------------------------------------------------------------------------- NumPy

def test_numpy_inputs(tmp_path):
    one = RNG.normal(size=(40, 4)).astype(np.float32)
    np.save(tmp_path / "one.npy", one)
    ds = open_dataset(tmp_path / "one.npy")
    assert len(ds) == 1 and np.array_equal(ds[0].points, one[:, :3])
    many = RNG.normal(size=(3, 10, 2))
    np.save(tmp_path / "many.npy", many)
    ds = open_dataset(tmp_path / "many.npy")
    assert len(ds) == 3 and ds[1].is_2d and np.allclose(ds[1].points, many[1])
    T = np.tile(np.eye(4), (2, 1, 1))
    np.savez(tmp_path / "f.npz", points_0=np.ones((5, 3)), points_1=np.ones((7, 3)), poses=T, timestamps=[1.0, 2.0])
    ds = open_dataset(tmp_path / "f.npz")
    assert [len(f.points) for f in ds] == [5, 7] and ds[1].timestamp == 2.0 and np.allclose(ds[0].pose, np.eye(4))
    np.savez(tmp_path / "bad.npz", points=np.ones((3, 10, 3)), poses=np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(DatasetError, match="poses have shape"):
        open_dataset(tmp_path / "bad.npz")
    np.save(tmp_path / "shape.npy", np.ones(10))
    with pytest.raises(DatasetError, match="shape"):
        open_dataset(tmp_path / "shape.npy")
    (tmp_path / "junk.npy").write_bytes(b"not numpy at all")
    with pytest.raises(DatasetError, match="cannot read"):
        open_dataset(tmp_path / "junk.npy")


def test_numpy_nan_rows_dropped(tmp_path):
    a = np.ones((6, 3), np.float32)
    a[2, 0] = np.nan
    np.save(tmp_path / "n.npy", a)
    assert len(open_dataset(tmp_path / "n.npy")[0].points) == 5


# ----------------------------------------------------------------------------- CARMEN

def _flaser(ranges, pose, t=1.0):
    n = len(ranges)
    r = " ".join(f"{v:.3f}" for v in ranges)
    x, y, th = pose
    return f"FLASER {n} {r} {x} {y} {th} {x} {y} {th} {t} host {t}\n"


@pytest.mark.parametrize("beams", [180, 181, 361])
def test_carmen_flaser_geometry_and_max_range(tmp_path, beams):
    r = np.full(beams, 3.0)
    r[::10] = 81.91  # no-return markers
    lines = ["# a comment\n", "ODOM 0 0 0 0 0 0 1 host 1\n"]
    lines += [_flaser(r, (1.0, 2.0, 0.5), t=i) for i in range(3)]
    f = tmp_path / "log.gz"
    with gzip.open(f, "wt") as g:
        g.writelines(lines)
    f2 = tmp_path / "x.log.gz"
    f.rename(f2)
    assert guess_loader(f2) == "carmen"
    ds = open_dataset(f2)
    assert len(ds) == 3 and ds.max_range_m == pytest.approx(81.91)
    fr = ds[0]
    assert fr.is_2d and fr.timestamp is None
    keep = np.ones(beams, bool)
    keep[::10] = False
    step = math.pi / beams if beams in (180, 360) else math.pi / (beams - 1)
    ang = -math.pi / 2 + np.arange(beams)[keep] * step
    assert np.allclose(fr.points, np.stack([3 * np.cos(ang), 3 * np.sin(ang)], 1), atol=1e-5)
    assert np.allclose(fr.pose_se2, (1.0, 2.0, 0.5))
    # the last beam of a 181/361 scan is at +90°, of a 180 scan one step short
    last = -math.pi / 2 + (beams - 1) * step
    assert math.isclose(last, math.pi / 2) == (beams != 180)


def test_carmen_no_marker_and_explicit_max_range(tmp_path):
    f = tmp_path / "a.log"
    f.write_text(_flaser(np.linspace(1, 5, 180), (0, 0, 0)))
    ds = open_dataset(f)
    assert ds.max_range_m is None and len(ds[0].points) == 180
    ds = open_dataset(f, max_range_m=4.0, marker_tol_m=0.0)
    assert np.hypot(*ds[0].points.T).max() < 4.0


def test_carmen_robotlaser_and_bad_lines(tmp_path):
    n = 5
    line = ("ROBOTLASER1 0 -1.0 2.0 0.5 80 0.01 0 " + str(n) + " " + " ".join(["2.0"] * n) + " 0 "
            "3 4 0.25 3 4 0.25 0 0 0 0 0 5.0 host 5.0\n")
    (tmp_path / "r.log").write_text(line)
    fr = open_dataset(tmp_path / "r.log")[0]
    ang = -1.0 + np.arange(n) * 0.5
    assert np.allclose(fr.points, 2 * np.stack([np.cos(ang), np.sin(ang)], 1), atol=1e-6)
    assert np.allclose(fr.pose_se2, (3, 4, 0.25))
    (tmp_path / "t.log").write_text("FLASER 180 1 2 3\n")
    with pytest.raises(DatasetError, match="truncated"):
        open_dataset(tmp_path / "t.log", loader="carmen")
    (tmp_path / "e.log").write_text("ODOM 0 0 0\n")
    with pytest.raises(DatasetError, match="no FLASER"):
        open_dataset(tmp_path / "e.log", loader="carmen")


# ----------------------------------------------------------------------------- 3DTK

def test_3dtk_frame_conversion(tmp_path):
    # x right 1 m, y up 0.5 m, z forward 2 m  →  REP x 2, y -1, z 0.5
    (tmp_path / "scan000.3d").write_text("100 50 200\n0 0 0\n3276.6 0 0\n-10 -20 30 7\n")
    (tmp_path / "scan000.pose").write_text("0 0 100\n0 90 0\n")
    assert guess_loader(tmp_path) == "3dtk"
    fr = open_dataset(tmp_path)[0]
    assert np.allclose(fr.points, [[2.0, -1.0, 0.5], [0.3, 0.1, -0.2]], atol=1e-6)
    # +90° about 3DTK's up axis turns forward (z) into right (x): in REP a
    # clockwise yaw of -90°, and the 1 m forward offset is REP +x.
    T = fr.pose
    assert np.allclose(T[:3, 3], [1, 0, 0])
    assert np.allclose(T[:3, :3], [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)


def test_3dtk_rotation_is_a_proper_conjugate():
    th = np.radians([10, -20, 35])
    R = tdtk.euler_3dtk(th)
    Rx = np.array([[1, 0, 0], [0, math.cos(th[0]), -math.sin(th[0])], [0, math.sin(th[0]), math.cos(th[0])]])
    Ry = np.array([[math.cos(th[1]), 0, math.sin(th[1])], [0, 1, 0], [-math.sin(th[1]), 0, math.cos(th[1])]])
    Rz = np.array([[math.cos(th[2]), -math.sin(th[2]), 0], [math.sin(th[2]), math.cos(th[2]), 0], [0, 0, 1]])
    assert np.allclose(R, Rx @ Ry @ Rz)
    C = tdtk.C_REP_3DTK
    assert np.isclose(np.linalg.det(C), -1)
    # the conjugated transform acts on converted points exactly as R acts on raw ones
    p = RNG.normal(size=3)
    assert np.allclose((C @ R @ C.T) @ (C @ p), C @ (R @ p))


def test_3dtk_errors(tmp_path):
    (tmp_path / "scan000.3d").write_text("1 2 3\n4 5\n")
    with pytest.raises(DatasetError, match="truncated"):
        open_dataset(tmp_path)[0]
    (tmp_path / "scan000.3d").write_text("1 2 3\n")
    (tmp_path / "scan001.3d").write_text("1 2 3\n")
    (tmp_path / "scan000.pose").write_text("0 0 0\n0 0 0\n")
    with pytest.raises(DatasetError, match="no .pose"):
        open_dataset(tmp_path)
    (tmp_path / "scan001.pose").write_text("0 0 0\n0 0\n")
    with pytest.raises(DatasetError, match="6 finite numbers"):
        open_dataset(tmp_path)


# ----------------------------------------------------------------------------- Ouster pcap

ROWS, COLS, CPP = 8, 64, 16


def _metadata(tmp_path, profile):
    meta = {
        "beam_altitude_angles": list(np.linspace(15, -15, ROWS)),
        "beam_azimuth_angles": [1.5, -0.5] * (ROWS // 2),
        "lidar_origin_to_beam_origin_mm": 15.8,
        "lidar_to_sensor_transform": [-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 36.18, 0, 0, 0, 1],
        "lidar_mode": f"{COLS}x10",
        "data_format": {"pixels_per_column": ROWS, "columns_per_packet": CPP, "columns_per_frame": COLS,
                        "column_window": [0, COLS - 1]},
    }
    if profile != "LEGACY":
        meta["data_format"]["udp_profile_lidar"] = profile
    p = tmp_path / f"sensor_{profile}.json"
    p.write_text(json.dumps(meta))
    return p


def _encode_packet(profile, frame_id, first_col, rng_mm, valid=True):
    """One lidar packet of CPP columns starting at measurement id first_col."""
    out = b""
    if profile != "LEGACY":
        out += struct.pack("<HH", 1, frame_id) + bytes(28)
    for c in range(first_col, first_col + CPP):
        ts = 1_000_000_000 + c * 1000
        if profile == "LEGACY":
            out += struct.pack("<QHHI", ts, c, frame_id, c * 88)
            for r in range(ROWS):
                out += struct.pack("<IHHHH", int(rng_mm[r, c]) | (0x5 << 20), 7, 9, 11, 0)  # high bits: noise to mask
            out += struct.pack("<I", 0xFFFFFFFF if valid else 0)
        elif profile == "RNG19_RFL8_SIG16_NIR16":
            out += struct.pack("<QHH", ts, c, 1 if valid else 0)
            for r in range(ROWS):
                out += struct.pack("<IBBHHH", int(rng_mm[r, c]) | (0x3 << 19), 7, 0, 9, 11, 0)
        else:
            out += struct.pack("<QHH", ts, c, 1 if valid else 0)
            for r in range(ROWS):
                out += struct.pack("<HBB", (int(rng_mm[r, c]) // 8) | 0x8000, 7, 3)
    if profile != "LEGACY":
        out += bytes(32)
    return out


def _udp_ipv4_frames(payload, ident, dport=7502, mtu=None):
    """Ethernet+IPv4+UDP records for payload, fragmented to `mtu` bytes of IP data when given."""
    udp = struct.pack(">HHHH", 7502, dport, 8 + len(payload), 0) + payload
    chunks = [udp] if mtu is None else [udp[i : i + mtu] for i in range(0, len(udp), mtu)]
    recs, off = [], 0
    for k, ch in enumerate(chunks):
        more = k + 1 < len(chunks)
        flags = (0x2000 if more else 0) | (off // 8)
        ip = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(ch), ident, flags, 64, 17, 0, b"\x7f\0\0\1", b"\x7f\0\0\1")
        recs.append(bytes(12) + b"\x08\x00" + ip + ch)
        off += len(ch)
    return recs


def _write_pcap(path, records):
    with open(path, "wb") as f:
        f.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
        for i, rec in enumerate(records):
            f.write(struct.pack("<IIII", 100 + i, 0, len(rec), len(rec)))
            f.write(rec)


def _frames_images(n):
    imgs = []
    for _ in range(n):
        img = (RNG.uniform(0.5, 30.0, size=(ROWS, COLS)) * 1000).astype(np.uint32) // 8 * 8
        img[RNG.uniform(size=img.shape) < 0.2] = 0  # no returns
        imgs.append(img)
    return imgs


@pytest.mark.parametrize("profile", ["LEGACY", "RNG15_RFL8_NIR8", "RNG19_RFL8_SIG16_NIR16"])
@pytest.mark.parametrize("fragment", [False, True])
def test_ouster_pcap_decodes_range_images(tmp_path, profile, fragment):
    meta = _metadata(tmp_path, profile)
    imgs = _frames_images(3)
    recs = []
    ident = 1
    # a partial frame first (only its last packet), then frames 10, 11, 12; an IMU packet in between
    recs += _udp_ipv4_frames(_encode_packet(profile, 9, COLS - CPP, imgs[0]), ident)
    for fi, img in enumerate(imgs):
        for c0 in range(0, COLS, CPP):
            ident += 1
            recs += _udp_ipv4_frames(_encode_packet(profile, 10 + fi, c0, img), ident, mtu=1480 if fragment else None)
        recs += _udp_ipv4_frames(bytes(48), ident + 1000, dport=7503)
    pcap = tmp_path / "cap.pcap"
    _write_pcap(pcap, recs)
    assert guess_loader(pcap) == "ouster"
    ds = open_dataset(pcap, metadata=meta)
    assert len(ds) == 3  # the partial frame is dropped
    for fi, img in enumerate(imgs):
        fr = ds[fi]
        assert np.array_equal(fr.extras["range_image"], img)
        assert (fr.extras["reflectivity"] == 7).all()  # every encoder writes 7
        assert fr.extras["frame_id"] == 10 + fi
        assert fr.points.shape == (int((img > 0).sum()), 3)
        r = np.linalg.norm(fr.points, axis=1)
        assert r.max() < 30.2 and r.min() > 0.4
    assert len(open_dataset(pcap, metadata=meta, keep_partial=True)) == 4


def test_ouster_points_follow_the_beam_tables(tmp_path):
    import bevstruct as bs

    meta = _metadata(tmp_path, "RNG15_RFL8_NIR8")
    img = _frames_images(1)[0]
    recs = []
    for c0 in range(0, COLS, CPP):
        recs += _udp_ipv4_frames(_encode_packet("RNG15_RFL8_NIR8", 1, c0, img), c0 + 1)
    _write_pcap(tmp_path / "c.pcap", recs)
    fr = open_dataset(tmp_path / "c.pcap", metadata=meta)[0]
    lut = bs.BeamLut(bs.SensorModel.from_ouster_json(str(meta)))
    assert np.allclose(fr.points, bs.unproject_range_image(lut, img.astype(np.float32) * 1e-3))


def test_ouster_errors(tmp_path):
    meta = _metadata(tmp_path, "LEGACY")
    (tmp_path / "x.pcap").write_bytes(b"\x0a\x0d\x0d\x0a" + bytes(40))
    with pytest.raises(DatasetError, match="pcapng"):
        open_dataset(tmp_path / "x.pcap", metadata=meta)
    (tmp_path / "x.pcap").write_bytes(bytes(40))
    with pytest.raises(DatasetError, match="not a pcap"):
        open_dataset(tmp_path / "x.pcap", metadata=meta)
    img = _frames_images(1)[0]
    recs = [r for c0 in range(0, COLS, CPP) for r in _udp_ipv4_frames(_encode_packet("LEGACY", 1, c0, img), c0 + 1)]
    _write_pcap(tmp_path / "t.pcap", recs)
    raw = (tmp_path / "t.pcap").read_bytes()
    (tmp_path / "t.pcap").write_bytes(raw[:-100])
    with pytest.raises(DatasetError, match="truncated"):
        open_dataset(tmp_path / "t.pcap", metadata=meta)
    # the wrong profile's metadata: no packet has the expected size
    with pytest.raises(DatasetError, match="wrong metadata"):
        _write_pcap(tmp_path / "t.pcap", recs)
        open_dataset(tmp_path / "t.pcap", metadata=_metadata(tmp_path, "RNG15_RFL8_NIR8"))


def test_ouster_metadata_found_beside_the_pcap(tmp_path):
    meta = _metadata(tmp_path, "LEGACY")
    img = _frames_images(1)[0]
    recs = [r for c0 in range(0, COLS, CPP) for r in _udp_ipv4_frames(_encode_packet("LEGACY", 1, c0, img), c0 + 1)]
    _write_pcap(tmp_path / "sensor_LEGACY_run1.pcap", recs)
    assert open_dataset(tmp_path / "sensor_LEGACY_run1.pcap").metadata_path == meta


# ----------------------------------------------------------------------------- real recordings

def test_real_ouster_counts(shared_data):
    d = shared_data / "ouster"
    ds32 = open_dataset(d / "OS-1-32-G_v2.1.1_1024x10.pcap")
    assert ds32.format.profile == "LEGACY" and len(ds32) == 1
    assert abs(len(ds32[0].points) - 27300) < 0.01 * 27300
    ds128 = open_dataset(d / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap")
    assert ds128.format.profile == "RNG15_RFL8_NIR8" and len(ds128) == 3 and ds128.poses is not None
    for f in ds128:
        assert abs(len(f.points) - 107500) < 0.01 * 107500
        assert f.extras["range_image"].shape == (128, 1024)


def test_real_carmen_scan_counts(shared_data):
    expected = {"aces": 440, "csail": 406, "freiburg-101": 292, "belgioioso": 395, "orebro": 237, "seattle": 241, "edmonton": 340}
    markers = {"aces": 50.0, "csail": 81.91, "freiburg-101": 81.91, "belgioioso": 81.91, "orebro": 32.77,
               "seattle": 81.91, "edmonton": 51.15}
    for name, n in expected.items():
        ds = open_dataset(shared_data / "carmen" / f"{name}-corrected.log.gz")
        assert len(ds) == n, name
        assert ds.max_range_m == pytest.approx(markers[name], abs=0.05), name
        f = ds[n // 2]
        assert f.is_2d and np.hypot(*f.points.T).max() < ds.max_range_m - ds.marker_tol_m


def test_real_pcl_room(shared_data):
    ds = open_dataset(shared_data / "pcl_room")
    assert len(ds) == 2
    p = ds[0].points
    assert abs(len(p) - 112600) < 500
    z = np.percentile(p[:, 2], [1, 99])
    assert -1.5 < z[0] < -1.1 and 1.4 < z[1] < 1.8  # floor near -1.3, ceiling near +1.66


def test_real_3dtk(shared_data):
    ds = open_dataset(shared_data / "3dtk")
    assert len(ds) == 3 and ds.poses is not None
    for f in ds:
        assert 70000 < len(f.points) <= 81360
        assert np.linalg.norm(f.points, axis=1).max() < 32.7
    # odometry moves the scanner forward (REP +x), not up
    assert ds.poses[2][0, 3] > 3.0 and abs(ds.poses[2][2, 3]) < 0.5


def test_raw_bin_file(tmp_path):
    a = RNG.normal(size=(50, 6)).astype(np.float32)
    a[3, 1] = np.nan
    a.tofile(tmp_path / "s.bin")
    assert guess_loader(tmp_path / "s.bin") == "bin"
    fr = open_dataset(tmp_path / "s.bin", columns=6)[0]
    ok = np.isfinite(a[:, :3]).all(axis=1)
    assert np.array_equal(fr.points, a[ok, :3]) and np.array_equal(fr.extras["columns"], a[ok, 3:])
    with pytest.raises(DatasetError, match="truncated"):
        open_dataset(tmp_path / "s.bin", columns=7)


def test_real_scannet_as_raw_bin(shared_data):
    fr = open_dataset(shared_data / "scannet" / "scene0000_00.bin", columns=6)[0]
    assert len(fr.points) == 40684
    assert fr.points[:, 2].min() > -0.1 and 2.5 < fr.points[:, 2].max() < 3.5  # floor at z = 0, ~3 m high
