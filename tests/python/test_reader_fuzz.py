"""Property-based fuzzing of the Python readers: the PCD, PLY, CARMEN
and pcap readers, fed arbitrary bytes and mutations (bit flips, truncation,
insertions) of valid files, must return a well-formed result or raise
DatasetError naming the file; any other exception is a finding. Hypothesis is
derandomised (seeded from the test), so every run tries the same inputs."""
import gzip
import struct
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from _fuzz import EDITS, mutate  # noqa: E402
from bevstruct.datasets import (  # noqa: E402
    DatasetError,  # noqa: E402
    carmen,
    ouster,
    pcd,
    ply,
)
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SETTINGS = dict(derandomize=True, deadline=None, max_examples=500,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])




def _valid_pcd(tmp: Path, data: str) -> bytes:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-5, 5, (40, 3)).astype(np.float32)
    pts[3] = np.nan
    p = pcd.write_pcd(tmp / f"v_{data}.pcd", {"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2],
                                           "intensity": rng.uniform(0, 1, 40).astype(np.float32)}, data=data)
    return Path(p).read_bytes()


def _check_points(pts):
    a = np.asarray(pts)
    assert a.ndim == 2 and a.shape[1] >= 3
    assert a.dtype.kind == "f"


@settings(**SETTINGS)
@given(data=st.binary(max_size=2048))
def test_pcd_arbitrary_bytes(tmp_path, data):
    f = tmp_path / "a.pcd"
    f.write_bytes(data)
    try:
        pts, _ = pcd.read_pcd(f)
    except DatasetError as e:
        assert "a.pcd" in str(e)
    else:
        _check_points(pts)


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
@settings(**SETTINGS)
@given(edits=EDITS)
def test_pcd_mutated_valid_files(tmp_path, mode, edits):
    f = tmp_path / "m.pcd"
    f.write_bytes(mutate(_valid_pcd(tmp_path, mode), edits))
    try:
        pts, fields = pcd.read_pcd(f, keep_nan=True)
    except DatasetError as e:
        assert "m.pcd" in str(e)
    else:
        _check_points(pts)
        for v in fields.values():
            assert len(v) == len(pts)


@settings(**SETTINGS)
@given(data=st.binary(max_size=4096), size=st.integers(0, 1 << 16))
def test_lzf_arbitrary_bytes(data, size):
    try:
        out = pcd.lzf_decompress(data, size)
    except DatasetError:
        pass
    else:
        assert len(out) == size


@settings(**SETTINGS)
@given(edits=EDITS, binary=st.booleans())
def test_ply_mutated_valid_files(tmp_path, edits, binary):
    rng = np.random.default_rng(2)
    v = ply.write_ply(tmp_path / "v.ply", rng.uniform(-3, 3, (30, 3)).astype(np.float32), binary=binary)
    f = tmp_path / "m.ply"
    f.write_bytes(mutate(Path(v).read_bytes(), edits))
    try:
        pts, _ = ply.read_ply(f)
    except DatasetError as e:
        assert "m.ply" in str(e)
    else:
        _check_points(pts)


CARMEN_LINES = [
    "FLASER 5 1.0 2.0 3.0 4.0 5.0 0.1 0.2 0.3 0.1 0.2 0.3 10.0 host 10.0",
    "ROBOTLASER1 0 -1.5708 3.1416 0.0174 81.9 0.01 0 5 1.0 2.0 3.0 4.0 5.0 0 0.1 0.2 0.3 0.1 0.2 0.3 "
    "0.3 0.5 1 1 1 1 1 10.0 host 10.0",
    "ODOM 0.1 0.2 0.3 0 0 0 1.0 host 1.0",
    "# comment",
]


@settings(**SETTINGS)
@given(lines=st.lists(st.one_of(st.sampled_from(CARMEN_LINES), st.text(max_size=120)), max_size=12),
       edits=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 1 << 16), st.integers(32, 126)), max_size=4),
       gz=st.booleans())
def test_carmen_mutated_logs(tmp_path, lines, edits, gz):
    text = mutate("\n".join(lines).encode("utf-8", "replace"), edits) if edits else "\n".join(lines).encode()
    f = tmp_path / ("m.log.gz" if gz else "m.log")
    f.write_bytes(gzip.compress(text) if gz else text)
    try:
        log = carmen.CarmenLog(f)
        n = len(log)
        for i in range(min(n, 3)):
            fr = log[i]
            assert np.isfinite(np.asarray(fr.points, dtype=float)).all()
    except DatasetError as e:
        assert "m.log" in str(e)


def _pcap(records) -> bytes:
    head = struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1)  # Ethernet
    out = bytearray(head)
    for payload in records:
        eth = b"\x00" * 12 + b"\x08\x00"
        udp = struct.pack("!HHHH", 7502, 7502, 8 + len(payload), 0) + payload
        ip = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 1, 0, 64, 17, 0, b"\x0a\x00\x00\x01", b"\x0a\x00\x00\x02")
        frame = eth + ip + udp
        out += struct.pack("<IIII", 0, 0, len(frame), len(frame)) + frame
    return bytes(out)


@settings(**SETTINGS)
@given(payloads=st.lists(st.binary(max_size=300), max_size=4), edits=st.lists(
    st.tuples(st.integers(0, 3), st.integers(0, 1 << 16), st.integers(0, 255)), max_size=5))
def test_pcap_mutated_files(tmp_path, payloads, edits):
    f = tmp_path / "m.pcap"
    f.write_bytes(mutate(_pcap(payloads), edits) if edits else _pcap(payloads))
    try:
        for pkt in ouster.read_pcap_udp(f):
            assert isinstance(pkt.payload, (bytes, bytearray, memoryview))
    except DatasetError as e:
        assert "m.pcap" in str(e)


# -- YOLO-OBB label files (the training reader, bevstruct.yolo_labels) --------
from bevstruct.yolo_labels import LabelError, read_obb_labels  # noqa: E402

VALID_LABELS = ("0 0.100000 0.200000 0.900000 0.200000 0.900000 0.250000 0.100000 0.250000\n"
                "\n"
                "1 0.5 0.5 0.52 0.5 0.52 0.52 0.5 0.52\n"
                "0 0 0 1 0 1 1 0 1\n")


def _check_labels(cls, corners, n):
    assert cls.dtype == np.int64 and cls.shape == (n,)
    assert corners.dtype == np.float32 and corners.shape == (n, 4, 2)
    assert np.all((cls >= 0) & (cls < 2))
    assert np.all(np.isfinite(corners)) and np.all((corners >= 0) & (corners <= 1))


def test_labels_valid_file(tmp_path):
    f = tmp_path / "v.txt"
    f.write_text(VALID_LABELS)
    cls, corners = read_obb_labels(f)
    _check_labels(cls, corners, 3)
    assert cls.tolist() == [0, 1, 0]
    np.testing.assert_allclose(corners[0], [[0.1, 0.2], [0.9, 0.2], [0.9, 0.25], [0.1, 0.25]], rtol=1e-6)
    (tmp_path / "e.txt").write_text("")
    _check_labels(*read_obb_labels(tmp_path / "e.txt"), 0)


@pytest.mark.parametrize("line, what", [
    ("0 0.1 0.2 0.3 0.4 0.5 0.6 0.7", "expected 9 fields"),
    ("0 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9", "expected 9 fields"),
    ("wall 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8", "is not an integer"),
    ("0.5 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8", "is not an integer"),
    ("2 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8", "outside 0..1"),
    ("-1 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8", "outside 0..1"),
    ("0 0.1 nan 0.3 0.4 0.5 0.6 0.7 0.8", "must be finite"),
    ("0 0.1 0.2 inf 0.4 0.5 0.6 0.7 0.8", "must be finite"),
    ("0 0.1 0.2 0.3 x 0.5 0.6 0.7 0.8", "is not a number"),
    ("0 0.1 0.2 0.3 0.4 1.5 0.6 0.7 0.8", r"outside \[0, 1\]"),
    ("0 0.1 0.2 0.3 0.4 0.5 -0.01 0.7 0.8", r"outside \[0, 1\]"),
])
def test_labels_bad_lines_name_file_and_line(tmp_path, line, what):
    f = tmp_path / "bad.txt"
    f.write_text(VALID_LABELS + line + "\n")
    with pytest.raises(LabelError, match=what) as e:
        read_obb_labels(f)
    assert "bad.txt:5" in str(e.value)


def test_labels_not_text_and_missing(tmp_path):
    f = tmp_path / "bin.txt"
    f.write_bytes(b"0 0.1 \xff\xfe")
    with pytest.raises(LabelError, match="bin.txt: not UTF-8"):
        read_obb_labels(f)
    with pytest.raises(FileNotFoundError):
        read_obb_labels(tmp_path / "missing.txt")


def _labels_ok_or_error(path, data: bytes):
    path.write_bytes(data)
    try:
        cls, corners = read_obb_labels(path)
    except LabelError as e:
        assert path.name in str(e)
    else:
        _check_labels(cls, corners, len(cls))


@settings(**SETTINGS)
@given(data=st.binary(max_size=1024))
def test_labels_arbitrary_bytes(tmp_path, data):
    _labels_ok_or_error(tmp_path / "a.txt", data)


@settings(**SETTINGS)
@given(edits=EDITS)
def test_labels_mutated_valid_files(tmp_path, edits):
    _labels_ok_or_error(tmp_path / "m.txt", mutate(VALID_LABELS.encode(), edits))
