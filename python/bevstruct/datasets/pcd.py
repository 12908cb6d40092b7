"""PCD (v0.5–0.7) reading and writing: DATA ascii, binary and binary_compressed.

Our own reader, not Open3D's: PCD is a text header plus one of three simple
payloads, and binary_compressed is LZF (a ~30-line decoder). Open3D would add a
dependency of hundreds of MB for that, and it still drops unknown fields and
does not report truncated files clearly.

Layouts (PCL's pcd_io.cpp semantics):
  ascii:              one line per point, fields in FIELDS order, COUNT values each;
  binary:             array of structs, one record of sum(SIZE*COUNT) bytes per point;
  binary_compressed:  uint32 compressed size, uint32 raw size, then LZF of the
                      struct-of-arrays payload (field 0 for all points, field 1, ...).
"""
from __future__ import annotations

import struct
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from ._base import DatasetError, PathLike

_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("I", 8): "<i8",
          ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4", ("U", 8): "<u8"}


# ------------------------------------------------------------------------------ LZF

def lzf_decompress(data: bytes, expected_size: int) -> bytes:
    """Decodes LZF (liblzf's format). Raises DatasetError on corrupt input.

    Tokens: ctrl < 32 → a literal run of ctrl+1 bytes; otherwise a back
    reference of length (ctrl >> 5) + 2 (+ the next byte when ctrl >> 5 == 7)
    at distance ((ctrl & 31) << 8 | next byte) + 1 behind the output end.
    """
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        ctrl = data[i]
        i += 1
        if ctrl < 32:
            run = ctrl + 1
            if i + run > n:
                raise DatasetError("LZF: literal run past the end of the compressed data (truncated file?)")
            out += data[i : i + run]
            i += run
            continue
        length = ctrl >> 5
        if length == 7:
            if i >= n:
                raise DatasetError("LZF: truncated back reference")
            length += data[i]
            i += 1
        if i >= n:
            raise DatasetError("LZF: truncated back reference")
        offset = ((ctrl & 0x1F) << 8 | data[i]) + 1
        i += 1
        length += 2
        start = len(out) - offset
        if start < 0:
            raise DatasetError("LZF: back reference before the start of the output (corrupt data)")
        if offset >= length:
            out += out[start : start + length]
        else:  # overlapping copy: the pattern of `offset` bytes repeats
            pattern = bytes(out[start:])
            reps = -(-length // offset)
            out += (pattern * reps)[:length]
        if len(out) > expected_size:
            raise DatasetError(f"LZF: output exceeds the declared size {expected_size} (corrupt data)")
    if len(out) != expected_size:
        raise DatasetError(f"LZF: decoded {len(out)} bytes but the header declares {expected_size} (truncated file?)")
    return bytes(out)


def lzf_compress(data: bytes) -> bytes:
    """A small greedy LZF encoder (hash of 3 bytes, window 8 KiB), for writing
    binary_compressed PCD. Output is decodable by liblzf and by PCL."""
    data = bytes(data)
    n = len(data)
    out = bytearray()
    lit = bytearray()
    table: Dict[bytes, int] = {}
    i = 0

    def flush_literals() -> None:
        for k in range(0, len(lit), 32):
            chunk = lit[k : k + 32]
            out.append(len(chunk) - 1)
            out.extend(chunk)
        lit.clear()

    while i < n:
        ref = -1
        if i + 2 < n:
            key = data[i : i + 3]
            ref = table.get(key, -1)
            table[key] = i
        if ref >= 0 and 0 < i - ref <= 8192:
            length = 3
            max_len = min(264, n - i)
            while length < max_len and data[ref + length] == data[i + length]:
                length += 1
            flush_literals()
            off = i - ref - 1
            code = length - 2
            if code < 7:
                out.append((code << 5) | (off >> 8))
            else:
                out.append((7 << 5) | (off >> 8))
                out.append(code - 7)
            out.append(off & 0xFF)
            i += length
        else:
            lit.append(data[i])
            i += 1
    flush_literals()
    return bytes(out)


# ------------------------------------------------------------------------------ header

class PcdHeader:
    """The parsed header; `fields` lists (name, type char, size, count)."""

    def __init__(self) -> None:
        self.version = "0.7"
        self.fields: List[Tuple[str, str, int, int]] = []
        self.width = 0
        self.height = 1
        self.viewpoint = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        self.points = 0
        self.data = "ascii"

    def dtype(self) -> np.dtype:
        cols = []
        seen: Dict[str, int] = {}
        for name, t, size, count in self.fields:
            if (t, size) not in _TYPES:
                raise DatasetError(f"PCD: unsupported field type {t}{size} for field {name!r}")
            k = seen.get(name, 0)
            seen[name] = k + 1
            key = name if k == 0 else f"{name}_{k}"  # e.g. several "_" padding fields
            cols.append((key, _TYPES[(t, size)], (count,)) if count > 1 else (key, _TYPES[(t, size)]))
        return np.dtype(cols)


def _parse_header(buf: bytes, path: Path) -> Tuple[PcdHeader, int]:
    h = PcdHeader()
    pos = 0
    names: List[str] = []
    sizes: List[int] = []
    types: List[str] = []
    counts: List[int] = []
    while True:
        nl = buf.find(b"\n", pos)
        if nl < 0:
            raise DatasetError(f"{path}: PCD header ends before its DATA line (truncated or not a PCD file)")
        line = buf[pos:nl].decode("ascii", errors="replace").strip()
        pos = nl + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        key = key.upper()
        try:
            if key == "VERSION":
                h.version = vals[0] if vals else h.version
            elif key == "FIELDS":
                names = vals
            elif key == "SIZE":
                sizes = [int(v) for v in vals]
            elif key == "TYPE":
                types = [v.upper() for v in vals]
            elif key == "COUNT":
                counts = [int(v) for v in vals]
            elif key == "WIDTH":
                h.width = int(vals[0])
            elif key == "HEIGHT":
                h.height = int(vals[0])
            elif key == "VIEWPOINT":
                h.viewpoint = tuple(float(v) for v in vals)  # type: ignore[assignment]
            elif key == "POINTS":
                h.points = int(vals[0])
            elif key == "DATA":
                h.data = vals[0].lower()
                break
            else:
                raise DatasetError(f"{path}: unknown PCD header line {line[:60]!r}")
        except (IndexError, ValueError) as e:
            raise DatasetError(f"{path}: bad PCD header line {line[:60]!r}") from e
    if not names:
        raise DatasetError(f"{path}: PCD header has no FIELDS line")
    if not counts:
        counts = [1] * len(names)
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise DatasetError(f"{path}: PCD header FIELDS/SIZE/TYPE/COUNT lengths differ "
                           f"({len(names)}/{len(sizes)}/{len(types)}/{len(counts)})")
    h.fields = list(zip(names, types, sizes, counts))
    if min(h.width, h.height, h.points) < 0 or any(c < 1 for c in counts) or any(sz < 1 for sz in sizes):
        raise DatasetError(f"{path}: PCD header has a negative WIDTH/HEIGHT/POINTS or a SIZE/COUNT below 1 "
                           f"(WIDTH {h.width}, HEIGHT {h.height}, POINTS {h.points}, SIZE {sizes}, COUNT {counts})")
    if h.points == 0:
        h.points = h.width * h.height
    elif h.width * h.height not in (0, h.points):
        raise DatasetError(f"{path}: PCD header says WIDTH {h.width} x HEIGHT {h.height} but POINTS {h.points}")
    if h.data not in ("ascii", "binary", "binary_compressed"):
        raise DatasetError(f"{path}: unsupported PCD DATA {h.data!r} (ascii, binary, binary_compressed)")
    return h, pos


# ------------------------------------------------------------------------------ read

def read_pcd_fields(path: PathLike) -> Tuple[PcdHeader, np.ndarray]:
    """Reads a PCD file into a structured numpy array (one record per point)."""
    p = Path(path)
    try:
        buf = p.read_bytes()
    except OSError as e:
        raise DatasetError(f"cannot read {p}: {e}") from e
    h, pos = _parse_header(buf, p)
    try:
        dt = h.dtype()
    except DatasetError as e:  # the header's own errors do not know the file
        raise DatasetError(f"{p}: {e}") from e
    assert dt.names is not None  # a structured dtype (one field per header FIELD)
    n = h.points
    if h.data == "ascii":
        lines = [ln for ln in buf[pos:].decode("ascii", errors="replace").splitlines() if ln.strip()]
        if len(lines) < n:
            raise DatasetError(f"{p}: PCD declares {n} points but has {len(lines)} data lines (truncated file?)")
        ncols = sum(c for _, _, _, c in h.fields)
        try:
            flat = np.array([ln.split() for ln in lines[:n]], dtype=np.float64) if n else np.zeros((0, ncols))
        except ValueError as e:
            raise DatasetError(f"{p}: PCD ascii data has ragged or non-numeric lines") from e
        if flat.ndim != 2 or flat.shape[1] != ncols:
            raise DatasetError(f"{p}: PCD ascii lines have {flat.shape[-1]} values, the header says {ncols}")
        rec = np.zeros(n, dtype=dt)
        col = 0
        for key in dt.names:
            c = 1 if dt[key].shape == () else dt[key].shape[0]
            rec[key] = flat[:, col] if c == 1 else flat[:, col : col + c]
            col += c
        return h, rec
    if h.data == "binary":
        need = n * dt.itemsize
        if len(buf) - pos < need:
            raise DatasetError(f"{p}: PCD binary data is {len(buf) - pos} bytes, {n} points need {need} (truncated file?)")
        return h, np.frombuffer(buf, dtype=dt, count=n, offset=pos).copy()
    # binary_compressed
    if len(buf) - pos < 8:
        raise DatasetError(f"{p}: PCD binary_compressed data has no size header (truncated file?)")
    csize, usize = struct.unpack_from("<II", buf, pos)
    pos += 8
    if len(buf) - pos < csize:
        raise DatasetError(f"{p}: PCD compressed block is {len(buf) - pos} bytes, the header says {csize} (truncated file?)")
    if usize != n * dt.itemsize:
        raise DatasetError(f"{p}: PCD uncompressed size {usize} != {n} points x {dt.itemsize} bytes")
    try:
        raw = lzf_decompress(buf[pos : pos + csize], usize) if n else b""
    except DatasetError as e:
        raise DatasetError(f"{p}: {e}") from e
    rec = np.zeros(n, dtype=dt)
    off = 0
    for key in dt.names:  # struct of arrays: each field for all points in turn
        fdt = dt[key]
        nbytes = n * fdt.itemsize
        base = fdt.base if fdt.shape else fdt
        arr = np.frombuffer(raw, dtype=base, count=n * (fdt.itemsize // base.itemsize), offset=off)
        rec[key] = arr.reshape((n,) + fdt.shape)
        off += nbytes
    return h, rec


def read_pcd(path: PathLike, keep_nan: bool = False) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """(points (N, 3) float32, other fields) from a PCD file.

    Points with a non-finite x, y or z (organised clouds mark holes with NaN)
    are dropped unless keep_nan; the other fields are filtered alike."""
    p = Path(path)
    h, rec = read_pcd_fields(p)
    names = rec.dtype.names or ()
    missing = [k for k in ("x", "y", "z") if k not in names]
    if missing:
        raise DatasetError(f"{p}: PCD has no field(s) {', '.join(missing)} (fields: {', '.join(names)})")
    pts = np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float32)
    extras = {k: rec[k] for k in names if k not in ("x", "y", "z") and not k.startswith("_")}
    if not keep_nan:
        ok = np.isfinite(pts).all(axis=1)
        if not ok.all():
            pts = pts[ok]
            extras = {k: v[ok] for k, v in extras.items()}
    return pts, extras


# ------------------------------------------------------------------------------ write

def write_pcd(path: PathLike, fields: Union[np.ndarray, Mapping[str, np.ndarray]], data: str = "binary_compressed") -> Path:
    """Writes a PCD v0.7 file. `fields` is an (N, 3) x y z array or a mapping
    name → (N,) array (float32/float64/int/uint). `data` is ascii, binary or
    binary_compressed."""
    if isinstance(fields, np.ndarray):
        arr = np.asarray(fields)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"fields: expected an (N, 3) array, got {arr.shape}")
        fields = {"x": arr[:, 0].astype(np.float32), "y": arr[:, 1].astype(np.float32), "z": arr[:, 2].astype(np.float32)}
    cols = {k: np.asarray(v) for k, v in fields.items()}
    n = len(next(iter(cols.values())))
    if any(len(v) != n or v.ndim != 1 for v in cols.values()):
        raise ValueError("fields: every field must be a 1-D array of the same length")
    if data not in ("ascii", "binary", "binary_compressed"):
        raise ValueError(f"data: expected ascii, binary or binary_compressed, got {data!r}")
    tchar = {"f": "F", "i": "I", "u": "U"}
    dt = np.dtype([(k, v.dtype.newbyteorder("<") if v.dtype.itemsize > 1 else v.dtype) for k, v in cols.items()])
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(cols)}\n"
        f"SIZE {' '.join(str(v.dtype.itemsize) for v in cols.values())}\n"
        f"TYPE {' '.join(tchar[v.dtype.kind] for v in cols.values())}\n"
        f"COUNT {' '.join('1' for _ in cols)}\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )
    p = Path(path)
    with open(p, "wb") as f:
        f.write(header.encode("ascii"))
        if data == "ascii":
            for i in range(n):
                f.write((" ".join(repr(float(v[i])) if v.dtype.kind == "f" else str(int(v[i])) for v in cols.values()) + "\n").encode())
        elif data == "binary":
            rec = np.zeros(n, dtype=dt)
            for k, v in cols.items():
                rec[k] = v
            f.write(rec.tobytes())
        else:
            raw = b"".join(np.ascontiguousarray(v, dtype=dt[k]).tobytes() for k, v in cols.items())
            comp = lzf_compress(raw)
            f.write(struct.pack("<II", len(comp), len(raw)))
            f.write(comp)
    return p


def guess_pcd_header(p: Path) -> bool:
    try:
        with open(p, "rb") as f:
            head = f.read(512)
        return b"FIELDS" in head and b"DATA" in head
    except OSError:
        return False


def read_viewpoint(h: PcdHeader) -> Optional[np.ndarray]:
    """VIEWPOINT (tx ty tz qw qx qy qz) as a 4x4 matrix, or None when identity."""
    vp = tuple(h.viewpoint)
    if len(vp) != 7 or vp == (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0):
        return None
    from .poses import quat_to_matrix

    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(vp[4], vp[5], vp[6], vp[3])
    T[:3, 3] = vp[:3]
    return T
