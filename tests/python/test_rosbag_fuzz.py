"""Property-based fuzzing of the ROS bag and LAS readers, as
test_reader_fuzz.py does for the others: mutated valid bags (ROS 1, ROS 2
MCAP) and LAS files, and PointCloud2 messages with arbitrary field layouts,
must give well-formed frames or raise DatasetError naming the file (or the
topic and stamp); any other exception is a finding. Derandomised."""
from __future__ import annotations

import resource
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
pytest.importorskip("rosbags")
from _bags import T0, BagBuilder, S  # noqa: E402
from _fuzz import EDITS, mutate  # noqa: E402
from bevstruct.datasets import DatasetError, open_dataset  # noqa: E402
from bevstruct.datasets.rosbag import pointcloud2_to_xyz  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: Address space the fuzzed readers may add to the test process [bytes].
FUZZ_MEMORY_BYTES = 4 << 30


@pytest.fixture(autouse=True, scope="module")
def _bounded_memory():
    """A corrupt length field makes a reader (rosbags' MCAP layer) allocate what
    the field says. Bounded, that is a MemoryError the reader must name as a
    DatasetError; unbounded, the kernel may grant tens of GB and the OOM killer
    ends the whole test run. As libFuzzer's -rss_limit_mb, the bound is
    set for this module only."""
    with open("/proc/self/status") as f:
        vm = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = vm + FUZZ_MEMORY_BYTES
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


SETTINGS = dict(derandomize=True, deadline=None, max_examples=200,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _check_frames(ds) -> None:
    for f in ds:
        assert f.points.dtype == np.float32 and f.points.ndim == 2 and f.points.shape[1] in (2, 3)
        assert np.all(np.isfinite(f.points))
        if f.pose is not None:
            assert f.pose.shape == (4, 4) and np.all(np.isfinite(f.pose))


_VALID: dict = {}


def _valid_bag(tmp: Path, kind: str) -> bytes:
    if kind not in _VALID:
        b = BagBuilder(kind)
        rng = np.random.default_rng(2)
        for k in range(4):
            b.odom("/odom", T0 + k * S // 10, "odom", "lidar", (k * 0.1, 0.0, 0.0), 0.0)
        for k in range(3):
            b.xyz_cloud("/p", T0 + k * S // 10 + S // 20, rng.normal(size=(20, 3)).astype(np.float32))
        b.scan("/scan", T0 + S // 20, np.linspace(0.5, 5, 30), -1.0, 0.05)
        (tmp / f"valid_{kind}").mkdir(exist_ok=True)
        path = b.write(tmp / f"valid_{kind}")
        f = path if kind == "ros1" else next(p for p in path.iterdir() if p.suffix == ".mcap")
        _VALID[kind] = f.read_bytes()
    return _VALID[kind]


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
@settings(**{**SETTINGS, "max_examples": 60})  # each example opens a bag (tens of ms)
@given(edits=EDITS)
def test_mutated_bags(tmp_path: Path, kind: str, edits) -> None:
    data = mutate(_valid_bag(tmp_path, kind), edits)
    f = tmp_path / ("m.bag" if kind == "ros1" else "m.mcap")
    f.write_bytes(data)
    try:
        _check_frames(open_dataset(f))
    except DatasetError as e:
        assert "m.bag" in str(e) or "m.mcap" in str(e)


FIELD = st.tuples(st.sampled_from(["x", "y", "z", "intensity", "ring", "t", "other"]), st.integers(0, 40),
                  st.integers(0, 10), st.integers(0, 3))


@settings(**SETTINGS)
@given(fields=st.lists(FIELD, max_size=7), h=st.integers(0, 3), w=st.integers(0, 5), step=st.integers(0, 40),
       pad=st.integers(-4, 8), nbytes=st.integers(-8, 8), big=st.booleans(), data=st.binary(min_size=0, max_size=64))
def test_pointcloud2_arbitrary_layouts(fields, h, w, step, pad, nbytes, big, data) -> None:
    size = max(0, h * (w * step + pad) + nbytes)
    raw = (data * (size // max(1, len(data)) + 1))[:size] if data else bytes(size)
    msg = SimpleNamespace(
        fields=[SimpleNamespace(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields],
        height=h, width=w, point_step=step, row_step=w * step + pad, data=np.frombuffer(raw, np.uint8),
        is_bigendian=big, is_dense=False)
    try:
        pts, extras = pointcloud2_to_xyz(msg, "/p at 1.0 s")
    except DatasetError as e:
        assert "/p at 1.0 s" in str(e)
        return
    assert pts.dtype == np.float32 and pts.ndim == 2 and pts.shape[1] == 3
    assert np.all(np.isfinite(pts))
    for k in ("intensity", "ring", "point_time"):
        if k in extras:
            assert len(extras[k]) == len(pts)


@settings(**{**SETTINGS, "max_examples": 100})
@given(edits=EDITS)
def test_mutated_las(tmp_path: Path, edits) -> None:
    laspy = pytest.importorskip("laspy")
    src = tmp_path / "v.las"
    if not src.exists():
        hdr = laspy.LasHeader(point_format=1, version="1.2")
        las = laspy.LasData(hdr)
        xyz = np.random.default_rng(4).uniform(-3, 3, (50, 3))
        las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        las.write(src)
    f = tmp_path / "m.las"
    f.write_bytes(mutate(src.read_bytes(), edits))
    try:
        _check_frames(open_dataset(f))
    except DatasetError as e:
        assert "m.las" in str(e)
