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


def train(data_yaml: PathLike, work_dir: PathLike, arch: str = "yolo11n-obb", hours: float = 0.62,
          imgsz: int = 320, batch: int = 16, threads: int = 1, seed: int = 0) -> Path:
    """Trains the peer from scratch on ``data_yaml`` (the YOLO generator's
    Ultralytics-layout dataset, :func:`bevstruct.yolo_data.write_yolo_dataset`)
    for a wall-clock budget of ``hours`` on ``threads`` CPU threads, offline.
    Checkpoints go to ``work_dir/runs/<arch>/weights`` (last.pt, best.pt); a
    rerun with the same ``work_dir`` resumes from last.pt. Returns best.pt
    (last.pt when no validation ran). The grey BEV carries no hue or
    saturation, so those augmentations are off; the rest are Ultralytics'
    defaults."""
    import torch

    if hours <= 0:
        raise ValueError(f"hours must be > 0, got {hours}")
    if not Path(data_yaml).is_file():
        raise FileNotFoundError(f"data_yaml: {data_yaml} does not exist (bevstruct dataset --out DIR writes one)")
    work_dir = Path(work_dir).resolve()
    torch.set_num_threads(int(threads))
    ul = offline(work_dir / "config")
    weights = work_dir / "runs" / arch / "weights"
    common = dict(device="cpu", workers=0, plots=False, amp=False, verbose=False)
    if (weights / "last.pt").is_file():
        ul.YOLO(str(weights / "last.pt")).train(resume=True, **common)
    else:
        model = ul.YOLO(str(model_yaml(arch, 2, work_dir)), task="obb")
        model.train(data=str(Path(data_yaml).resolve()), epochs=1000, time=float(hours), imgsz=int(imgsz),
                    batch=int(batch), seed=int(seed), deterministic=True, pretrained=False,
                    project=str(work_dir / "runs"), name=arch, exist_ok=True, hsv_h=0.0, hsv_s=0.0,
                    flipud=0.5, **common)
    best = weights / "best.pt"
    return best if best.is_file() else weights / "last.pt"


def load(weights: PathLike, config_dir: PathLike) -> Any:
    """A trained peer (``ultralytics.YOLO``) from its checkpoint, offline."""
    ul = offline(config_dir)
    return ul.YOLO(str(weights), task="obb")


def main(argv: Any = None) -> int:
    """``python -m bevstruct.train.ultralytics_peer train|export ...``"""
    import argparse

    ap = argparse.ArgumentParser(description="the Ultralytics OBB peer, offline")
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train from Ultralytics' yaml on a bevstruct YOLO dataset (resumes)")
    t.add_argument("--data", required=True, help="data.yaml of bevstruct.yolo_data.write_yolo_dataset")
    t.add_argument("--work", default="build/ultralytics")
    t.add_argument("--arch", default="yolo11n-obb", choices=ARCHS)
    t.add_argument("--hours", type=float, default=0.62, help="wall-clock budget (ours trained in 0.62 h)")
    t.add_argument("--imgsz", type=int, default=320)
    t.add_argument("--batch", type=int, default=16)
    t.add_argument("--threads", type=int, default=1)
    e = sub.add_parser("export", help="export a checkpoint to ONNX for bevstruct's runner")
    e.add_argument("--weights", required=True)
    e.add_argument("--onnx", required=True)
    e.add_argument("--imgsz", type=int, default=640)
    e.add_argument("--work", default="build/ultralytics")
    a = ap.parse_args(argv)
    if a.cmd == "train":
        print(train(a.data, a.work, a.arch, a.hours, a.imgsz, a.batch, a.threads))
    else:
        print(export_onnx(load(a.weights, Path(a.work) / "config"), a.onnx, a.imgsz))
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
