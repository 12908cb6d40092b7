"""PLY point reading and writing (ascii, binary_little_endian, binary_big_endian).

Only the `vertex` element is read (x, y, z and any scalar properties). List
properties (faces) are allowed in elements after `vertex`, which is where
every writer we know puts them.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np

from ._base import DatasetError, PathLike

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path: PathLike, keep_nan: bool = False) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """(points (N, 3) float32, other vertex properties) from a PLY file.
    Non-finite points are dropped unless keep_nan."""
    p = Path(path)
    try:
        buf = p.read_bytes()
    except OSError as e:
        raise DatasetError(f"cannot read {p}: {e}") from e
    if not buf.startswith(b"ply"):
        raise DatasetError(f"{p}: not a PLY file (no 'ply' magic)")
    end = buf.find(b"end_header")
    if end < 0:
        raise DatasetError(f"{p}: PLY header has no end_header (truncated?)")
    nl = buf.find(b"\n", end)
    body = nl + 1 if nl >= 0 else len(buf)
    fmt = None
    elements: List[Tuple[str, int, List[Tuple[str, str]]]] = []
    for line in buf[:end].decode("ascii", errors="replace").splitlines()[1:]:
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        try:
            if tok[0] == "format":
                fmt = tok[1]
            elif tok[0] == "element":
                count = int(tok[2])
                if count < 0:
                    raise ValueError("negative count")
                elements.append((tok[1], count, []))
            elif tok[0] == "property":
                if not elements:
                    raise DatasetError(f"{p}: PLY property before any element")
                if tok[1] == "list":
                    elements[-1][2].append((tok[-1], "list"))
                else:
                    if tok[1] not in _PLY_TYPES:
                        raise DatasetError(f"{p}: unknown PLY type {tok[1]!r}")
                    elements[-1][2].append((tok[2], _PLY_TYPES[tok[1]]))
        except (ValueError, IndexError) as e:  # a malformed line (tests/python/test_reader_fuzz.py)
            if isinstance(e, DatasetError):
                raise
            raise DatasetError(f"{p}: bad PLY header line {line[:60]!r}") from e
    for el in elements:
        names_e = [nm for nm, _ in el[2]]
        if len(set(names_e)) != len(names_e):
            raise DatasetError(f"{p}: PLY element {el[0]!r} repeats a property name")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise DatasetError(f"{p}: unsupported PLY format {fmt!r}")
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise DatasetError(f"{p}: PLY has no vertex element")
    vi = names.index("vertex")
    for el in elements[: vi + 1]:
        if any(t == "list" for _, t in el[2]):
            raise DatasetError(f"{p}: PLY element {el[0]!r} with list properties before/at vertex is not supported")
    _, n, props = elements[vi]
    if fmt == "ascii":
        lines = buf[body:].decode("ascii", errors="replace").splitlines()
        skip = sum(e[1] for e in elements[:vi])
        rows = lines[skip : skip + n]
        if len(rows) < n:
            raise DatasetError(f"{p}: PLY declares {n} vertices but has {len(rows)} lines (truncated file?)")
        try:
            flat = np.array([r.split()[: len(props)] for r in rows], dtype=np.float64).reshape(n, len(props))
        except ValueError as e:
            raise DatasetError(f"{p}: PLY ascii vertex lines are ragged or non-numeric") from e
        cols = {name: flat[:, k].astype(t) for k, (name, t) in enumerate(props)}
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        offset = body
        for el in elements[:vi]:
            offset += el[1] * np.dtype([(nm, order + t) for nm, t in el[2]]).itemsize
        dt = np.dtype([(name, order + t) for name, t in props])
        if len(buf) - offset < n * dt.itemsize:
            raise DatasetError(f"{p}: PLY binary vertex data is short: {n} vertices need {n * dt.itemsize} bytes "
                               f"(truncated file?)")
        rec = np.frombuffer(buf, dtype=dt, count=n, offset=offset)
        cols = {name: rec[name].astype(rec[name].dtype.newbyteorder("=")) for name, _ in props}
    missing = [k for k in ("x", "y", "z") if k not in cols]
    if missing:
        raise DatasetError(f"{p}: PLY vertex has no {', '.join(missing)}")
    pts = np.stack([cols["x"], cols["y"], cols["z"]], axis=1).astype(np.float32)
    extras = {k: v for k, v in cols.items() if k not in ("x", "y", "z")}
    if not keep_nan:
        ok = np.isfinite(pts).all(axis=1)
        if not ok.all():
            pts, extras = pts[ok], {k: v[ok] for k, v in extras.items()}
    return pts, extras


def write_ply(path: PathLike, points: np.ndarray, binary: bool = True) -> Path:
    """Writes (N, 3) points as a PLY vertex element (float32)."""
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points: expected (N, 3), got {pts.shape}")
    fmt = "binary_little_endian" if binary else "ascii"
    header = (f"ply\nformat {fmt} 1.0\nelement vertex {len(pts)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n")
    p = Path(path)
    with open(p, "wb") as f:
        f.write(header.encode("ascii"))
        if binary:
            f.write(pts.astype("<f4").tobytes())
        else:
            for x, y, z in pts:
                f.write(f"{float(x)!r} {float(y)!r} {float(z)!r}\n".encode())
    return p
