"""Shared pieces of the accuracy table and the latency breakdown:
the scenario/detector lists, the paper's published F1, simulating a scenario
into a cached KITTI-style sequence, and running the whole pipeline on it.

Everything that touches the library lives in the small functions below
(``simulate_sequence``, ``make_pipeline``, ``frame_timings``,
``run_pipeline``), so the benchmark scripts themselves only see plain data.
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
STAGES = ("flatten", "bev", "detector", "local_fusion", "global_fusion", "height", "free_space")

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
    from bevstruct.runner import make_pipeline as make_core_pipeline

    # The simulated OS2-64 has dense rings: the reach-top height filter and the
    # map's height-evidence test (both off by default because they need dense
    # rings, pipeline.hpp, height/height_evidence.hpp) are on here.
    ov: Dict[str, Any] = {"detector": detector, "flatten.reach_top_filter": True, "height.enabled": True}
    if detector == "yolo":  # the shipped model, wherever the benchmark is started from
        ov["yolo.model_path"] = os.environ.get("BEVSTRUCT_YOLO_MODEL", str(ROOT / "python" / "bevstruct" / "models" / "yolo_obb.onnx"))
    ov.update(overrides or {})
    return make_core_pipeline(bcfg.load_config(None, overrides=ov))


def frame_timings(result: Any) -> Dict[str, float]:
    """Per-stage milliseconds of one FrameResult, keyed by STAGES (+ 'total')."""
    t = result.timings
    return {"flatten": t.flatten_ms, "bev": t.bev_ms, "detector": t.detect_ms, "local_fusion": t.local_fusion_ms,
            "global_fusion": t.global_fusion_ms, "height": t.height_ms, "free_space": t.free_space_ms,
            "total": t.total_ms}


# ----------------------------------------------------------------------------- running

@dataclass
class RunOutput:
    """One sequence through one pipeline."""

    map_doc: dict
    timings: List[Dict[str, float]] = field(default_factory=list)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    frames: int = 0
    map_ms: float = 0.0  #: the final Pipeline.map() and its JSON [ms]


def run_pipeline(seq_dir: Path, detector: str, max_frames: Optional[int] = None,
                 overrides: Optional[Dict[str, Any]] = None) -> RunOutput:
    """Runs every frame (with its pose) through a fresh pipeline; returns the
    final map as a map.json dict and the per-frame stage timings."""
    from bevstruct.datasets import open_dataset
    from bevstruct.runner import pipeline_map

    ds = open_dataset(seq_dir)
    n = len(ds) if max_frames is None else min(len(ds), max_frames)
    pipe = make_pipeline(detector, overrides)
    out = RunOutput(map_doc={})
    # One frame in memory at a time, as `bevstruct run` streams them, so that a
    # peak RSS is the pipeline's and not the sequence's; reading a frame is
    # outside the timed calls.
    for i in range(n):
        f = ds[i]
        c0, t0 = time.process_time(), time.perf_counter()
        res = pipe.process(f.points, f.pose)
        out.wall_s += time.perf_counter() - t0
        out.cpu_s += time.process_time() - c0
        out.timings.append(frame_timings(res))
        del f
    out.frames = n
    t1 = time.perf_counter()
    out.map_doc = pipeline_map(pipe)  # the output stages, rooms included, and the JSON text
    out.map_ms = 1000.0 * (time.perf_counter() - t1)
    return out


def percentile(values: Sequence[float], q: float) -> float:
    """The q-th percentile (0..100) by linear interpolation; NaN when empty."""
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else float("nan")
