"""Global fusion from Python: the persistent structural map.

The work is done in C++: ``GlobalMapper`` tracks (``include/bevstruct/map/``)
and ``PostProcessor`` runs the output stages over the tracked map
(``include/bevstruct/postprocess/``: reflections, clutter, columns, hidden stretches,
Manhattan, rooms). This module adds the conveniences around them::

    >>> import bevstruct as bs
    >>> mapper = bs.GlobalMapper(bs.GlobalMapConfig())
    >>> post = bs.PostProcessor(bs.PostProcessConfig())  # one per run: it keeps room ids stable
    >>> for k, (walls, pose) in enumerate(frames):       # walls: (N, 4) x1 y1 x2 y2, sensor frame
    ...     mapper.update(walls, pose=pose)                # or a LocalFusionResult
    >>> m = post.run(mapper.tracked_map(), mapper)       # StructuralMap: confirmed walls, columns, rooms
    >>> m.wall_array()                                     # (N, 9) id x1 y1 x2 y2 rho alpha hits misses
    >>> bs.map.save_map(m, "out/")                         # map.json, map.svg, map.png

Poses are ``SE2``, ``(x, y, yaw)``, a 3x3 SE(2) or a 4x4 / 3x4 SE(3) matrix
(reduced to x, y, yaw; use :func:`level_cloud` to remove roll and pitch from
the cloud first). Ids are stable for the whole run and never reused.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, Iterable, Optional, Tuple, Union

import numpy as np

from ._core import (  # noqa: F401  (re-exported)
    AssociationConfig,
    AssociationPolicy,
    ElementStatus,
    GlobalMapConfig,
    GlobalMapper,
    GlobalUpdateStats,
    LevelledPose,
    ManhattanConfig,
    MapColumn,
    MapWall,
    PostProcessConfig,
    PostProcessor,
    Room,
    RoomConfig,
    StructuralMap,
    VisibilityConfig,
    WallFilterModel,
    assign,
    level_points,
    level_pose,
    wall_match_score,
)

PathLike = Union[str, Path]

__all__ = [
    "AssociationConfig",
    "AssociationPolicy",
    "ElementStatus",
    "GlobalMapConfig",
    "GlobalMapper",
    "GlobalUpdateStats",
    "LevelledPose",
    "ManhattanConfig",
    "MapColumn",
    "MapWall",
    "PostProcessConfig",
    "PostProcessor",
    "Room",
    "RoomConfig",
    "StructuralMap",
    "VisibilityConfig",
    "WallFilterModel",
    "assign",
    "build_map",
    "level_cloud",
    "level_points",
    "level_pose",
    "load_map",
    "map_to_dict",
    "save_map",
    "wall_match_score",
]


def load_map(path: PathLike) -> StructuralMap:
    """Reads a map.json (CONTRACTS.md schema); RuntimeError names a bad file or field."""
    return StructuralMap.load(str(path))


def map_to_dict(m: StructuralMap) -> Dict[str, Any]:
    """The map as the map.json dict."""
    return json.loads(m.to_json(-1))


def save_map(m: StructuralMap, out_dir: PathLike, png_resolution_m_per_px: float = 0.05) -> Dict[str, Path]:
    """Writes ``map.json``, ``map.svg`` and ``map.png`` into `out_dir` (created); returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "map.json", "svg": out / "map.svg", "png": out / "map.png"}
    m.save_json(str(paths["json"]))
    m.save_svg(str(paths["svg"]))
    m.save_png(str(paths["png"]), png_resolution_m_per_px)
    return paths


def level_cloud(points: np.ndarray, T_map_sensor: np.ndarray) -> Tuple[np.ndarray, Any]:
    """Gravity compensation: rotate a (N, 3) cloud by the pose's roll and pitch.

    Returns ``(levelled points (N, 3) float64, SE2 of the levelled frame)``;
    cut the z band on the levelled points and hand the SE2 to the mapper.
    """
    lp = level_pose(np.asarray(T_map_sensor, dtype=np.float64))
    return level_points(points, lp.R_level), lp.T_map_level


def build_map(frames: Iterable[Any], poses: Optional[Iterable[Any]] = None,
              config: Optional[GlobalMapConfig] = None,
              post: Optional[PostProcessConfig] = None) -> Tuple[StructuralMap, GlobalMapper]:
    """Runs global fusion over `frames`, then the output stages, and returns ``(map, mapper)``.

    Each frame is a ``LocalFusionResult``, an (N, 4) wall array, or a
    ``(walls, columns)`` pair of arrays, in the sensor frame. `poses` gives one
    pose per frame (None = static sensor). `post` configures the output stages
    (default ``PostProcessConfig()``).
    """
    mapper = GlobalMapper(config if config is not None else GlobalMapConfig())
    pose_list = list(poses) if poses is not None else None
    for k, f in enumerate(frames):
        pose = pose_list[k] if pose_list is not None else None
        if isinstance(f, tuple):
            walls, cols = f
            mapper.update(np.asarray(walls, dtype=np.float64).reshape(-1, 4), pose=pose, frame_index=k,
                          columns=np.asarray(cols, dtype=np.float64).reshape(-1, 3))
        else:
            mapper.update(f, pose=pose, frame_index=k)
    tracked = mapper.tracked_map()
    return PostProcessor(post if post is not None else PostProcessConfig()).run(tracked, mapper), mapper
