"""bevstruct: LiDAR scans → BEV images → a stable structural map (walls, columns, rooms).

The hot path runs in the C++ extension ``bevstruct._core``; this package adds
typed wrappers, I/O, the CLI and experiment tooling.
"""
from . import (
    _core,
    cluster,  # noqa: E402,F401  (DBSCAN and local fusion)
    map,  # noqa: E402,F401  (global fusion)
    realdata,  # noqa: E402,F401  (floor-plan-free measures on real recordings)
    refine,  # noqa: E402,F401  (offline refinement and completion of a finished map)
)
from ._core import (  # noqa: E402,F401  (re-exported API, detectors and YOLO-OBB included)
    OCCUPIED,
    SE2,
    BeamLut,
    BevGrid,
    EnvelopeMergeConfig,
    FlattenConfig,
    Flattener,
    HoughConfig,
    HoughDetector,
    HoughPreprocess,
    LsdConfig,
    LsdDetector,
    PolarSegment,
    RansacConfig,
    RansacDetector,
    RasterizeConfig,
    Rasterizer,
    SensorModel,
    YoloObbConfig,
    YoloObbDetector,
    line_angle_diff,
    merge_envelopes,
    occupied_bounds,
    polar_to_segments,
    segments_to_polar,
    unproject_range_image,
    wrap_to_pi,
)
from .cluster import DbscanResult, LocalFusion, LocalFusionConfig, SegmentMetric, dbscan  # noqa: E402,F401
from .config import default_config, load_config  # noqa: E402,F401  (config mirror)
from .datasets import Frame, open_dataset, register_loader  # noqa: E402,F401  (loaders)
from .detect import Detections, detect, make_detector  # noqa: E402,F401
from .eval import eval_files, evaluate  # noqa: E402,F401  (map metrics)
from .map import (  # noqa: E402,F401
    AssociationConfig,
    AssociationPolicy,
    ElementStatus,
    GlobalMapConfig,
    GlobalMapper,
    ManhattanConfig,
    PostProcessConfig,
    PostProcessor,
    RoomConfig,
    StructuralMap,
    VisibilityConfig,
    WallFilterModel,
    assign,
    level_pose,
    load_map,
    save_map,
    wall_match_score,
)
from .sim import read_kitti_sequence, simulate  # noqa: E402,F401  (simulator)

__version__: str = _core.__version__

__all__ = [
    "__version__",
    "OCCUPIED",
    "BeamLut",
    "BevGrid",
    "Flattener",
    "FlattenConfig",
    "PolarSegment",
    "Rasterizer",
    "RasterizeConfig",
    "SE2",
    "SensorModel",
    "line_angle_diff",
    "occupied_bounds",
    "polar_to_segments",
    "segments_to_polar",
    "unproject_range_image",
    "wrap_to_pi",
    # detectors
    "Detections",
    "EnvelopeMergeConfig",
    "HoughConfig",
    "HoughDetector",
    "HoughPreprocess",
    "LsdConfig",
    "LsdDetector",
    "RansacConfig",
    "RansacDetector",
    "detect",
    "make_detector",
    "merge_envelopes",
    # config and datasets
    "Frame",
    "default_config",
    "load_config",
    "open_dataset",
    "register_loader",
    # simulator
    "read_kitti_sequence",
    "simulate",
    # DBSCAN and local fusion
    "DbscanResult",
    "LocalFusion",
    "LocalFusionConfig",
    "SegmentMetric",
    "cluster",
    "dbscan",
    # global fusion
    "AssociationConfig",
    "AssociationPolicy",
    "ElementStatus",
    "GlobalMapConfig",
    "GlobalMapper",
    "ManhattanConfig",
    "PostProcessConfig",
    "PostProcessor",
    "RoomConfig",
    "StructuralMap",
    "VisibilityConfig",
    "WallFilterModel",
    "assign",
    "level_pose",
    "load_map",
    "map",
    "save_map",
    "wall_match_score",
    "YoloObbConfig",
    "YoloObbDetector",
]
