"""Our readers against the reference libraries: the PCD reader against pypcd4
on ../shared/data/pcl_room, the Ouster decoder against ouster-sdk on
../shared/data/ouster; and the LAS/LAZ reader (laspy) on files the tests
write. Each test skips when its package or the shared data is absent."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bevstruct.datasets import DatasetError, open_dataset
from bevstruct.datasets.pcd import read_pcd, write_pcd

# --------------------------------------------------------------------------- PCD vs pypcd4


@pytest.mark.parametrize("name", ["room_scan1.pcd", "room_scan2.pcd"])
def test_pcd_reader_matches_pypcd4_on_pcl_room(shared_data: Path, name: str) -> None:
    pypcd4 = pytest.importorskip("pypcd4")
    path = shared_data / "pcl_room" / name
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    ref = pypcd4.PointCloud.from_path(path).numpy()[:, :3]
    ref = ref[np.all(np.isfinite(ref), axis=1)]
    pts, _ = read_pcd(path)
    assert pts.shape == ref.shape and len(pts) > 100_000
    np.testing.assert_array_equal(pts, ref.astype(np.float32))  # the same bytes, decoded alike


@pytest.mark.parametrize("data", ["ascii", "binary", "binary_compressed"])
def test_pcd_writer_read_by_pypcd4(tmp_path: Path, data: str) -> None:
    pypcd4 = pytest.importorskip("pypcd4")
    rng = np.random.default_rng(3)
    pts = rng.uniform(-20, 20, (1000, 3)).astype(np.float32)
    path = tmp_path / f"c_{data}.pcd"
    write_pcd(path, pts, data=data)
    ref = pypcd4.PointCloud.from_path(path).numpy()[:, :3]
    if data == "ascii":
        np.testing.assert_allclose(ref, pts, atol=1e-5)
    else:
        np.testing.assert_array_equal(ref.astype(np.float32), pts)


# --------------------------------------------------------------------------- Ouster vs ouster-sdk

OUSTER = [("OS-1-32-G_v2.1.1_1024x10.pcap", "OS-1-32-G_v2.1.1_1024x10.json"),
          ("OS-1-128_v2.3.0_1024x10_lb_n3.pcap", "OS-1-128_v2.3.0_1024x10.json")]


@pytest.mark.parametrize("pcap,meta", OUSTER)
def test_ouster_decoder_matches_ouster_sdk(shared_data: Path, pcap: str, meta: str) -> None:
    pytest.importorskip("ouster.sdk")
    from scipy.spatial import cKDTree

    p, m = shared_data / "ouster" / pcap, shared_data / "ouster" / meta
    if not p.is_file() or not m.is_file():
        pytest.skip(f"{p} or {m} is absent")
    ours = open_dataset(p, metadata=m)
    ref = _ouster_sdk_frames(p, m)
    assert len(ours) == len(ref)
    for i, (rng_mm, xyz_ref) in enumerate(ref):
        f = ours[i]
        np.testing.assert_array_equal(f.extras["range_image"], rng_mm)  # the same decoded ranges, pixel for pixel
        assert len(f.points) == len(xyz_ref)
        d, _ = cKDTree(xyz_ref).query(f.points.astype(np.float64))
        assert float(np.max(d)) < 1e-3, f"frame {i}: a point {np.max(d) * 1e3:.2f} mm from ouster-sdk's"


def _ouster_sdk_frames(pcap_path: Path, meta_path: Path) -> list:
    """[(range image (rows, cols) uint32 mm, staggered; xyz (N, 3) [m] of the nonzero ranges)] by ouster-sdk."""
    from ouster.sdk import core, pcap

    source = pcap.PcapFrameSetSource(str(pcap_path), meta=[str(meta_path)])
    lut = core.XYZLut(source.sensor_info[0])
    out = []
    for frameset in source:
        scan = frameset[0]
        rng = np.asarray(scan.field(core.ChanField.RANGE), dtype=np.uint32)
        xyz = np.asarray(lut(scan), dtype=np.float64).reshape(-1, 3)
        out.append((rng, xyz[rng.reshape(-1) > 0]))
    return out


# --------------------------------------------------------------------------- LAS / LAZ (laspy)


def _write_las(path: Path, xyz: np.ndarray, scale: float = 0.001, offset=(0.0, 0.0, 0.0)) -> None:
    laspy = pytest.importorskip("laspy")
    hdr = laspy.LasHeader(point_format=1, version="1.2")
    hdr.scales = np.array([scale] * 3)
    hdr.offsets = np.asarray(offset, float)
    las = laspy.LasData(hdr)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.intensity = np.arange(len(xyz), dtype=np.uint16)
    las.classification = np.full(len(xyz), 6, dtype=np.uint8)
    las.write(path)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_and_laz_read_back(tmp_path: Path, suffix: str) -> None:
    laspy = pytest.importorskip("laspy")
    if suffix == ".laz" and not laspy.LazBackend.detect_available():
        pytest.skip("no LAZ backend (pip install lazrs)")
    rng = np.random.default_rng(5)
    xyz = np.round(rng.uniform(-30, 30, (2000, 3)), 3)
    path = tmp_path / f"scan{suffix}"
    _write_las(path, xyz)
    ds = open_dataset(path)
    assert type(ds).__name__ == "CloudFolder" and len(ds) == 1
    f = ds[0]
    np.testing.assert_allclose(f.points, xyz, atol=1e-6)
    np.testing.assert_array_equal(f.extras["intensity"], np.arange(2000))
    assert set(np.unique(f.extras["classification"]).tolist()) == {6}
    np.testing.assert_array_equal(f.extras["origin_m"], [0, 0, 0])


def test_las_georeferenced_coordinates_are_shifted(tmp_path: Path) -> None:
    pytest.importorskip("laspy")
    rng = np.random.default_rng(6)
    local = np.round(rng.uniform(-10, 10, (500, 3)), 3)
    world = local + [512_345.0, 5_401_234.0, 250.0]   # UTM-like
    path = tmp_path / "geo.las"
    _write_las(path, world, offset=(512_000.0, 5_401_000.0, 0.0))
    f = open_dataset(path)[0]
    origin = f.extras["origin_m"]
    assert np.all(np.abs(f.points) < 100.0)  # local, so float32 keeps the millimetres
    np.testing.assert_allclose(f.points.astype(np.float64) + origin, world, atol=2e-3)


def test_las_folder_with_poses(tmp_path: Path) -> None:
    pytest.importorskip("laspy")
    from bevstruct.datasets.poses import write_kitti_poses

    for i in range(3):
        _write_las(tmp_path / f"{i:03d}.las", np.array([[float(i), 0.0, 0.0], [0.0, 1.0, 2.0]]))
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, 0, 3] = [0.0, 1.0, 2.0]
    write_kitti_poses(tmp_path / "poses.txt", T)
    ds = open_dataset(tmp_path)
    assert len(ds) == 3 and ds[2].points[0, 0] == 2.0
    np.testing.assert_allclose(ds[2].pose, T[2])


def test_las_bad_files(tmp_path: Path) -> None:
    pytest.importorskip("laspy")
    junk = tmp_path / "junk.las"
    junk.write_bytes(b"this is no LAS header" * 20)
    with pytest.raises(DatasetError, match="junk.las: not a readable LAS/LAZ file"):
        open_dataset(junk)[0]
    good = tmp_path / "cut.las"
    _write_las(good, np.random.default_rng(7).uniform(0, 5, (1000, 3)))
    good.write_bytes(good.read_bytes()[:-5000])
    with pytest.raises(DatasetError, match="cut.las"):
        open_dataset(good)[0]
