"""Shared pieces of the accuracy table and the latency breakdown:
the scenario/detector lists, the paper's published F1, simulating a scenario
into a cached KITTI-style sequence, and running the whole pipeline on it.

Everything that touches another stage's API lives in the small adapter
functions below (``simulate_sequence``, ``make_pipeline``, ``frame_timings``,
``map_structure``), so the benchmark scripts themselves only see plain data.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

SCENARIOS = ("garage", "corridor", "laboratory", "hallway")
DETECTORS = ("hough", "lsd", "ransac", "yolo")
STAGES = ("flatten", "bev", "detector", "local_fusion", "global_fusion")

#: The paper's published F1 (Li et al., Table of the four scenarios), per detector:
#: Garage, Corridor, Laboratory, Classroom hallway.
PAPER_F1: Dict[str, Dict[str, float]] = {
    "yolo": {"garage": 0.85, "corridor": 0.72, "laboratory": 0.84, "hallway": 0.62},
    "hough": {"garage": 0.86, "corridor": 0.73, "laboratory": 0.61, "hallway": 0.53},
    "lsd": {"garage": 0.66, "corridor": 0.52, "laboratory": 0.58, "hallway": 0.43},
    "ransac": {"garage": 0.67, "corridor": 0.61, "laboratory": 0.39, "hallway": 0.18},
}

ROOT = Path(__file__).resolve().parents[1]


def limit_threads(n: int) -> None:
    """Caps the math libraries' thread pools (call before heavy imports)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM"):
        os.environ[var] = str(n)
    try:
        import cv2  # noqa: F401  (only if the Python OpenCV is installed)

        cv2.setNumThreads(n)
    except Exception:
        pass


# ----------------------------------------------------------------------------- adapters

def simulate_sequence(scenario: str, seed: int, frames: int, cache_dir: Path) -> Path:
    """A KITTI-style folder (velodyne/, poses.txt, gt.json) of `scenario`
    with layout `seed` and `frames` frames (≤ 0: the scenario's own count,
    the whole trajectory), simulated once (OS2-64 preset) and cached."""
    out = Path(cache_dir) / f"{scenario}_s{seed}_f{frames if frames > 0 else 'all'}"
    if (out / "gt.json").is_file() and (out / "poses.txt").is_file():
        return out
    from bevstruct import sim

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    sim.simulate(scenario, tmp, seed=seed, frames=frames if frames > 0 else None)
    if out.exists():  # another process won the race
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
        return out
    tmp.rename(out)
    return out



def parse_value(text: str):
    """A command-line KEY=VALUE value: true/false, int, float, else the string."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text

def make_pipeline(detector: str, overrides: Optional[Dict[str, Any]] = None) -> Any:
    """The whole pipeline with `detector`, the project's default config, the reach-top filter and the height-evidence test on."""
    from bevstruct import config as bcfg

    # The simulated OS2-64 has dense rings: the reach-top height filter and the
    # map's height-evidence test (both off by default because they need dense
    # rings, pipeline.hpp, map/height_evidence.hpp) are on here.
    ov: Dict[str, Any] = {"detector": detector, "flatten.reach_top_filter": True, "height.enabled": True}
    if detector == "yolo":  # the shipped model, wherever the benchmark is started from
        ov["yolo.model_path"] = os.environ.get("BEVSTRUCT_YOLO_MODEL", str(ROOT / "python" / "bevstruct" / "models" / "yolo_obb.onnx"))
    ov.update(overrides or {})
    try:
        cfg = bcfg.load_config(None, overrides=ov)
    except bcfg.ConfigError:
        if "yolo.model_path" not in ov:
            raise
        ov.pop("yolo.model_path")  # a build whose config has no yolo section yet
        cfg = bcfg.load_config(None, overrides=ov)
    try:  # the runner's constructor (config Section -> _core.Pipeline)
        from bevstruct.runner import make_pipeline as _make
    except ImportError:
        _make = None
    if _make is not None:
        return _make(cfg)
    import bevstruct as bs

    return bs.Pipeline(cfg)


def _stage_key(name: str) -> Optional[str]:
    n = name.lower().replace("-", "_").replace(" ", "_")
    if n.endswith("_ms"):
        n = n[:-3]
    if n.startswith("flatten") or n in ("level", "z_band"):
        return "flatten"
    if n in ("bev", "rasterize", "raster", "rasterise"):
        return "bev"
    if n.startswith("detect"):
        return "detector"
    if n.startswith("local"):
        return "local_fusion"
    if n.startswith("global") or n == "map":
        return "global_fusion"
    return None


def frame_timings(result: Any) -> Dict[str, float]:
    """Per-stage milliseconds of one FrameResult, keyed by STAGES (+ 'total')."""
    t = getattr(result, "timings_ms", None)
    if t is None:
        t = getattr(result, "timings", None)
    if t is None:
        raise AttributeError("FrameResult has no timings")
    if not isinstance(t, dict):
        t = {k: getattr(t, k) for k in dir(t) if not k.startswith("_") and isinstance(getattr(t, k), (int, float))}
    out = {s: 0.0 for s in STAGES}
    total = None
    for k, v in t.items():
        if k.lower().startswith("total"):
            total = float(v)
            continue
        key = _stage_key(k)
        if key is not None:
            out[key] += float(v)
    out["total"] = total if total is not None else sum(out[s] for s in STAGES)
    return out


def map_structure(pipeline: Any) -> Any:
    """The pipeline's final map in a form bevstruct.eval.load_structure reads."""
    if callable(getattr(pipeline, "map_json", None)):  # _core.Pipeline: map.json text
        return pipeline.map_json()
    m = pipeline.map
    for attr in ("to_dict", "to_json"):
        if hasattr(m, attr):
            return m
    if hasattr(m, "save_json"):
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "map.json"
            m.save_json(str(p))
            return p.read_text()
    raise AttributeError("pipeline.map cannot be exported to map.json")


# ----------------------------------------------------------------------------- running

@dataclass
class RunOutput:
    """One sequence through one pipeline."""

    map_doc: dict
    timings: List[Dict[str, float]] = field(default_factory=list)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    frames: int = 0


def run_pipeline(seq_dir: Path, detector: str, max_frames: Optional[int] = None,
                 overrides: Optional[Dict[str, Any]] = None) -> RunOutput:
    """Runs every frame (with its pose) through a fresh pipeline; returns the
    final map as a map.json dict and the per-frame stage timings."""
    import json

    from bevstruct.datasets import open_dataset

    ds = open_dataset(seq_dir)
    n = len(ds) if max_frames is None else min(len(ds), max_frames)
    frames = [ds[i] for i in range(n)]  # load first: I/O is not part of the timings
    pipe = make_pipeline(detector, overrides)
    out = RunOutput(map_doc={})
    c0, t0 = time.process_time(), time.perf_counter()
    for f in frames:
        res = pipe.process(f.points, f.pose)
        out.timings.append(frame_timings(res))
    out.wall_s = time.perf_counter() - t0
    out.cpu_s = time.process_time() - c0
    out.frames = n
    m = map_structure(pipe)
    if isinstance(m, str):
        out.map_doc = json.loads(m)
    elif hasattr(m, "to_dict"):
        out.map_doc = m.to_dict()
    else:
        text = m.to_json()
        out.map_doc = json.loads(text) if isinstance(text, str) else dict(text)
    return out


def percentile(values: Sequence[float], q: float) -> float:
    """The q-th percentile (0..100) by linear interpolation; NaN when empty."""
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else float("nan")
