"""The paper's map metrics, on maps and ground truth in any of the usual forms.

The scoring runs in C++ (``bevstruct._core.evaluate_structure``; the rules are
documented in ``include/bevstruct/eval/metrics.hpp``). In short:

* walls are cut into pieces of at most ``sample_step_m`` (1 cm by default);
* a piece is *covered* by a segment of the other side when the lines are
  within the angle gate, the piece's centre projects inside the segment and
  lies within the distance gate of its line;
* **recall** = covered ground-truth length / ground-truth length;
* **precision** = predicted length over ground truth not already credited to
  another prediction / predicted length (a wall found twice scores 1/2);
* **F1** = 2PR / (P + R); the **distance error** is the length-weighted
  perpendicular distance of the matched part's midpoint to the ground-truth
  line; the **angle error** the length-weighted angle between the lines;
* **columns** are matched one to one by centre distance;
* **thick walls**: a wall with a ``thickness`` t (map.json, or gt.json) stands
  for its two faces at ±t/2 from its centre line, and is credited on either
  face (shared CONTRACTS.md); a wall without one is its own line.

Every result is reported at two tolerances: :data:`STRICT` (0.10 m, 2°) and
:data:`LOOSE` (0.30 m, 5°, the method's).

``bevstruct eval MAP GT`` calls :func:`eval_files`.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _core

__all__ = [
    "STRICT",
    "LOOSE",
    "Tolerance",
    "Structure",
    "WallScores",
    "ColumnScores",
    "ToleranceResult",
    "EvalReport",
    "load_structure",
    "evaluate",
    "eval_files",
    "evaluate_rooms",
    "plot_evaluation",
]


@dataclass(frozen=True)
class Tolerance:
    """One matching tolerance (metres and radians)."""

    name: str
    distance_m: float  #: gate on the perpendicular distance [m]
    angle_rad: float  #: gate on the angle between the lines [rad]
    column_distance_m: float  #: gate on the column centre distance [m]

    def config(self, sample_step_m: float = 0.01) -> "_core.EvalConfig":
        """The C++ config (raises ValueError naming a bad field)."""
        return _core.EvalConfig(
            distance_tol_m=self.distance_m,
            angle_tol_rad=self.angle_rad,
            column_distance_tol_m=self.column_distance_m,
            sample_step_m=sample_step_m,
        )


#: 0.10 m, 2°, columns 0.10 m.
STRICT = Tolerance("strict", 0.10, math.radians(2.0), 0.10)
#: 0.30 m, 5°, columns 0.30 m: the method's tolerance.
LOOSE = Tolerance("loose", 0.30, math.radians(5.0), 0.30)


@dataclass
class Structure:
    """Walls (N, 4) [x1, y1, x2, y2] and columns (K, 3) [cx, cy, r], float64, metres.

    ``wall_thickness_m`` (N,) is each wall's thickness, NaN where the wall is
    a plain line (unknown thickness); ``None`` means NaN for every wall."""

    walls: np.ndarray
    columns: np.ndarray
    frame: str = ""
    wall_thickness_m: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        self.walls = _as_table(self.walls, 4, "walls")
        self.columns = _as_table(self.columns, 3, "columns")
        n = len(self.walls)
        if self.wall_thickness_m is None:
            self.wall_thickness_m = np.full(n, np.nan)
        else:
            th = np.asarray(self.wall_thickness_m, dtype=np.float64).reshape(-1)
            if th.shape != (n,):
                raise ValueError(f"wall_thickness_m: expected {n} values (one per wall), got shape {th.shape}")
            bad = ~np.isnan(th) & ~(np.isfinite(th) & (th >= 0))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"wall_thickness_m[{i}] must be NaN (a plain line) or finite >= 0, got {th[i]}")
            self.wall_thickness_m = np.ascontiguousarray(th)


StructureLike = Union[str, Path, Mapping[str, Any], Structure, np.ndarray, Sequence[Any], Any]


def _as_table(a: Any, cols: int, name: str) -> np.ndarray:
    if a is None:
        return np.zeros((0, cols))
    arr = np.asarray(a, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, cols))
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (N, {cols}), got {arr.shape}")
    return np.ascontiguousarray(arr)


def load_structure(obj: StructureLike, name: str = "map") -> Structure:
    """Walls and columns from any of:

    * a path to a gt.json or map.json (read by the C++ reader);
    * a parsed JSON dict with the same schema;
    * a :class:`Structure`;
    * a ``_core.StructuralMap`` (``Pipeline.map()``, ``GlobalMapper.map()``);
    * a ``(walls, columns)`` pair of arrays, or a walls array alone;
    * ``None`` or ``[]`` (empty).
    """
    if isinstance(obj, Structure):
        return obj
    if isinstance(obj, (str, Path)):
        d = _core.read_structure_json(str(obj))
        return Structure(d["walls"], d["columns"], d["frame"], d["wall_thickness_m"])
    if isinstance(obj, Mapping):
        d = _core.parse_structure_json(json.dumps(obj, default=json_default), name)
        return Structure(d["walls"], d["columns"], d["frame"], d["wall_thickness_m"])
    if isinstance(obj, _core.StructuralMap):
        d = _core.parse_structure_json(obj.to_json(), name)
        return Structure(d["walls"], d["columns"], d["frame"], d["wall_thickness_m"])
    if obj is None:
        return Structure(np.zeros((0, 4)), np.zeros((0, 3)))
    if isinstance(obj, np.ndarray):
        return Structure(obj, np.zeros((0, 3)))
    if isinstance(obj, (tuple, list)):
        if len(obj) == 0:
            return Structure(np.zeros((0, 4)), np.zeros((0, 3)))
        try:  # a list of [x1, y1, x2, y2] rows
            arr = np.asarray(obj, dtype=np.float64)
        except (ValueError, TypeError):
            arr = None
        if arr is not None and arr.ndim == 2 and arr.shape[1] == 4:
            return Structure(arr, np.zeros((0, 3)))
        if len(obj) == 2:
            return Structure(obj[0], obj[1])
    raise TypeError(f"{name}: cannot read walls and columns from {type(obj).__name__}")


def json_default(o: Any) -> Any:
    """``json.dumps(..., default=json_default)``: numpy arrays and scalars as
    lists and numbers; anything else is a TypeError naming its type."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


@dataclass(frozen=True)
class WallScores:
    """Length-weighted wall scores at one tolerance (NaN errors when nothing matched)."""

    recall: float
    precision: float
    f1: float
    distance_error_m: float
    angle_error_rad: float
    gt_length_m: float
    pred_length_m: float
    covered_gt_length_m: float
    matched_pred_length_m: float
    duplicate_pred_length_m: float
    n_gt: int
    n_pred: int


@dataclass(frozen=True)
class ColumnScores:
    """Column scores at one tolerance (one-to-one matching by centre distance)."""

    precision: float
    recall: float
    f1: float
    center_error_m: float
    radius_error_m: float
    n_gt: int
    n_pred: int
    n_matched: int


@dataclass
class ToleranceResult:
    """Scores at one tolerance, plus the per-wall detail the pictures use."""

    tolerance: Tolerance
    walls: WallScores
    columns: ColumnScores
    detail: dict = field(repr=False, default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready (NaN → None), without the detail arrays."""
        return _clean(
            {
                "tolerance": asdict(self.tolerance),
                "walls": asdict(self.walls),
                "columns": asdict(self.columns),
            }
        )


@dataclass
class EvalReport:
    """Results per tolerance name ('strict', 'loose', ...)."""

    results: dict
    prediction: Structure = field(repr=False, default=None)  # type: ignore[assignment]
    ground_truth: Structure = field(repr=False, default=None)  # type: ignore[assignment]

    def __getitem__(self, name: str) -> ToleranceResult:
        return self.results[name]

    @property
    def strict(self) -> ToleranceResult:
        return self.results["strict"]

    @property
    def loose(self) -> ToleranceResult:
        return self.results["loose"]

    def to_dict(self) -> dict:
        """``{tolerance name: {"tolerance", "walls", "columns"}}``, JSON-ready."""
        return {k: v.to_dict() for k, v in self.results.items()}

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = []
        for k, r in self.results.items():
            w, c = r.walls, r.columns
            lines.append(
                f"{k:>7} ({r.tolerance.distance_m:.2f} m, {math.degrees(r.tolerance.angle_rad):.0f} deg): "
                f"walls F1 {w.f1:.3f} P {w.precision:.3f} R {w.recall:.3f} "
                f"dist {w.distance_error_m:.3f} m angle {math.degrees(w.angle_error_rad):.2f} deg | "
                f"columns P {c.precision:.3f} R {c.recall:.3f} ({c.n_matched}/{c.n_gt})"
            )
        return "\n".join(lines)


def _clean(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def evaluate(
    prediction: StructureLike,
    ground_truth: StructureLike,
    tolerances: Iterable[Tolerance] = (STRICT, LOOSE),
    sample_step_m: float = 0.01,
) -> EvalReport:
    """Scores a predicted map against ground truth at each tolerance.

    Both are read with :func:`load_structure`. Raises ValueError when both
    name a frame and the frames differ, or on bad shapes or values.
    """
    pred = load_structure(prediction, "prediction")
    gt = load_structure(ground_truth, "ground truth")
    if pred.frame and gt.frame and pred.frame != gt.frame:
        raise ValueError(f"frames differ: prediction is in '{pred.frame}', ground truth in '{gt.frame}'")
    results = {}
    for tol in tolerances:
        raw = _core.evaluate_structure(pred.walls, gt.walls, pred.columns, gt.columns, tol.config(sample_step_m),
                                       pred_thickness_m=pred.wall_thickness_m, gt_thickness_m=gt.wall_thickness_m)
        results[tol.name] = ToleranceResult(
            tolerance=tol,
            walls=WallScores(**raw["walls"]),
            columns=ColumnScores(**raw["columns"]),
            detail={k: v for k, v in raw.items() if k not in ("walls", "columns")},
        )
    return EvalReport(results, pred, gt)


def _rooms_and_doors(obj: Any, name: str) -> tuple:
    """(polygons, door midpoints (N, 2)) of a StructuralMap or a map.json-style dict
    ({"rooms": [{"polygon": ...}], "doors": [{"p1", "p2"}]})."""
    if isinstance(obj, _core.StructuralMap):
        polys = [np.asarray(r.polygon, dtype=np.float64) for r in obj.rooms]
        doors = [np.asarray(d.midpoint, dtype=np.float64) for d in obj.doors]
    elif isinstance(obj, Mapping):
        if "rooms" not in obj:
            raise ValueError(f"{name}: a dict needs 'rooms' (a list of {{'polygon': [[x, y], ...]}})")
        polys = [np.asarray(r["polygon"], dtype=np.float64) for r in obj["rooms"]]
        doors = [(np.asarray(d["p1"], dtype=np.float64) + np.asarray(d["p2"], dtype=np.float64)) / 2
                 for d in obj.get("doors", [])]
    else:
        raise TypeError(f"{name}: expected a StructuralMap or a dict with 'rooms', got {type(obj).__name__}")
    for i, p in enumerate(polys):
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"{name}: room {i} polygon must be (K, 2), got shape {p.shape}")
    return polys, np.asarray(doors, dtype=np.float64).reshape(-1, 2)


def evaluate_rooms(prediction: Any, truth: Any, *, ignore: Optional[Sequence[Any]] = None,
                   iou_threshold: float = 0.5, cell_m: float = 0.05, door_tolerance_m: float = 0.3) -> dict:
    """Room and door scores of a map against true rooms (eval/rooms.hpp): room
    precision, recall and F1 at IoU >= ``iou_threshold``, the mean IoU of the
    matched rooms, and door precision and recall within ``door_tolerance_m``.

    ``prediction`` and ``truth``: a StructuralMap or a dict with "rooms"
    (each with a "polygon") and optionally "doors" (each with "p1", "p2").
    ``ignore``: polygons of true rooms the sensor never entered; a predicted
    room mostly inside them counts for nothing."""
    pp, pd = _rooms_and_doors(prediction, "prediction")
    tp, td = _rooms_and_doors(truth, "truth")
    ign = [np.asarray(p, dtype=np.float64) for p in ignore] if ignore else None
    return _clean(_core.evaluate_rooms(pp, tp, pd, td, ignore=ign, iou_threshold=iou_threshold, cell_m=cell_m,
                                       door_tolerance_m=door_tolerance_m))


def eval_files(map_path: Union[str, Path], gt_path: Union[str, Path], **kwargs: Any) -> dict:
    """What ``bevstruct eval MAP GT`` prints: the metrics of a map.json against
    a gt.json as a JSON-ready dict::

        {"map": ..., "gt": ...,
         "tolerance": {...}, "walls": {...}, "columns": {...},   # the method's (loose) tolerance
         "strict": {"tolerance", "walls", "columns"}, "loose": {...}}

    FileNotFoundError names a missing file, RuntimeError one that cannot be
    read; ValueError a bad value, or a map and a ground truth given the wrong
    way round (a map.json's walls carry ids, a gt.json's do not)."""
    for p, what in ((map_path, "map"), (gt_path, "ground truth")):
        if not Path(p).is_file():
            raise FileNotFoundError(f"{what} file does not exist: {p}")
    if _has_wall_ids(map_path) is False and _has_wall_ids(gt_path) is True:
        raise ValueError(f"the map and the ground truth look swapped: {map_path}'s walls have no ids (a gt.json), "
                         f"{gt_path}'s have (a map.json); the order is MAP GT")
    report = evaluate(Path(map_path), Path(gt_path), **kwargs)
    per_tol = report.to_dict()
    out: dict = {"map": str(map_path), "gt": str(gt_path)}
    primary: dict = per_tol.get("loose") or next(iter(per_tol.values()), {})
    out.update(primary)
    out.update(per_tol)
    return out


def _has_wall_ids(path: Union[str, Path]) -> Optional[bool]:
    """Whether every wall of a structure file has an "id" (None: no walls, or
    unreadable, which evaluate() then reports)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    walls = data.get("walls") if isinstance(data, dict) else None
    if not isinstance(walls, list) or not walls:
        return None
    return all(isinstance(w, dict) and "id" in w for w in walls)


def _interval_segments(walls: np.ndarray, intervals: np.ndarray) -> np.ndarray:
    """(I, 3) [wall, s0, s1] → (I, 2, 2) line pieces."""
    if len(intervals) == 0:
        return np.zeros((0, 2, 2))
    idx = intervals[:, 0].astype(int)
    p1, p2 = walls[idx, :2], walls[idx, 2:]
    t = p2 - p1
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.stack([p1 + intervals[:, 1:2] * t, p1 + intervals[:, 2:3] * t], axis=1)


def _complement(walls: np.ndarray, intervals: np.ndarray) -> np.ndarray:
    """The parts of every (non-degenerate) wall not in `intervals`, as intervals."""
    out = []
    by_wall: dict = {}
    for w, s0, s1 in intervals:
        by_wall.setdefault(int(w), []).append((s0, s1))
    for i, (x1, y1, x2, y2) in enumerate(walls):
        length = math.hypot(x2 - x1, y2 - y1)
        if length <= 0:
            continue
        cur = 0.0
        for s0, s1 in sorted(by_wall.get(i, [])):
            if s0 > cur + 1e-9:
                out.append((i, cur, s0))
            cur = max(cur, s1)
        if cur < length - 1e-9:
            out.append((i, cur, length))
    return np.asarray(out, dtype=np.float64).reshape(-1, 3)


def plot_evaluation(report: EvalReport, tolerance: str = "loose", ax: Any = None, title: str | None = None) -> Any:
    """Draws the map over the ground truth: GT covered (thick light green), GT
    missed (thick red), predictions matched (green), unmatched (orange) and
    duplicate (purple); columns as circles. Returns the matplotlib axes."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 6))
    r = report[tolerance]
    pred, gt = report.prediction, report.ground_truth
    d = r.detail
    pred_ok = np.concatenate([d["pred_matched"], d["pred_duplicate"]]) if len(d["pred_duplicate"]) else d["pred_matched"]
    layers = [
        (gt.walls, d["gt_covered"], "#9be39b", 6.0, 1),
        (gt.walls, _complement(gt.walls, d["gt_covered"]), "#e03030", 6.0, 1),
        (pred.walls, d["pred_matched"], "#1a7f1a", 1.8, 3),
        (pred.walls, d["pred_duplicate"], "#8a2be2", 1.8, 3),
        (pred.walls, _complement(pred.walls, pred_ok), "#ff8c00", 1.8, 3),
    ]
    for walls, iv, colour, width, z in layers:
        segs = _interval_segments(walls, iv)
        if len(segs):
            ax.add_collection(LineCollection(list(segs), colors=colour, linewidths=width, zorder=z, capstyle="butt"))
    matched_pred_cols = set(int(m[0]) for m in d["column_matches"])
    matched_gt_cols = set(int(m[1]) for m in d["column_matches"])
    for i, (cx, cy, rad) in enumerate(gt.columns):
        ax.add_patch(plt.Circle((cx, cy), max(rad, 0.05), fill=False, lw=2.5, zorder=1,
                                color="#9be39b" if i in matched_gt_cols else "#e03030"))
    for i, (cx, cy, rad) in enumerate(pred.columns):
        ax.add_patch(plt.Circle((cx, cy), max(rad, 0.05), fill=False, lw=1.2, zorder=3,
                                color="#1a7f1a" if i in matched_pred_cols else "#ff8c00"))
    pts = [a.reshape(-1, 2) for a in (gt.walls, pred.walls) if len(a)]
    pts += [c[:, :2] for c in (gt.columns, pred.columns) if len(c)]
    if pts:
        allp = np.concatenate(pts)
        lo, hi = allp.min(axis=0) - 1.0, allp.max(axis=0) + 1.0
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    w = r.walls
    ax.set_title(title or f"{tolerance}: F1 {w.f1:.3f}  P {w.precision:.3f}  R {w.recall:.3f}")
    ax.legend(
        handles=[
            Line2D([], [], color="#9be39b", lw=5, label="GT covered"),
            Line2D([], [], color="#e03030", lw=5, label="GT missed"),
            Line2D([], [], color="#1a7f1a", lw=2, label="map matched"),
            Line2D([], [], color="#ff8c00", lw=2, label="map unmatched"),
            Line2D([], [], color="#8a2be2", lw=2, label="map duplicate"),
        ],
        loc="upper right",
        fontsize=7,
    )
    return ax
