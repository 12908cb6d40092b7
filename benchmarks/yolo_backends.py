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
        runs = {}  # backend label -> (infer fn, run fn or None)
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
            runs[det.backend] = (lambda d=det, x=x: d.infer(x), det)
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = 1, 1
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        feed = {sess.get_inputs()[0].name: np.zeros((1, ch, px, px), np.float32)}
        if runs:  # the runner's own input, as a plain session gets it from a user
            feed = {k: np.repeat(next(iter(runs.values()))[1].preprocess(bev, grid)[None, None], ch, axis=1)
                    for k in feed}
        runs["plain onnxruntime session"] = (lambda s=sess, f=feed: s.run(None, f), None)
        # Round-robin over the backends, so that a slow spell of the machine hits all of them.
        inf = {k: [] for k in runs}
        stages = {k: [] for k in runs if runs[k][1] is not None}
        for fn, _ in runs.values():
            fn()  # warm-up
        for _ in range(args.repeat):
            for k, (fn, det) in runs.items():
                t0 = time.perf_counter()
                fn()
                inf[k].append((time.perf_counter() - t0) * 1e3)
                if det is not None:
                    det.run(image=bev, grid=grid)
                    stages[k].append(det.last_timing())
        med_inf = {k: statistics.median(v) for k, v in inf.items()}
        for k in runs:
            row = {"model": name, "backend": k, "inference_ms": med_inf[k]}
            line = f"{name:>18} {k:>30} {med_inf[k]:8.2f}"
            if k in stages:
                med = {s: statistics.median(t[s] for t in stages[k]) for s in stages[k][0]}
                row.update(med, frame_ms=sum(med.values()))
                line += f" {med['preprocess_ms']:8.2f} {med['postprocess_ms']:8.2f} {sum(med.values()):8.2f}"
            rows.append(row)
            print(line)
        ort_k = next((k for k in runs if k.startswith("onnxruntime")), None)
        if "opencv-dnn" in runs and ort_k:
            print(f"{'':>18} ratio opencv-dnn / {ort_k}: {med_inf['opencv-dnn'] / med_inf[ort_k]:.2f}x; "
                  f"{ort_k} / plain session: {med_inf[ort_k] / med_inf['plain onnxruntime session']:.2f}x")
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
