"""Flatten + rasterise a 128×2048 range image: bevstruct (C++) vs NumPy, same run.

Usage: python benchmarks/bench_flatten.py   (single thread; prints medians and the ratio)
"""
import math
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import bevstruct as bs  # noqa: E402

ROWS, COLS, RES, SIDE = 128, 2048, 0.02, 1536


def make_range(lut_dirs: np.ndarray) -> np.ndarray:
    rng = np.random.default_rng(42)
    d = lut_dirs
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, 12.0, 8.0) / np.abs(d[:, 0])
        ty = 6.0 / np.abs(d[:, 1])
    t = np.minimum(tx, ty)
    t = np.where(d[:, 2] * t < -0.7, -0.7 / d[:, 2], t)
    t = np.where(d[:, 2] * t > 1.8, 1.8 / d[:, 2], t)
    return (t + rng.normal(0, 0.02, t.shape)).astype(np.float32).reshape(ROWS, COLS)


def numpy_dirs(model: "bs.SensorModel") -> np.ndarray:
    alt = np.asarray(model.altitude_rad)[:, None]
    th = 2 * math.pi * (1 - np.arange(COLS) / COLS)[None, :] + np.asarray(model.azimuth_offset_rad)[:, None]
    d = np.stack([np.cos(th) * np.cos(alt), np.sin(th) * np.cos(alt), np.broadcast_to(np.sin(alt), th.shape)], -1)
    return d.reshape(-1, 3).astype(np.float32)


def numpy_pipeline(rng_img, dirs, zmin=-0.3, zmax=1.2, rmin=0.3, rmax=60.0):
    r = rng_img.reshape(-1)
    p = dirs * r[:, None]
    rr = p[:, 0] ** 2 + p[:, 1] ** 2
    keep = (r > 0) & (p[:, 2] >= zmin) & (p[:, 2] <= zmax) & (rr >= rmin**2) & (rr <= rmax**2)
    xy = p[keep, :2]
    img = np.zeros((SIDE, SIDE), np.uint8)
    u = np.floor(SIDE // 2 + 0.5 - xy[:, 1] / RES).astype(np.int64)
    v = np.floor(SIDE // 2 + 0.5 - xy[:, 0] / RES).astype(np.int64)
    ok = (u >= 0) & (v >= 0) & (u < SIDE) & (v < SIDE)
    img[v[ok], u[ok]] = 255
    return img


def timeit(fn, reps=50, warmup=5):
    for _ in range(warmup):
        fn()
    ms = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ms.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(ms), statistics.mean(ms), statistics.stdev(ms)


def main():
    model = bs.SensorModel.uniform(ROWS, COLS, math.radians(-22.5), math.radians(22.5))
    lut = bs.BeamLut(model)
    dirs = numpy_dirs(model)
    rng_img = make_range(dirs)
    fl = bs.Flattener()
    cfg = bs.RasterizeConfig()
    cfg.grid = bs.BevGrid(RES, SIDE, SIDE)
    rast = bs.Rasterizer(cfg)

    def ours_flatten():
        return fl.flatten_range_image(lut, rng_img)

    pts = ours_flatten()

    def ours_both():
        return rast.rasterize(fl.flatten_range_image(lut, rng_img))

    img_ours = ours_both()
    img_np = numpy_pipeline(rng_img, dirs)
    agree = np.mean(img_ours == img_np)
    print(f"128x2048 range image: {rng_img.size} returns, {len(pts)} points in the band; pixel agreement {agree:.6f}")
    res = {
        "bevstruct flatten (via Python)": timeit(ours_flatten),
        "bevstruct rasterize (via Python)": timeit(lambda: rast.rasterize(pts)),
        "bevstruct flatten+rasterize (via Python)": timeit(ours_both),
        "numpy flatten+rasterize": timeit(lambda: numpy_pipeline(rng_img, dirs)),
    }
    for k, (med, mean, sd) in res.items():
        print(f"{k:44s} median {med:8.3f} ms  mean {mean:8.3f} ± {sd:6.3f}")
    ratio = res["numpy flatten+rasterize"][0] / res["bevstruct flatten+rasterize (via Python)"][0]
    print(f"ratio numpy / bevstruct (median): {ratio:.1f}x")


if __name__ == "__main__":
    main()
