"""The LiDAR scene simulator and the KITTI-style sequences it writes.

The ray casting runs in C++ (``bevstruct._core.sim``); this module adds the
plain-Python entry points:

- :func:`simulate` — one of the four benchmark scenarios (``garage``,
  ``corridor``, ``laboratory``, ``hallway``) → a sequence folder; this is what
  ``bevstruct simulate SCENARIO --out DIR`` calls.
- :func:`simulate_plan` — any floor plan (external-plan JSON, see
  ``include/bevstruct/sim/floorplan.hpp``) along a trajectory → a sequence.
- :func:`read_kitti_sequence` — any KITTI-style folder as plain arrays
  (frames as (N, 4) float32, poses as (F, 4, 4) float64, gt.json as a dict),
  read with the dataset reader ``bevstruct.datasets.kitti``, whose
  :func:`write_kitti_sequence` is re-exported here.
- :func:`write_yolo_dataset` — YOLO-OBB training data (re-exported from
  :mod:`bevstruct.yolo_data`).

Sequence folder (shared/CONTRACTS.md)::

    SEQ/velodyne/000000.bin   float32 x y z intensity per point, sensor frame
    SEQ/poses.txt             12 numbers per line: T_map_sensor 3x4 row-major
    SEQ/gt.json               {"units": "m", "frame": "map",
                               "walls": [{"p1": [x, y], "p2": [x, y], "normal": [nx, ny], "glass": false}],
                               "columns": [{"center": [x, y], "radius": r}]}
    SEQ/plan.json             the floor plan (external-plan JSON)
    SEQ/sim.json              scenario, sensor and the ground-truth rule

Ground truth = the wall faces the sensor saw: faces of wall prisms hit by
direct (non-phantom) returns inside the flatten z band [-0.3, 1.2] m (levelled sensor
frame), binned at 5 cm along each face line, gaps ≤ 0.25 m closed, pieces
< 0.3 m dropped; columns hit by ≥ 5 such returns (radius = half side for
square columns). ``normal`` points to the side the sensor saw.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _core
from .config import set_fields
from .datasets.kitti import KittiSequence, read_kitti_bin, write_kitti_sequence

if TYPE_CHECKING:  # served lazily by __getattr__ below
    from .yolo_data import YoloDataConfig, render_yolo_sample, write_yolo_dataset

_sim = _core.sim

PathLike = Union[str, Path]

#: The benchmark scenarios.
SCENARIOS = ("garage", "corridor", "laboratory", "hallway")
#: Sensor presets (LidarConfig.preset names).
SENSORS = ("os2-32", "os2-64", "os2-128", "vlp16", "os1-64", "laser-2d")

# Re-exported C++ types.
Scene = _sim.Scene
FloorPlan = _sim.FloorPlan
LidarConfig = _sim.LidarConfig
LidarSimulator = _sim.LidarSimulator
VisibilityConfig = _sim.VisibilityConfig
Pedestrian = _sim.Pedestrian
PrimitiveKind = _sim.PrimitiveKind
HitSurface = _sim.HitSurface
make_scenario = _sim.make_scenario
generate_floor_plan = _sim.generate_floor_plan
trajectory_along = _sim.trajectory_along


def lidar_config(sensor: str = "os2-64", **overrides: Any) -> "_sim.LidarConfig":
    """A LidarConfig preset (``os2-32``, ``os2-64``, ``os2-128``, ``vlp16``,
    ``os1-64``, ``laser-2d``),
    or an Ouster metadata JSON path, with field overrides, e.g.
    ``lidar_config("os2-128", range_noise_sigma_m=0.03, seed=4)``."""
    if str(sensor).endswith(".json"):
        cfg = _sim.LidarConfig.preset("os2-64")
        cfg.model = _core.SensorModel.from_ouster_json(str(sensor))
    else:
        cfg = _sim.LidarConfig.preset(str(sensor))
    set_fields(cfg, overrides, "lidar_config")
    cfg.validate()
    return cfg


def simulate(scenario: str, out_dir: PathLike, seed: int = 0, frames: Optional[int] = None,
             sensor: Union[str, "_sim.LidarConfig"] = "os2-64", noise_seed: Optional[int] = None,
             mount_height_m: float = 0.7) -> Path:
    """Simulates a benchmark scenario into the KITTI-style folder ``out_dir``.

    Parameters
    ----------
    scenario : garage, corridor, laboratory or hallway.
    out_dir : the sequence folder (created; existing frames are overwritten).
    seed : layout seed (clutter, cars, pedestrians, trajectory jitter); 0 is
        the reference layout. Also the noise seed unless ``noise_seed`` is given.
    frames : number of frames (default: the scenario's, ≥ 100).
    sensor : a preset name, an Ouster metadata JSON path, or a LidarConfig.
    mount_height_m : sensor height above the floor [m].

    Returns the folder path. Raises ValueError on an unknown scenario/sensor.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {', '.join(SCENARIOS)}")
    if frames is not None and int(frames) < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    cfg = sensor if isinstance(sensor, _sim.LidarConfig) else lidar_config(sensor)
    cfg.seed = int(seed if noise_seed is None else noise_seed)
    cfg.mount_height_m = float(mount_height_m)
    sc = _sim.make_scenario(scenario, int(seed), int(frames or 0), float(mount_height_m))
    out = Path(out_dir)
    _clear_frames(out)
    _sim.simulate_to_disk(sc, cfg, out)
    return out


def simulate_plan(plan: Union[PathLike, Dict[str, Any], list, "_sim.FloorPlan"], out_dir: PathLike,
                  poses: Optional[np.ndarray] = None, waypoints: Optional[Sequence[Sequence[float]]] = None,
                  frames: int = 100, closed: bool = False, sensor: Union[str, "_sim.LidarConfig"] = "os2-64",
                  seed: int = 0, mount_height_m: float = 0.7, name: str = "custom") -> Path:
    """Simulates any floor plan along a trajectory into a sequence folder.

    ``plan``: a FloorPlan, a dict/list in the external-plan JSON format, or a
    path to such a JSON file. The trajectory is either ``poses`` ((F, 4, 4)
    T_map_sensor) or ``waypoints`` ((K, 2) metres; ``frames`` level poses at
    ``mount_height_m`` evenly spaced along them).
    """
    fp = _as_plan(plan)
    if poses is None:
        if waypoints is None:
            raise ValueError("simulate_plan: give poses or waypoints")
        poses = _sim.trajectory_along([np.asarray(w, float) for w in waypoints], int(frames), float(mount_height_m),
                                      bool(closed))
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses: expected shape (F, 4, 4), got {poses.shape}")
    sc = _sim.custom_scenario(fp, poses, name)
    cfg = sensor if isinstance(sensor, _sim.LidarConfig) else lidar_config(sensor)
    cfg.seed = int(seed)
    out = Path(out_dir)
    _clear_frames(out)
    _sim.simulate_to_disk(sc, cfg, out)
    return out


def _as_plan(plan: Any) -> "_sim.FloorPlan":
    if isinstance(plan, _sim.FloorPlan):
        return plan
    if isinstance(plan, (dict, list)):
        return _sim.FloorPlan.from_json(json.dumps(plan))
    return _sim.FloorPlan.from_json_file(str(plan))


def _clear_frames(out: Path) -> None:
    vel = out / "velodyne"
    if vel.is_dir():
        for f in vel.glob("*.bin"):
            f.unlink()


# ---------------------------------------------------------------------------
# Reading sequences
# ---------------------------------------------------------------------------
@dataclass
class SequenceData:
    """What :func:`read_kitti_sequence` returns."""
    path: Path                        #: the sequence folder
    frame_paths: List[Path]           #: velodyne/*.bin in frame order
    frames: List[np.ndarray]          #: (N, 4) float32 per frame (empty list if not loaded)
    poses: Optional[np.ndarray]       #: (F, 4, 4) float64 T_map_sensor, or None (static sensor)
    ground_truth: Optional[Dict[str, Any]] = None  #: gt.json, if present
    meta: Dict[str, Any] = field(default_factory=dict)  #: sim.json, if present

    def __len__(self) -> int:
        return len(self.frame_paths)

    def points(self, i: int) -> np.ndarray:
        """Frame i (loaded on demand if frames were not loaded)."""
        return self.frames[i] if self.frames else read_kitti_bin(self.frame_paths[i])

    def pose(self, i: int) -> np.ndarray:
        """T_map_sensor of frame i (identity for a static sensor)."""
        return np.eye(4) if self.poses is None else self.poses[i]


def read_kitti_sequence(path: PathLike, load_points: bool = True) -> SequenceData:
    """Reads a KITTI-style folder (velodyne/*.bin, optional poses.txt,
    gt.json and sim.json) with the dataset reader
    (``bevstruct.datasets.kitti.KittiSequence``: frames in the order of their
    numbers). With ``load_points=False`` only the file list is read (use
    ``.points(i)``). Raises DatasetError (a ValueError) naming the file when
    velodyne/ is missing or empty, a scan is truncated, or poses.txt is
    malformed or has another count than the frames."""
    seq = KittiSequence(path)
    gt = json.loads(seq.gt_path.read_text()) if seq.gt_path is not None else None
    meta = json.loads((seq.path / "sim.json").read_text()) if (seq.path / "sim.json").is_file() else {}
    frames = [read_kitti_bin(f) for f in seq.files] if load_points else []
    return SequenceData(seq.path, list(seq.files), frames, seq.poses, gt, meta)


def read_ground_truth(path: PathLike) -> Dict[str, Any]:
    """gt.json (or a sequence folder holding one) → dict with "walls" and "columns"."""
    p = Path(path)
    if p.is_dir():
        p = p / "gt.json"
    gt = json.loads(p.read_text())
    if not isinstance(gt, dict) or gt.get("units", "m") != "m":
        raise RuntimeError(f"{p}: not a gt.json in metres")
    gt.setdefault("walls", [])
    gt.setdefault("columns", [])
    return gt


def __getattr__(name: str) -> Any:  # lazy: the YOLO generator pulls in more
    if name in ("write_yolo_dataset", "render_yolo_sample", "YoloDataConfig"):
        from . import yolo_data

        return getattr(yolo_data, name)
    raise AttributeError(f"module 'bevstruct.sim' has no attribute {name!r}")


__all__ = [
    "SCENARIOS", "SENSORS", "Scene", "FloorPlan", "LidarConfig", "LidarSimulator", "VisibilityConfig", "Pedestrian",
    "PrimitiveKind", "HitSurface", "make_scenario", "generate_floor_plan", "trajectory_along", "lidar_config",
    "simulate", "simulate_plan", "SequenceData", "read_kitti_sequence",
    "write_kitti_sequence", "read_ground_truth", "write_yolo_dataset", "render_yolo_sample", "YoloDataConfig",
]
