"""Property-based fuzzing of the Python readers (issue #11): the PCD, PLY, CARMEN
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
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from bevstruct.datasets import DatasetError  # noqa: E402
from bevstruct.datasets import carmen, ouster, pcd, ply  # noqa: E402

SETTINGS = dict(derandomize=True, deadline=None, max_examples=500,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _mutate(data: bytes, edits) -> bytes:
    b = bytearray(data)
    for kind, pos, val in edits:
        if not b:
            break
        i = pos % len(b)
        if kind == 0:
            b[i] ^= 1 << (val % 8)  # bit flip
        elif kind == 1:
            del b[i:]  # truncation
        elif kind == 2:
            b[i:i] = bytes([val % 256]) * (1 + val % 7)  # insertion
        else:
            b[i] = val % 256  # byte overwrite
    return bytes(b)


EDITS = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 1 << 20), st.integers(0, 255)), min_size=1, max_size=6)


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
    f.write_bytes(_mutate(_valid_pcd(tmp_path, mode), edits))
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
    f.write_bytes(_mutate(Path(v).read_bytes(), edits))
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
    text = _mutate("\n".join(lines).encode("utf-8", "replace"), edits) if edits else "\n".join(lines).encode()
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
    f.write_bytes(_mutate(_pcap(payloads), edits) if edits else _pcap(payloads))
    try:
        for pkt in ouster.read_pcap_udp(f):
            assert isinstance(pkt.payload, (bytes, bytearray, memoryview))
    except DatasetError as e:
        assert "m.pcap" in str(e)
