"""Static INT8 quantization of a YOLO-OBB model with ONNX Runtime
(``onnxruntime.quantization.quantize_static``, QDQ format, per-channel weights),
calibrated on training frames: images of the simulator's YOLO generator
(:func:`bevstruct.yolo_data.write_yolo_dataset`, train split) at the model's
input size and crop. The result runs on the ONNX Runtime backend only.

    python -m bevstruct.train.quantize --model python/bevstruct/models/yolo_obb.onnx \\
        --out build/yolo_obb_int8.onnx [--images 96] [--seed 7] [--work build/quantize]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Iterator, List, Optional, Sequence

import numpy as np


def calibration_images(work_dir: Path, n: int, input_px: int, crop_half_extent_m: float, seed: int) -> List[Path]:
    """``n`` training images of the YOLO generator at ``input_px`` over
    ±``crop_half_extent_m`` (written once under ``work_dir``)."""
    from bevstruct.yolo_data import write_yolo_dataset

    root = work_dir / f"calib_{input_px}px_{crop_half_extent_m:g}m_seed{seed}_{n}"
    images = sorted((root / "images" / "train").glob("*.png"))
    if len(images) < n:
        write_yolo_dataset(root, n_train=n, n_val=0, seed=seed, progress=False, image_size_px=input_px,
                           crop_half_extents_m=(crop_half_extent_m,))
        images = sorted((root / "images" / "train").glob("*.png"))
    if len(images) < n:
        raise RuntimeError(f"the generator wrote {len(images)} calibration images under {root}, expected {n}")
    return images[:n]


class _Reader:
    """onnxruntime.quantization.CalibrationDataReader over image files."""

    def __init__(self, images: Sequence[Path], input_name: str, channels: int) -> None:
        self._it: Iterator[Path] = iter(images)
        self._name = input_name
        self._channels = channels

    def get_next(self) -> Optional[dict]:
        from PIL import Image

        p = next(self._it, None)
        if p is None:
            return None
        x = np.asarray(Image.open(p).convert("L"), np.float32) / 255.0
        return {self._name: np.repeat(x[None, None], self._channels, axis=1)}


def quantize(model: Path, out: Path, images: Sequence[Path]) -> Path:
    """Writes the INT8 (QDQ) model of ``model`` to ``out``, calibrated on ``images``."""
    import onnx
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    if not images:
        raise ValueError("quantize: no calibration images")
    m = onnx.load(str(model))
    inp = m.graph.input[0]
    channels = inp.type.tensor_type.shape.dim[1].dim_value
    out.parent.mkdir(parents=True, exist_ok=True)
    pre = out.with_suffix(".pre.onnx")
    src = model
    opset = max((o.version for o in m.opset_import if o.domain in ("", "ai.onnx")), default=0)
    if opset < 13:  # per-channel DequantizeLinear (its axis attribute) needs opset 13
        from onnx import version_converter

        src = out.with_suffix(".opset13.onnx")
        onnx.save(version_converter.convert_version(m, 13), str(src))
    quant_pre_process(str(src), str(pre))
    if src != model:
        src.unlink(missing_ok=True)
    quantize_static(str(pre), str(out), _Reader(images, inp.name, channels), quant_format=QuantFormat.QDQ,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8, per_channel=True,
                    calibrate_method=CalibrationMethod.MinMax, op_types_to_quantize=["Conv"])
    pre.unlink(missing_ok=True)
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--images", type=int, default=96, help="calibration images")
    ap.add_argument("--seed", type=int, default=7, help="generator seed (7: the shipped model's training data)")
    ap.add_argument("--crop-half-extent-m", type=float, default=16.0, help="the runner's crop (default model: 16)")
    ap.add_argument("--work", type=Path, default=Path("build/quantize"))
    a = ap.parse_args(argv)
    import onnx

    if not a.model.is_file():
        ap.error(f"--model {a.model}: no such file")
    px = onnx.load(str(a.model)).graph.input[0].type.tensor_type.shape.dim[2].dim_value
    imgs = calibration_images(a.work, a.images, px, a.crop_half_extent_m, a.seed)
    print(f"calibrating on {len(imgs)} training images ({px} px, ±{a.crop_half_extent_m:g} m) -> {a.out}")
    quantize(a.model, a.out, imgs)
    print(f"INT8 model -> {a.out} ({a.out.stat().st_size / 1e6:.2f} MB; fp32 {a.model.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
