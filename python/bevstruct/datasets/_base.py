"""The dataset protocol, the frame record and the loader registry.

Every loader is a sequence of :class:`Frame` (``len(ds)`` and ``ds[i]``), so
the pipeline, the CLI and the sweeps do not care where the points came from.
The loader for a path is chosen by :func:`open_dataset` from an explicit
registry: each entry is ``(name, guess_fn, factory)``; ``guess_fn(path)``
returns a score (0 = not mine, higher = more specific) and the best score
wins. Users add their own formats with :func:`register_loader`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Protocol, Tuple, Union, runtime_checkable

import numpy as np

PathLike = Union[str, Path]


class DatasetError(ValueError):
    """A dataset path or file that cannot be read (names the file and the problem)."""


@dataclass
class Frame:
    """One scan.

    Attributes:
        points: (N, 3) float32 x y z in the sensor frame [m], REP-103; or (N, 2)
            float32 x y for a 2D laser scan (such frames skip the flatten stage).
        pose: (4, 4) float64 T_map_sensor, or None when the dataset has no poses.
        timestamp: seconds (any epoch), or None when unknown.
        index: position of the frame in its dataset.
        extras: loader-specific arrays (e.g. ``intensity`` (N,), or an Ouster
            ``range_image`` (rows, cols) uint32 in mm for the range-image path).
    """

    points: np.ndarray
    pose: Optional[np.ndarray] = None
    timestamp: Optional[float] = None
    index: int = 0
    extras: Dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise DatasetError(f"Frame.points: expected shape (N, 2) or (N, 3), got {pts.shape}")
        self.points = np.ascontiguousarray(pts, dtype=np.float32)
        if self.pose is not None:
            pose = np.asarray(self.pose, dtype=np.float64)
            if pose.shape != (4, 4):
                raise DatasetError(f"Frame.pose: expected a (4, 4) T_map_sensor, got shape {pose.shape}")
            self.pose = pose

    @property
    def is_2d(self) -> bool:
        """True for a 2D scan ((N, 2) points), which skips flattening."""
        return self.points.shape[1] == 2

    @property
    def pose_se2(self) -> Optional[Tuple[float, float, float]]:
        """The pose projected to SE(2) as (x_m, y_m, yaw_rad), or None."""
        if self.pose is None:
            return None
        return float(self.pose[0, 3]), float(self.pose[1, 3]), float(np.arctan2(self.pose[1, 0], self.pose[0, 0]))


@runtime_checkable
class Dataset(Protocol):
    """What every loader provides. A loader may also have ``gt_path`` (the
    recording's gt.json, or None): ``bevstruct run`` and the sweeps score
    against it."""

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> Frame: ...


class SequenceBase:
    """Helper base: iteration, negative indices, a bounds check and a repr."""

    name = "dataset"
    path: Path = Path()  #: the recording (each loader sets it)
    gt_path: Optional[Path] = None  #: its ground truth (gt.json), when it has one

    def __len__(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    def _get(self, index: int) -> Frame:  # pragma: no cover - overridden
        raise NotImplementedError

    def __getitem__(self, index: int) -> Frame:
        n = len(self)
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"{type(self).__name__} index must be an int, got {type(index).__name__}")
        i = int(index) + n if index < 0 else int(index)
        if not 0 <= i < n:
            raise IndexError(f"{type(self).__name__}: frame {index} out of range (0..{n - 1})")
        return self._get(i)

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, frames={len(self)})"


# --------------------------------------------------------------------------- registry

GuessFn = Callable[[Path], int]
Factory = Callable[..., Dataset]


@dataclass(frozen=True)
class LoaderEntry:
    name: str
    guess: GuessFn
    factory: Factory
    description: str = ""


_REGISTRY: Dict[str, LoaderEntry] = {}


def register_loader(name: str, guess_fn: GuessFn, factory: Factory, description: str = "", *, replace: bool = False) -> None:
    """Registers a loader.

    Args:
        name: the loader's name (``open_dataset(path, loader=name)`` forces it).
        guess_fn: ``guess_fn(path: Path) -> int``: 0 if the path is not this
            format, higher for a more specific match (built-ins use 10 for an
            extension match and 20 for a folder layout or content check).
            It must be cheap and must not raise.
        factory: ``factory(path, **options) -> Dataset``.
        replace: allow overriding an existing entry of the same name.
    """
    if not name or not isinstance(name, str):
        raise ValueError("register_loader: name must be a non-empty string")
    if name in _REGISTRY and not replace:
        raise ValueError(f"register_loader: a loader named {name!r} exists (pass replace=True to override)")
    if not callable(guess_fn) or not callable(factory):
        raise TypeError("register_loader: guess_fn and factory must be callables")
    _REGISTRY[name] = LoaderEntry(name, guess_fn, factory, description)


def unregister_loader(name: str) -> None:
    """Removes a loader (KeyError if absent)."""
    del _REGISTRY[name]


def loaders() -> List[LoaderEntry]:
    """The registered loaders, in registration order."""
    return list(_REGISTRY.values())


def guess_loader(path: PathLike) -> Optional[str]:
    """Name of the best-scoring loader for `path`, or None."""
    p = Path(path)
    best, best_score = None, 0
    for entry in _REGISTRY.values():
        try:
            score = int(entry.guess(p))
        except Exception:  # a guess must never break the others
            score = 0
        if score > best_score:
            best, best_score = entry.name, score
    return best


def open_dataset(path: PathLike, loader: Optional[str] = None, **options: Any) -> Dataset:
    """Opens `path` with the named loader, or the one guessed from the path.

    Raises:
        FileNotFoundError: the path does not exist.
        DatasetError: no loader recognises it (the message lists the formats),
            or the file is malformed.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"dataset path does not exist: {p}")
    if loader is None:
        loader = guess_loader(p)
        if loader is None:
            names = ", ".join(f"{e.name} ({e.description})" if e.description else e.name for e in _REGISTRY.values())
            raise DatasetError(f"cannot tell the format of {p}; known formats: {names}")
    elif loader not in _REGISTRY:
        raise DatasetError(f"unknown loader {loader!r}; known: {', '.join(_REGISTRY)}")
    return _REGISTRY[loader].factory(p, **options)

