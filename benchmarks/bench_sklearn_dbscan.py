#!/usr/bin/env python3
"""Our segment DBSCAN / local fusion vs scikit-learn's DBSCAN(metric='precomputed').

Same normalised metric D = max(dd/tau_d, dtheta/tau_theta, do/tau_o), eps = 1,
min_samples = 1 (the local-fusion defaults), on LSD-like fragments of real
walls and on uniform clutter, 100 / 1,000 / 10,000 segments, one thread.
scikit-learn's time counts building its (N, N) matrix (vectorised NumPy,
bevstruct.cluster.segment_distance_matrix_numpy, the fastest pure-Python way)
plus fit(); the fit alone and the fit on a matrix built by our C++
SegmentMetric.pairwise are printed too. Labels are checked to be identical.

    PYTHONPATH=<dir with bevstruct> .venv/bin/python benchmarks/bench_sklearn_dbscan.py [--quick]

Target: >= 100x faster than scikit-learn.
"""
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # one thread, as the C++ benchmark

import math  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from sklearn.cluster import DBSCAN  # noqa: E402

import bevstruct as bs  # noqa: E402
from bevstruct import cluster  # noqa: E402


def fragments_of_walls(n, rng):
    """Rooms of 4.5 m on a raster (8 per row), 0.08 m wall bands seen as two faces, a 0.9 m door per wall,
    faces cut into 0.1-0.9 m fragments with 0-0.08 m gaps, 1 cm noise, 0.7 deg tilt; 10 % short clutter
    (the same recipe as bench_local_fusion.cpp)."""
    out = []
    n_walls = n - n // 10
    room = 4.5

    def add_face(a, b):
        t = (b - a) / np.linalg.norm(b - a)
        nn = np.array([-t[1], t[0]])
        L = np.linalg.norm(b - a)
        s = 0.0
        while s < L and len(out) < n_walls:
            ln = min(0.1 + 0.8 * rng.random(), L - s)
            if ln > 0.02:
                tilt = math.radians(0.7) * rng.standard_normal()
                tt = np.array([math.cos(tilt) * t[0] - math.sin(tilt) * t[1], math.sin(tilt) * t[0] + math.cos(tilt) * t[1]])
                c = a + (s + 0.5 * ln) * t + 0.01 * rng.standard_normal() * nn
                out.append(np.concatenate([c - 0.5 * ln * tt, c + 0.5 * ln * tt]))
            s += ln + 0.08 * rng.random()

    def add_wall(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        t = (b - a) / np.linalg.norm(b - a)
        nn = np.array([-t[1], t[0]])
        L = np.linalg.norm(b - a)
        door = 0.3 + (L - 1.5) * rng.random()
        for off in (-0.04, 0.04):
            add_face(a + off * nn, a + door * t + off * nn)
            add_face(a + (door + 0.9) * t + off * nn, b + off * nn)

    k = 0
    while len(out) < n_walls:
        x0, y0 = (k % 8) * room, (k // 8) * room
        add_wall((x0, y0), (x0 + room, y0))
        add_wall((x0, y0), (x0, y0 + room))
        k += 1
    extent = max(room, math.sqrt(n / 40.0) * room)
    while len(out) < n:
        x, y, a, ln = extent * rng.random(), extent * rng.random(), math.pi * rng.random(), 0.1 + 0.3 * rng.random()
        out.append(np.array([x, y, x + ln * math.cos(a), y + ln * math.sin(a)]))
    return np.array(out)


def uniform_clutter(n, rng):
    """Random positions in 40 m x 40 m, random orientation, lengths 0.1-1.0 m."""
    c = rng.uniform(-20, 20, size=(n, 2))
    a = rng.uniform(0, math.pi, size=n)
    ln = rng.uniform(0.1, 1.0, size=n)
    return np.hstack([c, c + ln[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)])


def timed(fn, reps, warmup=1):
    for _ in range(warmup):
        out = fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(ts), out


def main():
    quick = "--quick" in sys.argv
    cfg = bs.LocalFusionConfig()
    cfg.min_length_m = 0.0  # cluster every segment, as sklearn does
    metric = cfg.metric()
    lf = bs.LocalFusion(cfg)
    print("bench_sklearn_dbscan: one thread; eps = 1 on D, min_samples = 1; times are medians [ms]")
    print(f"{'scene':8} {'n':>6} | {'ours dbscan':>11} {'ours fusion':>11} | {'np matrix':>10} {'sk fit':>9} "
          f"{'sk total':>10} | {'C++ matrix':>10} | {'total/dbscan':>12} {'total/fusion':>12} {'fit/dbscan':>10} | same")
    for scene, gen in (("walls", fragments_of_walls), ("clutter", uniform_clutter)):
        for n in (100, 1000, 10000):
            if quick and n == 10000:
                continue
            segs = gen(n, np.random.default_rng(1))
            reps_fast = 30 if n <= 1000 else 10
            reps_slow = 5 if n <= 1000 else 1
            t_ours, ours = timed(lambda: bs.dbscan(segs, metric="segment", min_samples=1), reps_fast)
            t_lf, _ = timed(lambda: lf.run(segs), reps_fast)
            t_mat, D = timed(lambda: cluster.segment_distance_matrix_numpy(segs, cfg.tau_d_m, cfg.tau_theta_rad, cfg.tau_o_m),
                             reps_slow, warmup=0 if n >= 10000 else 1)
            t_fit, sk = timed(lambda: DBSCAN(eps=1.0, min_samples=1, metric="precomputed").fit(D), reps_slow,
                              warmup=0 if n >= 10000 else 1)
            t_cmat, Dc = timed(lambda: metric.pairwise(segs), reps_slow, warmup=0 if n >= 10000 else 1)
            del Dc
            same = bool(np.array_equal(sk.labels_, ours.labels))
            total = t_mat + t_fit
            print(f"{scene:8} {n:>6} | {t_ours:>11.3f} {t_lf:>11.3f} | {t_mat:>10.1f} {t_fit:>9.1f} {total:>10.1f} | "
                  f"{t_cmat:>10.1f} | {total / t_ours:>11.0f}x {total / t_lf:>11.0f}x {t_fit / t_ours:>9.0f}x | {same}")
            del D, sk
    print("target: sklearn total / ours >= 100x")


if __name__ == "__main__":
    main()
