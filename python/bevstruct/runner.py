"""Runs the C++ pipeline over a dataset and writes a results folder:

    OUT/map.json      the map (CONTRACTS.md schema)
    OUT/map.svg/.png  pictures of the map (C++ writers)
    OUT/map_points.png  the map over the accumulated flattened points
    OUT/timings.csv   one row per frame: points in, walls out, per-stage ms, total ms
    OUT/config.yaml   the resolved config
    OUT/metrics.json  when the dataset has ground truth (SEQ/gt.json)

The pipeline is ``bevstruct._core.Pipeline(config)``: ``process(points,
pose) -> FrameResult``, ``map_json(include_candidates)`` and
``save_map(json, svg, png, include_candidates)``. An object with the same
methods (and a result with ``timings_ms``, ``walls``, ``columns`` and
``points_2d``) can be passed as `pipeline`; the tests pass a stand-in.
"""
from __future__ import annotations

import csv
import json
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Union

import numpy as np

from . import _core
from .config import Section, save_config
from .eval import eval_files, json_default
from .refine import complete_map, refine_map

PathLike = Union[str, Path]


def make_pipeline(cfg: Section) -> _core.Pipeline:
    """``_core.Pipeline`` built from the resolved config."""
    return _core.Pipeline(cfg.to_core())


def timings_of(result: _core.FrameResult) -> Dict[str, float]:
    """Per-stage timings [ms] of a FrameResult (``timings_ms``: flatten, bev,
    detect, local_fusion, global_fusion, height, total)."""
    return {str(k): float(v) for k, v in result.timings_ms.items()}


def pose_arg(points: np.ndarray, pose: Optional[np.ndarray]) -> Any:
    """The pose as Pipeline.process wants it: the 4x4 T_map_sensor for a 3D
    cloud (its roll and pitch level the cloud), (x, y, yaw) for a 2D scan
    (the binding's 2D path takes a planar pose)."""
    if pose is None or points.shape[1] != 2:
        return pose
    return np.array([pose[0, 3], pose[1, 3], np.arctan2(pose[1, 0], pose[0, 0])])


def pipeline_map(pipe: _core.Pipeline, include_candidates: bool = False) -> Dict[str, Any]:
    """The pipeline's current map as a map.json dict."""
    return json.loads(pipe.map_json(include_candidates))


def export_map(pipe: _core.Pipeline, out: Path, points: Optional[np.ndarray] = None,
               include_candidates: bool = False) -> Dict[str, Any]:
    """Writes map.json, map.svg and map.png with the C++ writers
    (``Pipeline.save_map``); and, when `points` are given, map_points.png:
    the map over the accumulated flattened points (map frame)."""
    from .plot import save_map_images

    pipe.save_map(str(out / "map.json"), str(out / "map.svg"), str(out / "map.png"), include_candidates)
    data = json.loads((out / "map.json").read_text())
    if points is not None and len(points):
        save_map_images(data, out, points=points, stem="map_points", formats=("png",))
    return data


@dataclass
class RunResult:
    out_dir: Path
    frames: int
    map: Dict[str, Any]
    timings: List[Dict[str, Any]] = field(default_factory=list)
    metrics: Optional[Dict[str, Any]] = None
    refined_map: Optional[Dict[str, Any]] = None      #: map_refined.json (run_dataset(refine=...))
    refined_metrics: Optional[Dict[str, Any]] = None  #: metrics_refined.json
    completed_map: Optional[Dict[str, Any]] = None    #: map_completed.json (run_dataset(complete=True))
    completed_metrics: Optional[Dict[str, Any]] = None  #: metrics_completed.json
    warnings: List[str] = field(default_factory=list)  #: what looked wrong with the input (also warnings.warn)
    detector: str = ""  #: the wall detector that ran
    detector_backend: str = ""  #: YOLO: its inference backend, and why ("" for the classic detectors)

    def stage_summary(self) -> Dict[str, Dict[str, float]]:
        """Per stage (and total): median, mean, std [ms] over the frames."""
        keys = [k for k in (self.timings[0] if self.timings else {}) if k.endswith("_ms")]
        out = {}
        for k in keys:
            v = np.array([row[k] for row in self.timings if row.get(k) is not None], dtype=float)
            if len(v):
                out[k[:-3]] = {"median": float(np.median(v)), "mean": float(v.mean()), "std": float(v.std())}
        return out


def _transform(points: np.ndarray, pose: Optional[np.ndarray]) -> np.ndarray:
    p = points[:, :2].astype(np.float64) if pose is None or points.shape[1] == 2 else points.astype(np.float64)
    if pose is None:
        return p[:, :2]
    if p.shape[1] == 2:
        return p @ pose[:2, :2].T + pose[:2, 3]
    return (p @ pose[:3, :3].T + pose[:3, 3])[:, :2]


class _ThinnedPoints:
    """Map-frame points accumulated over frames, thinned evenly: each frame adds
    every `every`-th of its points, and past `cap` points every other point
    is dropped and `every` doubles (the picture and refine_map inputs)."""

    def __init__(self, cap: int, dtype: Any = np.float64, with_ids: bool = False) -> None:
        self.cap, self.dtype, self.with_ids = cap, dtype, with_ids
        self.every, self.count = 1, 0
        self.pts: List[np.ndarray] = []
        self.ids: List[np.ndarray] = []

    def add(self, points: np.ndarray, pose: Optional[np.ndarray], frame: int) -> None:
        q = _transform(points[::self.every], pose).astype(self.dtype)
        self.pts.append(q)
        if self.with_ids:
            self.ids.append(np.full(len(q), frame, dtype=np.int64))
        self.count += len(q)
        if self.count > self.cap:
            self.pts = [np.concatenate(self.pts)[::2]]
            if self.with_ids:
                self.ids = [np.concatenate(self.ids)[::2]]
            self.count = len(self.pts[0])
            self.every *= 2

    def points(self) -> Optional[np.ndarray]:
        return np.concatenate(self.pts) if self.pts else None

    def scan_ids(self) -> np.ndarray:
        return np.concatenate(self.ids) if self.ids else np.zeros(0, dtype=np.int64)


def run_dataset(dataset: Any, cfg: Section, out_dir: PathLike, pipeline: Any = None, progress: bool = True,
                max_frames: Optional[int] = None, picture_points: int = 200_000,
                on_frame: Optional[Callable[[int, Any], None]] = None,
                include_candidates: Optional[bool] = None,
                refine: Optional[Dict[str, Any]] = None, refine_points: int = 4_000_000,
                complete: bool = False, config_header: str = "") -> RunResult:
    """Feeds every frame to the pipeline and writes the results folder.

    include_candidates: also export walls not yet confirmed by global fusion;
    None = only when the run is shorter than the hits a wall needs to be
    confirmed (``global_.confirm_hits``), e.g. a single scan.

    refine: also refine the final map against the run's points
    (``bevstruct.refine.refine_map`` with these keyword arguments, e.g.
    ``{"min_scans": 2}``; the points are each frame's z band in the map frame
    with the frame index as scan id, thinned evenly to at most
    ``refine_points``) and write ``map_refined.json`` (and
    ``metrics_refined.json`` with a ground truth). ``map.json`` stays the
    pipeline's own map.

    complete: then also add walls where those points show straight structure
    that no refined wall explains (``bevstruct.refine.complete_map``, with
    refine's ``min_scans``) and write ``map_completed.json`` (and
    ``metrics_completed.json``). Needs ``refine``.

    config_header: comment lines written at the top of config.yaml (the
    automatic choices and their reasons, ``AutoConfig.yaml_comment()``)."""
    if refine is not None and not isinstance(refine, dict):
        raise TypeError(f"refine: expected a dict of refine_map keyword arguments or None, got {type(refine).__name__}")
    if complete and refine is None:
        raise ValueError("complete=True needs refine (e.g. refine={'min_scans': 2}): walls are added to the refined map")
    if refine_points < 1:
        raise ValueError(f"refine_points must be >= 1, got {refine_points}")
    pipe = pipeline if pipeline is not None else make_pipeline(cfg)
    n = len(dataset) if max_frames is None else min(len(dataset), max_frames)
    if n == 0:
        raise ValueError("the dataset has no frames")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "config.yaml", header=config_header)
    rows: List[Dict[str, Any]] = []
    band = (cfg.flatten.z_min_m, cfg.flatten.z_max_m)
    picture = _ThinnedPoints(2 * picture_points, np.float32)
    ref = _ThinnedPoints(refine_points, with_ids=True) if refine is not None else None  # frame index = scan id
    it: Any = range(n)
    if progress and sys.stderr.isatty():  # a bar in a log file is hundreds of carriage returns
        from tqdm import tqdm

        it = tqdm(it, desc="frames", unit="frame")
    kept_2d = 0  # points that survived the flatten stage, over all frames
    for i in it:
        frame = dataset[i]
        t0 = time.perf_counter()
        res = pipe.process(frame.points, pose_arg(frame.points, frame.pose))
        wall_ms = (time.perf_counter() - t0) * 1e3
        st = timings_of(res)
        row: Dict[str, Any] = {"frame": i, "timestamp": frame.timestamp, "points": len(frame.points),
                               "walls": len(res.walls), "columns": len(res.columns)}
        for k, v in st.items():
            row[k if k.endswith("_ms") else f"{k}_ms"] = v
        row.setdefault("total_ms", wall_ms)
        row["python_ms"] = wall_ms
        row["points_2d"] = int(res.points_2d)
        kept_2d += int(res.points_2d)
        rows.append(row)
        if on_frame is not None:
            on_frame(i, res)
        # points for the picture: the flattened band, in the map frame, thinned
        pts = frame.points
        if pts.shape[1] == 3:
            pts = pts[(pts[:, 2] >= band[0]) & (pts[:, 2] <= band[1])]
        if len(pts):
            picture.add(pts, frame.pose, i)
            if ref is not None:
                ref.add(pts, frame.pose, i)
    _write_timings(out / "timings.csv", rows)
    points = picture.points()
    if include_candidates is None:
        include_candidates = n < cfg.global_.confirm_hits
    map_data = export_map(pipe, out, points=points, include_candidates=include_candidates)
    result = RunResult(out, n, map_data, rows, detector=pipe.detector_name,
                       detector_backend=(f"{pipe.detector_backend}; {pipe.detector_backend_reason}"
                                         if pipe.detector_backend else ""))
    if kept_2d == 0:
        fl = cfg.flatten
        detail = (f" (the z band [{fl.z_min_m}, {fl.z_max_m}] m in the sensor frame and the range "
                  f"[{fl.min_range_m}, {fl.max_range_m}] m)")
        total_in = sum(int(r["points"]) for r in rows)
        if total_in == 0:
            result.warnings.append(f"the {n} frames hold no points, so the map is empty")
        else:
            result.warnings.append(f"no point of the {total_in} in {n} frames passed the flatten stage{detail}, so "
                                   "the map is empty: is the z band below the floor or above the ceiling, or every "
                                   "point out of range? (--z-band ZMIN ZMAX, --set flatten.max_range_m=...)")
    for w in result.warnings:
        warnings.warn(w, RuntimeWarning, stacklevel=2)
    gt = getattr(dataset, "gt_path", None)  # optional in the Dataset protocol (datasets/_base.py)
    if gt is not None:
        result.metrics = eval_files(out / "map.json", gt)
        (out / "metrics.json").write_text(json.dumps(result.metrics, indent=1, default=json_default))
    if refine is not None:
        assert ref is not None  # made above whenever refine is given
        rp = ref.points()
        result.refined_map = refine_map(map_data, rp if rp is not None else np.zeros((0, 2)), scan_ids=ref.scan_ids(),
                                        **refine)
        result.refined_map["refine"]["thinned_every"] = ref.every
        (out / "map_refined.json").write_text(json.dumps(result.refined_map, indent=1, default=json_default))
        if gt is not None:
            result.refined_metrics = eval_files(out / "map_refined.json", gt)
            (out / "metrics_refined.json").write_text(json.dumps(result.refined_metrics, indent=1, default=json_default))
        if complete:
            result.completed_map = complete_map(result.refined_map, rp if rp is not None else np.zeros((0, 2)),
                                                ref.scan_ids(), min_scans=int(refine.get("min_scans", 1)))
            (out / "map_completed.json").write_text(json.dumps(result.completed_map, indent=1, default=json_default))
            if gt is not None:
                result.completed_metrics = eval_files(out / "map_completed.json", gt)
                (out / "metrics_completed.json").write_text(
                    json.dumps(result.completed_metrics, indent=1, default=json_default))
    return result


def summary_metrics(m: Mapping[str, Any]) -> Dict[str, float]:
    """Flat scalars of an eval dict: f1, precision, recall, ..., column_f1."""
    def num(v: Any) -> float:
        return float("nan") if v is None else float(v)

    out: Dict[str, float] = {}
    w = m.get("walls", {}) if isinstance(m.get("walls"), Mapping) else {}
    for k in ("f1", "precision", "recall", "distance_error_m", "angle_error_rad"):
        if k in w:
            out[k] = num(w[k])
    c = m.get("columns", {}) if isinstance(m.get("columns"), Mapping) else {}
    for k in ("f1", "precision", "recall"):
        if k in c:
            out[f"column_{k}"] = num(c[k])
    for k, v in m.items():  # flat dicts (another eval's layout) pass through
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out.setdefault(k, float(v))
    return out


def _write_timings(path: Path, rows: List[Dict[str, Any]]) -> None:
    keys: List[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r[k]) for k in keys})
