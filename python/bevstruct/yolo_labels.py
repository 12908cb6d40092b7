"""Reader for YOLO-OBB label files (the Ultralytics OBB text format).

One box per line::

    class x1 y1 x2 y2 x3 y3 x4 y4

class an integer in ``0 .. n_classes-1`` (0 = wall, 1 = column here), the four
corners normalised by the image side, each in [0, 1]. Blank lines are
skipped. This is the format :func:`bevstruct.yolo_data.write_yolo_dataset`
writes and the training code (:mod:`bevstruct.train.train_yolo`) reads, so a
dataset labelled by another tool trains here too.

Anything else (a short or long line, a non-integer or unknown class, a
non-number, NaN or Inf, a coordinate outside [0, 1], bytes that are not text)
raises :class:`LabelError` naming the file and the line: a label file is never
skipped or half read in silence.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Tuple, Union

import numpy as np

from .datasets._base import DatasetError

__all__ = ["LabelError", "read_obb_labels", "parse_obb_labels"]


class LabelError(DatasetError):
    """A YOLO-OBB label file that does not follow the format; the message
    names the file and the line. A :class:`~bevstruct.datasets.DatasetError`
    (so a ``ValueError``), like every reader's error."""


def parse_obb_labels(text: str, source: str = "<labels>", n_classes: int = 2) -> Tuple[np.ndarray, np.ndarray]:
    """Parses label text. Returns ``(classes, corners)``: int64 ``(K,)`` and
    float32 ``(K, 4, 2)`` normalised corners, in file order."""
    if not isinstance(n_classes, int) or isinstance(n_classes, bool) or n_classes < 1:
        raise ValueError(f"n_classes must be an integer >= 1, got {n_classes!r}")
    classes = []
    corners = []
    for ln, line in enumerate(text.splitlines(), 1):
        v = line.split()
        if not v:
            continue
        where = f"{source}:{ln}"
        if len(v) != 9:
            raise LabelError(f"{where}: expected 9 fields 'class x1 y1 x2 y2 x3 y3 x4 y4', got {len(v)}")
        try:
            c = int(v[0])
        except ValueError:
            raise LabelError(f"{where}: class {v[0]!r} is not an integer") from None
        if not 0 <= c < n_classes:
            raise LabelError(f"{where}: class {c} is outside 0..{n_classes - 1}")
        xy = []
        for k, s in enumerate(v[1:], 1):
            try:
                f = float(s)
            except ValueError:
                raise LabelError(f"{where}: field {k + 1} {s!r} is not a number") from None
            if not math.isfinite(f):
                raise LabelError(f"{where}: field {k + 1} is {s!r}; coordinates must be finite")
            if not 0.0 <= f <= 1.0:
                raise LabelError(f"{where}: field {k + 1} = {s} is outside [0, 1] (coordinates are normalised "
                                 "by the image side)")
            xy.append(f)
        classes.append(c)
        corners.append(xy)
    return (np.asarray(classes, np.int64).reshape(-1),
            np.asarray(corners, np.float32).reshape(-1, 4, 2))


def read_obb_labels(path: Union[str, Path], n_classes: int = 2) -> Tuple[np.ndarray, np.ndarray]:
    """Reads one label file; see :func:`parse_obb_labels`. A missing file is
    a ``FileNotFoundError``; bytes that are not UTF-8 text a :class:`LabelError`."""
    p = Path(path)
    data = p.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise LabelError(f"{p}: not UTF-8 text (byte {e.start})") from None
    return parse_obb_labels(text, str(p), n_classes)
