"""Files that ship inside the package: the config presets and the YOLO-OBB models.

They are found through ``importlib.resources``, so they work from any
directory and from a wheel as from a checkout:

    >>> import bevstruct.resources as r
    >>> r.preset_names()
    ['apartment', 'carmen', 'dense_lidar', 'yolo_320']
    >>> r.model_path().name
    'yolo_obb.onnx'
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import List

DEFAULT_MODEL = "yolo_obb.onnx"


def _dir(name: str) -> Path:
    # The package is always installed as plain files (no zip import), so the
    # traversable is a real folder that C++ can open by path.
    return Path(str(resources.files("bevstruct") / name))


def preset_names() -> List[str]:
    """The shipped config presets, by name (``--config NAME``)."""
    return sorted(p.stem for p in _dir("configs").glob("*.yaml"))


def preset_path(name: str) -> Path:
    """The file of the shipped preset `name` (``dense_lidar`` or ``dense_lidar.yaml``).

    Raises FileNotFoundError naming the known presets."""
    stem = name[:-5] if name.endswith(".yaml") else name
    p = _dir("configs") / f"{stem}.yaml"
    if not p.is_file():
        raise FileNotFoundError(f"no config file or shipped preset named {name!r}; "
                                f"presets: {', '.join(preset_names())}")
    return p


def model_names() -> List[str]:
    """The shipped ONNX models."""
    return sorted(p.name for p in _dir("models").glob("*.onnx"))


def model_path(name: str = DEFAULT_MODEL) -> Path:
    """The shipped ONNX model `name` (default: the 640 px YOLO-OBB model of the default config)."""
    p = _dir("models") / name
    if not p.is_file():
        raise FileNotFoundError(f"no shipped model named {name!r}; models: {', '.join(model_names())}")
    return p
