"""`bevstruct bench`: per-stage timings on real frames or a synthetic room.

It times ``Pipeline.process`` per frame and reports the per-stage timings of
its FrameResult; it also times the flatten and rasterise stages through the
bindings next to the NumPy code a user would write instead, and prints the
ratio. Warm-up first; median and mean ± std over
frames × repeats.
"""
from __future__ import annotations

import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import _core
from .runner import make_pipeline, pose_arg, timings_of


def synthetic_room(n_per_wall: int = 20000, seed: int = 0) -> np.ndarray:
    """(N, 3) float32: a 10 x 6 m room with walls from z = -0.8 to 2.0 m, a
    floor and a ceiling, sensor at the origin, 1 cm noise."""
    rng = np.random.default_rng(seed)
    pts = []
    for (x0, y0), (x1, y1) in (((-4, -3), (6, -3)), ((6, -3), (6, 3)), ((6, 3), (-4, 3)), ((-4, 3), (-4, -3))):
        t = rng.uniform(0, 1, n_per_wall)
        z = rng.uniform(-0.8, 2.0, n_per_wall)
        pts.append(np.stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0), z], 1))
    for z_plane in (-0.8, 2.0):
        xy = rng.uniform([-4, -3], [6, 3], size=(2 * n_per_wall, 2))
        pts.append(np.column_stack([xy, np.full(len(xy), z_plane)]))
    p = np.concatenate(pts)
    return (p + rng.normal(0, 0.01, p.shape)).astype(np.float32)


def numpy_flatten_rasterize(points: np.ndarray, z_min: float, z_max: float, res: float, w: int, h: int,
                            cu: float, cv: float) -> np.ndarray:
    """The NumPy baseline: band mask, BevGrid's u = cu − y/res, v = cv − x/res, scatter."""
    p = points[(points[:, 2] >= z_min) & (points[:, 2] <= z_max)]
    u = np.rint(cu - p[:, 1] / res).astype(np.int64)
    v = np.rint(cv - p[:, 0] / res).astype(np.int64)
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    img = np.zeros((h, w), np.uint8)
    img[v[ok], u[ok]] = 255
    return img


def _stats(name: str, ms: List[float], note: str = "") -> Dict[str, Any]:
    a = np.asarray(ms, dtype=float)
    return {"stage": name, "median_ms": float(np.median(a)), "mean_ms": float(a.mean()), "std_ms": float(a.std()),
            "samples": int(len(a)), "note": note}


def bench(input: Optional[str] = None, frames: int = 5, repeat: int = 5, cfg: Any = None,
          loader: Optional[str] = None) -> List[Dict[str, Any]]:
    from .config import default_config

    cfg = cfg if cfg is not None else default_config()
    clouds: List[Tuple[np.ndarray, Optional[np.ndarray]]]
    if input is None:
        clouds = [(synthetic_room(seed=i), None) for i in range(max(1, frames))]
    else:
        from .datasets import open_dataset

        ds = open_dataset(input, loader=loader)
        idx = np.linspace(0, len(ds) - 1, min(frames, len(ds))).round().astype(int)
        clouds = [(ds[int(i)].points, ds[int(i)].pose) for i in idx]
    rows: List[Dict[str, Any]] = []
    fcfg = cfg.flatten.to_core()
    fcfg.reach_top_filter = False  # the same steps as the NumPy alternative
    fl = _core.Flattener(fcfg)
    ras = _core.Rasterizer(cfg.bev.to_core())
    g = cfg.bev.grid
    t_fl, t_ras, t_np = [], [], []
    three_d = [c for c, _ in clouds if c.shape[1] == 3]
    for c in three_d[:1]:  # warm-up
        ras.rasterize(fl.flatten_points(c))
    for _ in range(repeat):
        for c in three_d:
            t0 = time.perf_counter()
            pts = fl.flatten_points(c)
            t1 = time.perf_counter()
            ras.rasterize(pts)
            t2 = time.perf_counter()
            numpy_flatten_rasterize(c, cfg.flatten.z_min_m, cfg.flatten.z_max_m, g.resolution_m_per_px, g.width_px,
                                    g.height_px, g.sensor_col_px, g.sensor_row_px)
            t3 = time.perf_counter()
            t_fl.append((t1 - t0) * 1e3)
            t_ras.append((t2 - t1) * 1e3)
            t_np.append((t3 - t2) * 1e3)
    if t_fl:
        cpp = np.median(np.add(t_fl, t_ras))
        rows.append(_stats("flatten (C++)", t_fl))
        rows.append(_stats("rasterize (C++)", t_ras))
        rows.append(_stats("flatten+rasterize NumPy", t_np,
                           f"NumPy / C++ time = {np.median(t_np) / cpp:.2f}; the C++ figure includes copying the "
                           "image out to numpy, which the pipeline does not do"))
    per_stage: Dict[str, List[float]] = {}
    total: List[float] = []
    for r in range(repeat + 1):
        pipe = make_pipeline(cfg)
        for c, pose in clouds:
            t0 = time.perf_counter()
            res = pipe.process(c, pose_arg(c, pose))
            dt = (time.perf_counter() - t0) * 1e3
            if r == 0:
                continue  # warm-up pass
            total.append(dt)
            for k, v in timings_of(res).items():
                per_stage.setdefault(k, []).append(v)
    for k, samples in per_stage.items():
        rows.append(_stats(f"pipeline.{k}", samples))
    rows.append(_stats("pipeline.process (Python call)", total))
    return rows
