"""YOLO-OBB inference backends side by side, in one run, on one thread each:

- OpenCV DNN through bevstruct's runner (``backend = 'opencv-dnn'``);
- ONNX Runtime through bevstruct's runner (``backend = 'onnxruntime'``: C++
  where the build links it, else the onnxruntime package through the binding);
- a plain ``onnxruntime.InferenceSession`` on the same input, the alternative a
  user would write.

For each model: the median inference time over the repeats, and the whole
detector per frame (preprocess / inference / postprocess medians), on the
bundled test frame pasted into the pipeline's default 2048² BEV at 2 cm/px.
Models: the shipped ones (python/bevstruct/models), any ``--extra`` ONNX file
(an INT8 model, an Ultralytics export: ``name=path[:px[:channels]]``).

    python benchmarks/yolo_backends.py [--repeat 30] [--extra int8=build/int8.onnx:640]

Writes results/yolo_backends.csv (``--out``).
"""
from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy_common as ac  # noqa: E402

ac.limit_threads(1)  # before OpenCV's pool starts: one thread for every backend

from bevstruct import _core, resources  # noqa: E402

FIX = ac.ROOT / "tests" / "fixtures" / "yolo"


def frame():
    """The bundled 5 cm frame, nearest-upsampled to 2 cm and pasted around the
    sensor of a 2048² BEV (the pipeline default; bench_yolo.cpp does the same)."""
    from PIL import Image

    small = np.asarray(Image.open(FIX / "frame_000.png").convert("L"))
    up = np.asarray(Image.fromarray(small).resize((800, 800), Image.NEAREST))
    bev = np.zeros((2048, 2048), np.uint8)
    bev[624:1424, 624:1424] = np.where(up > 0, 255, 0)
    return bev, _core.BevGrid(0.02, 2048, 2048)


def median_ms(fn, repeat: int) -> float:
    fn()  # warm-up
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(t)


def models(extra):
    d = resources.model_path().parent
    out = [("xs@640 (default)", d / "yolo_obb.onnx", 640, 1), ("xs@320", d / "yolo_obb_xs.onnx", 320, 1),
           ("s@320", d / "yolo_obb_s.onnx", 320, 1)]
    for e in extra:
        name, spec = e.split("=", 1)
        parts = spec.split(":")
        out.append((name, Path(parts[0]), int(parts[1]) if len(parts) > 1 else 640,
                    int(parts[2]) if len(parts) > 2 else 1))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--extra", action="append", default=[], metavar="NAME=PATH[:PX[:CHANNELS]]")
    ap.add_argument("--out", type=Path, default=ac.ROOT / "results")
    args = ap.parse_args()
    import onnxruntime as ort

    bev, grid = frame()
    rows = []
    print(f"onnxruntime {ort.__version__}, 1 thread everywhere; {args.repeat} repeats; medians [ms]")
    print(f"{'model':>18} {'backend':>30} {'infer':>8} {'preproc':>8} {'postproc':>8} {'frame':>8}")
    for name, path, px, ch in models(args.extra):
        if not path.is_file():
            print(f"{name:>18}: {path} missing, skipped")
            continue
        res = {}
        for backend in ("opencv-dnn", "onnxruntime"):
            c = _core.YoloObbConfig()
            c.model_path, c.input_px, c.input_channels, c.backend = str(path), px, ch, backend
            if px == 320:
                c.crop_half_extent_m = 8.0
            try:
                det = _core.YoloObbDetector(c)
            except RuntimeError as e:
                print(f"{name:>18} {backend:>30}: cannot run it: {str(e).splitlines()[0][:90]}")
                continue
            x = det.preprocess(bev, grid)
            inf = median_ms(lambda: det.infer(x), args.repeat)
            stages = []
            for _ in range(args.repeat):
                det.run(image=bev, grid=grid)
                stages.append(det.last_timing())
            med = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
            total = sum(med.values())
            res[backend] = inf
            rows.append({"model": name, "backend": det.backend, "inference_ms": inf, **med, "frame_ms": total})
            print(f"{name:>18} {det.backend:>30} {inf:8.2f} {med['preprocess_ms']:8.2f} "
                  f"{med['postprocess_ms']:8.2f} {total:8.2f}")
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = 1, 1
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        inp = sess.get_inputs()[0].name
        blob = np.zeros((1, ch, px, px), np.float32)
        raw = median_ms(lambda: sess.run(None, {inp: blob}), args.repeat)
        rows.append({"model": name, "backend": "plain onnxruntime session", "inference_ms": raw})
        line = f"{name:>18} {'plain onnxruntime session':>30} {raw:8.2f}"
        if "opencv-dnn" in res and "onnxruntime" in res:
            line += (f"   ratio opencv-dnn / runner's onnxruntime {res['opencv-dnn'] / res['onnxruntime']:.2f}x,"
                     f" runner's onnxruntime / plain session {res['onnxruntime'] / raw:.2f}x")
        print(line)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "yolo_backends.csv", "w", newline="") as f:
        keys = sorted({k for r in rows for k in r}, key=lambda k: (k != "model", k != "backend", k))
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print(f"-> {args.out / 'yolo_backends.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
