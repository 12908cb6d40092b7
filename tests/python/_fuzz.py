"""Shared by the fuzz tests: byte-level mutations of a valid file, drawn by hypothesis."""
from __future__ import annotations

from hypothesis import strategies as st

#: (kind, position, value) edits: 0 bit flip, 1 truncation, 2 insertion, 3 byte overwrite.
EDITS = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 1 << 20), st.integers(0, 255)), min_size=1, max_size=6)


def mutate(data: bytes, edits) -> bytes:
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
