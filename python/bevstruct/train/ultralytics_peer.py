"""The Ultralytics OBB peer: an Ultralytics YOLO11/YOLOv8 oriented-box model,
built from its model yaml (never from pretrained weights), exported to ONNX
and run by bevstruct's C++ runner unchanged (``YoloObbConfig.input_channels =
3``: Ultralytics models take the grey BEV replicated into three channels).

Ultralytics is AGPL-3.0: its code is a peer to measure against, installed from
PyPI (``pip install bevstruct[peer]``), and its weights are never committed.

Offline: Ultralytics reaches the network for fonts, weights, the hub, event
analytics and missing requirements unless told not to. :func:`offline` sets,
before the first ``import ultralytics``:

- ``YOLO_OFFLINE=1``: its online check answers "offline" without a DNS query,
  so nothing is downloaded and no requirement is auto-updated;
- ``YOLO_AUTOINSTALL=false``: a missing requirement is an error, not a pip run;
- ``YOLO_CONFIG_DIR``: its settings file goes to a folder the caller names,
  not the home directory;

and then, in those settings, ``sync`` (analytics and crash reports) and every
logger integration (ClearML, Comet, DVC, MLflow, Ray Tune, TensorBoard, W&B)
off. Training passes ``plots=False`` (the plots fetch a font) and
``amp=False`` (the AMP check fetches a model).
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any, Dict, Union

PathLike = Union[str, Path]

#: The model yamls this module builds from (Ultralytics names).
ARCHS = ("yolo11n-obb", "yolov8n-obb")

_ENV = {"YOLO_OFFLINE": "1", "YOLO_AUTOINSTALL": "false", "YOLO_VERBOSE": "false"}
_SETTINGS_OFF = ("sync", "clearml", "comet", "dvc", "mlflow", "raytune", "tensorboard", "wandb",
                 "vscode_msg", "openvino_msg")


def offline(config_dir: PathLike) -> Any:
    """Sets Ultralytics up to run with no network (see the module docstring)
    and returns the ``ultralytics`` module. Raises RuntimeError when it was
    imported before without these settings (they are read at import time)."""
    import sys

    config_dir = Path(config_dir)
    config_dir.mkdir(parents=True, exist_ok=True)
    if "ultralytics" in sys.modules:
        if any(os.environ.get(k) != v for k, v in _ENV.items()):
            raise RuntimeError("ultralytics was imported before bevstruct.train.ultralytics_peer.offline(): "
                               "its offline settings are read at import time; call offline() first")
    else:
        os.environ.update(_ENV)
        os.environ["YOLO_CONFIG_DIR"] = str(config_dir)
    try:
        import ultralytics
        from ultralytics.utils import SETTINGS
    except ImportError as e:
        raise ImportError("the Ultralytics peer needs the ultralytics package: pip install 'bevstruct[peer]'") from e
    SETTINGS.update({k: False for k in _SETTINGS_OFF if k in SETTINGS})
    SETTINGS.update({"datasets_dir": str(config_dir / "datasets"), "weights_dir": str(config_dir / "weights"),
                     "runs_dir": str(config_dir / "runs")})
    return ultralytics


def model_yaml(arch: str, nc: int, out_dir: PathLike) -> Path:
    """Ultralytics' own model yaml for ``arch`` with ``nc`` classes, written to
    ``out_dir`` (the network is built from it with random weights)."""
    if arch not in ARCHS:
        raise ValueError(f"arch: expected one of {', '.join(ARCHS)}, got {arch!r}")
    if not isinstance(nc, int) or nc < 1:
        raise ValueError(f"nc: expected a positive number of classes, got {nc!r}")
    import yaml
    from ultralytics.nn.tasks import yaml_model_load

    cfg: Dict[str, Any] = dict(yaml_model_load(f"{arch}.yaml"))
    cfg["nc"] = nc
    cfg.pop("yaml_file", None)
    out = Path(out_dir) / f"{arch}-nc{nc}.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return out


def build(arch: str = "yolo11n-obb", nc: int = 2, work_dir: PathLike = "build/ultralytics") -> Any:
    """An untrained Ultralytics OBB model (``ultralytics.YOLO``) of ``arch``
    with ``nc`` classes, offline, its files under ``work_dir``."""
    work_dir = Path(work_dir)
    ul = offline(work_dir / "config")
    return ul.YOLO(str(model_yaml(arch, nc, work_dir)), task="obb")


def export_onnx(model: Any, out: PathLike, imgsz: int, opset: int = 12) -> Path:
    """Exports ``model`` to ONNX at a fixed ``imgsz`` (multiple of 32), fp32,
    unsimplified (onnxslim is not needed), opset ``opset`` (12 loads in
    OpenCV 4.6 DNN), to ``out``."""
    if imgsz < 32 or imgsz % 32:
        raise ValueError(f"imgsz must be a positive multiple of 32, got {imgsz}")
    f = model.export(format="onnx", imgsz=imgsz, opset=opset, simplify=True, dynamic=False, half=False,
                     nms=False, verbose=False)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if Path(f).resolve() != out.resolve():
        shutil.move(str(f), out)
    return out


def runner_config(onnx_path: PathLike, imgsz: int, nc: int = 2, crop_half_extent_m: float = 16.0) -> Any:
    """The ``YoloObbConfig`` that runs an Ultralytics export in bevstruct's
    runner: three input channels, its input size and classes (0 = wall,
    1 = column, as our data labels them)."""
    from bevstruct import _core

    c = _core.YoloObbConfig()
    c.model_path = str(onnx_path)
    c.input_px = int(imgsz)
    c.input_channels = 3
    c.num_classes = int(nc)
    c.crop_half_extent_m = float(crop_half_extent_m)
    return c
