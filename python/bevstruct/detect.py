"""The four detectors (Hough, LSD, DBSCAN-aided RANSAC, YOLO-OBB) as thin Python wrappers.

The C++ detectors live in ``bevstruct._core`` (``HoughDetector``,
``LsdDetector``, ``RansacDetector``, ``YoloObbDetector`` with ``HoughConfig``,
``LsdConfig``, ``RansacConfig``, ``YoloObbConfig``); all four take the same
``run(points=, image=, grid=)`` and return the same dict. This module adds a :class:`Detections` dataclass of numpy
arrays, a registry by name, and :func:`detect`, which runs a detector on one
frame::

    >>> det = make_detector("ransac", seed=7)
    >>> out = detect(det, points=pts)              # (N, 2) metres, sensor frame
    >>> out.walls.shape                            # (K, 4) x1 y1 x2 y2 [m]

Image detectors need the BEV image and its grid::

    >>> img = bs.Rasterizer(rc).rasterize(pts)
    >>> out = detect(make_detector("lsd"), image=img, grid=rc.grid)
"""
from __future__ import annotations

import dataclasses
from typing import Any, Dict, Optional, Tuple

import numpy as np

from . import _core
from .config import set_fields

#: Detector name → (_core detector class, _core config class).
REGISTRY: Dict[str, Tuple[type, type]] = {
    "hough": (_core.HoughDetector, _core.HoughConfig),
    "lsd": (_core.LsdDetector, _core.LsdConfig),
    "ransac": (_core.RansacDetector, _core.RansacConfig),
    "yolo": (_core.YoloObbDetector, _core.YoloObbConfig),
}


@dataclasses.dataclass(frozen=True)
class Detections:
    """The output of one detector on one frame (sensor frame, metres).

    Attributes:
        walls: (N, 4) float64, wall centre lines x1 y1 x2 y2 [m].
        wall_scores: (N,) float64 confidence in [0, 1].
        wall_thickness_m: (N,) float64 band thickness [m]; NaN where unknown.
        wall_support: (N,) int32 points / pixels / merged primitives behind each wall.
        columns: (M, 3) float64 small objects cx cy r [m].
        column_scores: (M,) float64.
        pixel_segments: (K, 4) float64 raw image segments u1 v1 u2 v2 [px] (Hough, LSD).
        point_labels: (P,) int32 per input point DBSCAN label, -1 = noise (RANSAC).
        crop: (x, y, w, h) image region the detector ran on; (0, 0, 0, 0) = none.
    """

    walls: np.ndarray
    wall_scores: np.ndarray
    wall_thickness_m: np.ndarray
    wall_support: np.ndarray
    columns: np.ndarray
    column_scores: np.ndarray
    pixel_segments: np.ndarray
    point_labels: np.ndarray
    crop: Tuple[int, int, int, int]

    @classmethod
    def from_core(cls, d: Dict[str, Any]) -> "Detections":
        """Wraps the dict returned by a ``_core`` detector's ``run`` (no copy)."""
        return cls(**{f.name: d[f.name] for f in dataclasses.fields(cls)})

    @property
    def num_walls(self) -> int:
        return int(self.walls.shape[0])

    @property
    def wall_lengths_m(self) -> np.ndarray:
        """(N,) wall lengths [m]."""
        return np.hypot(self.walls[:, 2] - self.walls[:, 0], self.walls[:, 3] - self.walls[:, 1])


def make_detector(name: str, config: Any = None, **fields: Any) -> Any:
    """Builds the ``_core`` detector ``name`` ('hough', 'lsd', 'ransac' or 'yolo').

    ``config`` is a ``_core`` config object (default: the C++ defaults);
    ``fields`` set its attributes first (``make_detector('ransac', seed=3)``).
    Raises ValueError for an unknown name or field, or a config that fails validate().
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown detector {name!r}; expected one of {sorted(REGISTRY)}")
    det_cls, cfg_cls = REGISTRY[name]
    cfg = set_fields(config if config is not None else cfg_cls(), fields, f"make_detector({name!r})")
    return det_cls(cfg)


def detect(detector: Any, points: Optional[np.ndarray] = None, image: Optional[np.ndarray] = None,
           grid: Optional[Any] = None) -> Detections:
    """Runs ``detector`` on one frame and returns :class:`Detections`.

    points: (N, 2) float32/float64 metres (float32 C-contiguous is used in place).
    image: (H, W) uint8 BEV, 255 = occupied, with its ``BevGrid`` ``grid``.
    """
    return Detections.from_core(detector.run(points=points, image=image, grid=grid))
