"""A Python YOLO-OBB training-data generator, independent of the C++ simulator of bevstruct.yolo_data.

Scenes are extruded 2D prisms around a sensor at the origin (sensor frame,
metres, REP-103: x forward, y left). A 2D multi-ring LiDAR is ray-cast
against them (the flattened z band of a 3D LiDAR: several rings return the
same wall at independent noise), the points go through the C++
``bevstruct.Rasterizer`` at the pipeline's BEV resolution, and the BEV image is
cropped and area-resized to the model input exactly as the C++ runner does
(:func:`crop_transform`, :func:`preprocess_bev`).

What the data covers (the paper's weak spot was thin walls):
  - thin sharp partitions (2-6 cm) and thick noisy bands (up to 0.45 m of
    spread: shelving, accumulated frames, rough surfaces);
  - clutter boxes, pedestrians, speckle, beam dropout;
  - glass walls: sparse returns, pass-through, and specular reflections that
    put phantom structure behind the glass. Glass and its phantoms are
    background (unlabelled);
  - partial walls (door gaps, occlusion by columns and clutter), any rotation,
    a non-Manhattan wall now and then;
  - rooms, corridors, garages with column grids, cluttered labs.

Labels are generated from the ground truth: a wall's box is its *visible*
band (the extent the rays actually hit, split at gaps) with the short side its
thickness in the image, floored at :data:`MIN_BOX_PX` input pixels; a column's
box is its footprint. Format: ``class x1 y1 x2 y2 x3 y3 x4 y4`` normalised to
the input image (class 0 wall, 1 column), Ultralytics folder layout.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

GENERATOR_VERSION = "yolo-synth-1.0"
#: Smallest short side of a label box [input px] (a 1-px line blurs over ~2 px).
MIN_BOX_PX = 2.0

K_WALL, K_COLUMN, K_CLUTTER, K_GLASS = 0, 1, 2, 3


# ---------------------------------------------------------------------------
# Preprocessing: the exact transform the C++ runner uses (yolo_obb.hpp).
# ---------------------------------------------------------------------------
def crop_transform(res_m_per_px: float, sensor_col_px: float, sensor_row_px: float, input_px: int,
                   crop_half_extent_m: float) -> Tuple[int, int, int, float]:
    """BEV → model-input crop: returns (x0, y0, side_px, scale).

    side_px = max(1, round(2·E/res)); x0 = round(cu + 0.5 − side/2) (pixel-edge
    coordinates, pixel k spans [k, k+1)); scale = side/N BEV px per input px.
    An input edge coordinate q maps to BEV centre-convention u = x0 + q·scale − 0.5.
    """
    side = max(1, int(round(2.0 * crop_half_extent_m / res_m_per_px)))
    x0 = int(math.floor(sensor_col_px + 0.5 - side / 2.0 + 0.5))
    y0 = int(math.floor(sensor_row_px + 0.5 - side / 2.0 + 0.5))
    return x0, y0, side, side / float(input_px)


def _area_weights(side: int, n: int) -> np.ndarray:
    """(n, side) INTER_AREA weights: overlap of BEV pixel [k, k+1) with input
    pixel [i·s, (i+1)·s), divided by s (rows sum to 1)."""
    s = side / float(n)
    lo = np.arange(n)[:, None] * s
    hi = lo + s
    k = np.arange(side)[None, :]
    w = np.clip(np.minimum(hi, k + 1) - np.maximum(lo, k), 0.0, None)
    return (w / s).astype(np.float64)


def preprocess_bev(bev: np.ndarray, res_m_per_px: float, sensor_col_px: float, sensor_row_px: float,
                   input_px: int, crop_half_extent_m: float) -> np.ndarray:
    """uint8 BEV (H, W) → float32 (input_px, input_px) in [0, 1]: zero-padded
    square crop around the sensor, area resize (cv::INTER_AREA on float)."""
    x0, y0, side, _ = crop_transform(res_m_per_px, sensor_col_px, sensor_row_px, input_px, crop_half_extent_m)
    h, w = bev.shape
    crop = np.zeros((side, side), np.float32)
    xa, ya, xb, yb = max(x0, 0), max(y0, 0), min(x0 + side, w), min(y0 + side, h)
    if xb > xa and yb > ya:
        crop[ya - y0:yb - y0, xa - x0:xb - x0] = bev[ya:yb, xa:xb].astype(np.float32) / 255.0
    if side == input_px:
        return crop
    wgt = _area_weights(side, input_px)
    return (wgt @ crop.astype(np.float64) @ wgt.T).astype(np.float32)


# ---------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------
@dataclass
class Scene:
    """Segments of all prisms: seg (S, 4) [x1 y1 x2 y2] m, kind (S,), group (S,)
    (label group: wall face id or column id, −1 = unlabelled), band (S,) extra
    spread [m] of the returns of each segment."""
    seg: List[Tuple[float, float, float, float]] = field(default_factory=list)
    kind: List[int] = field(default_factory=list)
    group: List[int] = field(default_factory=list)
    band: List[float] = field(default_factory=list)
    columns: Dict[int, Tuple[float, float, float, float, float]] = field(default_factory=dict)  # id → cx cy w h ang
    walls: Dict[int, Tuple[float, float, float]] = field(default_factory=dict)  # face id → (thickness, band, sigma)
    next_id: int = 0

    def _id(self) -> int:
        self.next_id += 1
        return self.next_id - 1

    def add_poly(self, pts: np.ndarray, kind: int, group: int = -1, band: float = 0.0) -> None:
        for i in range(len(pts)):
            a, b = pts[i], pts[(i + 1) % len(pts)]
            self.seg.append((a[0], a[1], b[0], b[1]))
            self.kind.append(kind)
            self.group.append(group)
            self.band.append(band)

    def add_wall(self, p1, p2, thickness: float, band: float, glass: bool = False) -> None:
        """A wall of `thickness` [m] centred on p1→p2, extended by t/2 at both
        ends (closes corners). Its two long faces are label groups."""
        p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
        d = p2 - p1
        L = float(np.hypot(*d))
        if L < 1e-6:
            return
        t = d / L
        n = np.array([-t[1], t[0]])
        a, b = p1 - t * thickness / 2, p2 + t * thickness / 2
        h = n * thickness / 2
        c = [a + h, b + h, b - h, a - h]
        kind = K_GLASS if glass else K_WALL
        for (u, v) in ((c[0], c[1]), (c[2], c[3])):
            g = -1 if glass else self._id()
            if g >= 0:
                self.walls[g] = (thickness, band, 0.0)
            self.seg.append((u[0], u[1], v[0], v[1]))
            self.kind.append(kind)
            self.group.append(g)
            self.band.append(band)
        for (u, v) in ((c[1], c[2]), (c[3], c[0])):  # end caps: short, unlabelled
            self.seg.append((u[0], u[1], v[0], v[1]))
            self.kind.append(kind if glass else K_CLUTTER)
            self.group.append(-1)
            self.band.append(band)

    def add_column(self, c, r: float, square: bool, ang: float) -> None:
        g = self._id()
        if square:
            ca, sa = math.cos(ang), math.sin(ang)
            loc = np.array([[-r, -r], [r, -r], [r, r], [-r, r]])
            pts = np.asarray(c) + loc @ np.array([[ca, sa], [-sa, ca]])
            self.columns[g] = (c[0], c[1], 2 * r, 2 * r, ang)
        else:
            k = 16
            phi = np.arange(k) * 2 * math.pi / k
            pts = np.asarray(c) + r * np.stack([np.cos(phi), np.sin(phi)], 1)
            self.columns[g] = (c[0], c[1], 2 * r, 2 * r, 0.0)
        self.add_poly(pts, K_COLUMN, g)

    def add_box(self, c, sx: float, sy: float, ang: float) -> None:
        ca, sa = math.cos(ang), math.sin(ang)
        loc = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2
        self.add_poly(np.asarray(c) + loc @ np.array([[ca, sa], [-sa, ca]]), K_CLUTTER)

    def arrays(self):
        return (np.asarray(self.seg, np.float64).reshape(-1, 4), np.asarray(self.kind, np.int32),
                np.asarray(self.group, np.int32), np.asarray(self.band, np.float64))


def _rot(ang: float) -> np.ndarray:
    c, s = math.cos(ang), math.sin(ang)
    return np.array([[c, -s], [s, c]])


def _wall_thickness(rng: np.random.Generator) -> Tuple[float, float]:
    """(thickness, band spread) [m]: thin sharp, medium, or thick noisy band."""
    r = rng.random()
    if r < 0.35:
        return rng.uniform(0.02, 0.06), rng.uniform(0.0, 0.01)          # thin partition, sharp
    if r < 0.75:
        return rng.uniform(0.08, 0.25), rng.uniform(0.0, 0.06)          # ordinary wall
    return rng.uniform(0.15, 0.35), rng.uniform(0.08, 0.45)             # thick noisy band


def _room_walls(sc: Scene, rng, corners: np.ndarray, glass_prob: float, door_prob: float) -> None:
    """Walls along a closed polygon, with door gaps and an optional glass side."""
    glass_side = int(rng.integers(len(corners))) if rng.random() < glass_prob else -1
    for i in range(len(corners)):
        a, b = corners[i], corners[(i + 1) % len(corners)]
        t, band = _wall_thickness(rng)
        L = float(np.hypot(*(b - a)))
        if i == glass_side:
            sc.add_wall(a, b, 0.02, 0.0, glass=True)
            continue
        if L > 2.5 and rng.random() < door_prob:
            w = rng.uniform(0.8, min(2.0, L - 1.0))
            s0 = rng.uniform(0.4, L - w - 0.4)
            d = (b - a) / L
            sc.add_wall(a, a + d * s0, t, band)
            sc.add_wall(a + d * (s0 + w), b, t, band)
        else:
            sc.add_wall(a, b, t, band)


def _rect(cx, cy, w, h, ang) -> np.ndarray:
    loc = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    return np.array([cx, cy]) + loc @ _rot(ang).T


def _free(p, scene_pts, min_d) -> bool:
    return all(np.hypot(p[0] - q[0], p[1] - q[1]) >= min_d for q in scene_pts)


def make_scene(rng: np.random.Generator) -> Scene:
    """One random scene around the sensor at the origin."""
    sc = Scene()
    kind = rng.choice(["room", "corridor", "garage", "lab"], p=[0.4, 0.25, 0.15, 0.2])
    ang = rng.uniform(-math.pi, math.pi)
    R = _rot(ang)
    if kind == "corridor":
        W, H = rng.uniform(1.4, 3.0), rng.uniform(10.0, 30.0)
    elif kind == "garage":
        W, H = rng.uniform(12.0, 30.0), rng.uniform(10.0, 20.0)
    elif kind == "lab":
        W, H = rng.uniform(4.0, 8.0), rng.uniform(4.0, 8.0)
    else:
        W, H = rng.uniform(2.5, 14.0), rng.uniform(2.5, 12.0)
    # Sensor somewhere inside (room frame), at least 0.4 m from the walls.
    sx, sy = rng.uniform(-W / 2 + 0.4, W / 2 - 0.4), rng.uniform(-H / 2 + 0.4, H / 2 - 0.4)
    centre = -(R @ np.array([sx, sy]))

    def to_sensor(p):
        return centre + R @ np.asarray(p, float)

    corners = np.array([to_sensor(p) for p in ([-W / 2, -H / 2], [W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2])])
    _room_walls(sc, rng, corners, glass_prob=0.4 if kind in ("corridor", "lab") else 0.2, door_prob=0.5)

    # Outer structure seen through doors and glass: a bigger enclosure, or neighbours.
    m = rng.uniform(1.5, 6.0)
    outer = np.array([to_sensor(p) for p in ([-W / 2 - m, -H / 2 - m * rng.uniform(0.5, 1.5)],
                                             [W / 2 + m, -H / 2 - m], [W / 2 + m * rng.uniform(0.5, 1.5), H / 2 + m],
                                             [-W / 2 - m, H / 2 + m])])
    _room_walls(sc, rng, outer, glass_prob=0.1, door_prob=0.3)
    if kind == "corridor" and rng.random() < 0.7:  # rooms behind the corridor walls
        for side in (-1, 1):
            y0 = side * (W / 2 + rng.uniform(2.0, 5.0))
            for x in np.arange(-H / 2, H / 2, rng.uniform(3.0, 6.0)):
                t, band = _wall_thickness(rng)
                sc.add_wall(to_sensor([side * W / 2, x]), to_sensor([y0, x]), t, band)
    if rng.random() < 0.2:  # a non-Manhattan wall
        p = to_sensor([rng.uniform(-W / 2, W / 2), rng.uniform(-H / 2, H / 2)])
        q = p + _rot(rng.uniform(0, math.pi)) @ np.array([rng.uniform(1.0, 4.0), 0.0])
        if min(np.hypot(*p), np.hypot(*q)) > 0.6:
            t, band = _wall_thickness(rng)
            sc.add_wall(p, q, t, band)
    if rng.random() < 0.35:  # a free-standing partial partition
        p = to_sensor([rng.uniform(-W / 2, W / 2), rng.uniform(-H / 2, H / 2)])
        q = p + R @ (np.array([1.0, 0.0]) if rng.random() < 0.5 else np.array([0.0, 1.0])) * rng.uniform(0.8, 3.0)
        if min(np.hypot(*p), np.hypot(*q)) > 0.6:
            sc.add_wall(p, q, rng.uniform(0.02, 0.12), rng.uniform(0.0, 0.02))

    taken: List[Tuple[float, float]] = [(0.0, 0.0)]
    # Columns.
    if kind == "garage":
        sp = rng.uniform(5.0, 8.5)
        ox, oy = rng.uniform(0, sp), rng.uniform(0, sp)
        r = rng.uniform(0.2, 0.4)
        square = rng.random() < 0.6
        for x in np.arange(-W / 2 + ox, W / 2 - 0.5, sp):
            for y in np.arange(-H / 2 + oy, H / 2 - 0.5, sp):
                p = to_sensor([x, y])
                if _free(p, taken, r + 0.6):
                    sc.add_column(p, r, square, ang)
                    taken.append((p[0], p[1]))
        for _ in range(int(rng.integers(2, 10))):  # parked cars
            p = to_sensor([rng.uniform(-W / 2 + 1, W / 2 - 1), rng.uniform(-H / 2 + 1, H / 2 - 1)])
            if _free(p, taken, 3.0):
                sc.add_box(p, 1.8, 4.5, ang + (math.pi / 2 if rng.random() < 0.5 else 0.0))
                taken.append((p[0], p[1]))
    else:
        for _ in range(int(rng.integers(0, 3))):
            p = to_sensor([rng.uniform(-W / 2 + 0.5, W / 2 - 0.5), rng.uniform(-H / 2 + 0.5, H / 2 - 0.5)])
            r = rng.uniform(0.12, 0.35)
            if _free(p, taken, r + 0.5):
                sc.add_column(p, r, rng.random() < 0.5, ang)
                taken.append((p[0], p[1]))
    # Clutter: furniture boxes and pedestrians.
    n_clutter = int(rng.integers(6, 20)) if kind == "lab" else int(rng.integers(0, 8))
    for _ in range(n_clutter):
        p = to_sensor([rng.uniform(-W / 2 + 0.3, W / 2 - 0.3), rng.uniform(-H / 2 + 0.3, H / 2 - 0.3)])
        sx_, sy_ = rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.0)
        if _free(p, taken, max(sx_, sy_) / 2 + 0.5):
            sc.add_box(p, sx_, sy_, ang + (rng.uniform(-0.3, 0.3) if rng.random() < 0.3 else 0.0))
            taken.append((p[0], p[1]))
    for _ in range(int(rng.integers(0, 4))):
        p = to_sensor([rng.uniform(-W / 2 + 0.3, W / 2 - 0.3), rng.uniform(-H / 2 + 0.3, H / 2 - 0.3)])
        if _free(p, taken, 0.8):
            k = 8
            phi = np.arange(k) * 2 * math.pi / k
            sc.add_poly(p + 0.22 * np.stack([np.cos(phi), np.sin(phi)], 1), K_CLUTTER)
            taken.append((p[0], p[1]))
    return sc


# ---------------------------------------------------------------------------
# Ray casting
# ---------------------------------------------------------------------------
def _cast(origins: np.ndarray, dirs: np.ndarray, seg: np.ndarray, mask: np.ndarray, t_min: float = 1e-6):
    """Nearest hit of rays o + t·d (t > t_min) against seg[mask]. Returns
    (t, idx) with t = inf, idx = −1 for no hit."""
    idx_all = np.nonzero(mask)[0]
    R = len(dirs)
    if len(idx_all) == 0 or R == 0:
        return np.full(R, np.inf), np.full(R, -1)
    s = seg[idx_all]
    a, e = s[:, :2], s[:, 2:] - s[:, :2]
    ao = a[None, :, :] - origins[:, None, :]  # (R, S, 2)
    den = dirs[:, None, 0] * e[None, :, 1] - dirs[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[None, :, 1] - ao[..., 1] * e[None, :, 0]) / den
        u = (ao[..., 0] * dirs[:, None, 1] - ao[..., 1] * dirs[:, None, 0]) / den
    ok = (np.abs(den) > 1e-12) & (t > t_min) & (u >= 0) & (u <= 1)
    t = np.where(ok, t, np.inf)
    j = np.argmin(t, axis=1)
    tb = t[np.arange(R), j]
    return tb, np.where(np.isfinite(tb), idx_all[j], -1)


@dataclass
class SensorSpec:
    """The simulated (flattened) LiDAR."""
    n_azimuth: int = 1024        #: rays per revolution
    n_rings: int = 6             #: rings in the z band that see the same xy
    max_range_m: float = 25.0    #: maximum range [m]
    sigma_m: float = 0.015       #: ranging noise σ [m]
    dropout: float = 0.1         #: fraction of lost returns
    glass_return: float = 0.12   #: probability that glass returns a point
    glass_reflect: float = 0.2   #: probability of a specular reflection at glass


def simulate_points(sc: Scene, rng: np.random.Generator, sensor: SensorSpec):
    """Ray-casts the scene. Returns (points (P, 2) float32 m, hits) where hits
    is (group, t_along_segment_m, range_m, seg_index) for real returns of
    labelled segments."""
    seg, kind, group, band = sc.arrays()
    phi = (np.arange(sensor.n_azimuth) + rng.uniform()) * 2 * math.pi / sensor.n_azimuth
    dirs = np.stack([np.cos(phi), np.sin(phi)], 1)
    zeros = np.zeros_like(dirs)
    t_s, i_s = _cast(zeros, dirs, seg, kind != K_GLASS)
    t_g, _ = _cast(zeros, dirs, seg, kind == K_GLASS)
    pts: List[np.ndarray] = []
    glass_first = t_g < t_s
    # Real returns (no glass in front, or glass passed through).
    real = np.isfinite(t_s) & (t_s <= sensor.max_range_m)
    through = glass_first & (rng.random(len(dirs)) > sensor.glass_return + sensor.glass_reflect)
    real &= (~glass_first) | through
    # Glass returns (sparse) and phantoms from specular reflections.
    r = rng.random(len(dirs))
    g_ret = glass_first & (r < sensor.glass_return) & (t_g <= sensor.max_range_m)
    g_ref = glass_first & (r >= sensor.glass_return) & (r < sensor.glass_return + sensor.glass_reflect)
    if g_ret.any():
        pts.append(dirs[g_ret] * t_g[g_ret, None])
    if g_ref.any():
        o = dirs[g_ref] * t_g[g_ref, None]
        _, gi = _cast(zeros[g_ref], dirs[g_ref], seg, kind == K_GLASS)
        e = seg[gi, 2:] - seg[gi, :2]
        n = np.stack([-e[:, 1], e[:, 0]], 1) / np.linalg.norm(e, axis=1, keepdims=True)
        d = dirs[g_ref]
        dr = d - 2 * np.sum(d * n, 1, keepdims=True) * n
        t2, _ = _cast(o + dr * 1e-4, dr, seg, kind != K_GLASS)
        tot = t_g[g_ref] + t2
        okr = np.isfinite(tot) & (tot <= sensor.max_range_m)
        if okr.any():  # the phantom lies along the original ray at the total path length
            pts.append(dirs[g_ref][okr] * tot[okr, None])
    hits = []
    if real.any():
        ii = np.nonzero(real)[0]
        sidx = i_s[ii]
        base = dirs[ii] * t_s[ii, None]
        e = seg[sidx, 2:] - seg[sidx, :2]
        L = np.linalg.norm(e, axis=1)
        tan = e / L[:, None]
        nrm = np.stack([-tan[:, 1], tan[:, 0]], 1)
        for _ in range(sensor.n_rings):
            keep = rng.random(len(ii)) > sensor.dropout
            rng_noise = rng.normal(0, sensor.sigma_m, len(ii))
            spread = rng.uniform(-0.5, 0.5, len(ii)) * band[sidx]
            p = base + dirs[ii] * rng_noise[:, None] + nrm * spread[:, None]
            pts.append(p[keep])
        along = np.sum((base - seg[sidx, :2]) * tan, 1)
        lab = group[sidx] >= 0
        hits = [(int(group[s]), float(a), float(t), int(s)) for s, a, t, lb in zip(sidx, along, t_s[ii], lab) if lb]
    # Speckle.
    n_sp = int(rng.integers(0, 200))
    if n_sp:
        pts.append(rng.uniform(-10, 10, (n_sp, 2)))
    P = np.concatenate(pts, 0).astype(np.float32) if pts else np.zeros((0, 2), np.float32)
    return P, hits


# ---------------------------------------------------------------------------
# Labels
# ---------------------------------------------------------------------------
def _clip_segment(p, q, half: float):
    """Liang–Barsky clip of p→q to the square |x|, |y| ≤ half."""
    d = q - p
    t0, t1 = 0.0, 1.0
    for pk, qk in ((-d[0], p[0] + half), (d[0], half - p[0]), (-d[1], p[1] + half), (d[1], half - p[1])):
        if abs(pk) < 1e-12:
            if qk < 0:
                return None
            continue
        r = qk / pk
        if pk < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    return p + t0 * d, p + t1 * d


@dataclass
class GtWall:
    p1: Tuple[float, float]   #: endpoint [m], sensor frame
    p2: Tuple[float, float]
    thickness_m: float        #: physical wall thickness [m]
    band_m: float             #: visible band width [m] (spread + 4σ)


@dataclass
class GtColumn:
    center: Tuple[float, float]
    radius: float
    box: Tuple[float, float, float, float, float]  #: cx cy w h angle [m, rad]


def visible_ground_truth(sc: Scene, hits, sensor: SensorSpec, half_extent_m: float,
                         min_len_m: float = 0.3, min_hits: int = 5):
    """Walls: the visible extent of every labelled face (hits split at gaps),
    clipped to the square crop. Columns hit by ≥ 3 rays."""
    seg, _, _, _ = sc.arrays()
    by_group: Dict[int, List[Tuple[float, float, int]]] = {}
    for g, a, t, s in hits:
        by_group.setdefault(g, []).append((a, t, s))
    dphi = 2 * math.pi / sensor.n_azimuth
    walls: List[GtWall] = []
    cols: List[GtColumn] = []
    for g, lst in by_group.items():
        if g in sc.columns:
            if len(lst) >= 3:
                cx, cy, w, h, ang = sc.columns[g]
                if abs(cx) < half_extent_m and abs(cy) < half_extent_m:
                    cols.append(GtColumn((cx, cy), w / 2, (cx, cy, w, h, ang)))
            continue
        thick, band, _ = sc.walls[g]
        s = lst[0][2]
        p0 = seg[s, :2]
        e = seg[s, 2:] - p0
        tan = e / np.linalg.norm(e)
        arr = np.array(sorted((a, t) for a, t, _ in lst))
        gap = 0.4 + 3 * arr[:, 1] * dphi
        cut = np.nonzero(np.diff(arr[:, 0]) > gap[1:])[0]
        starts = np.concatenate([[0], cut + 1])
        ends = np.concatenate([cut, [len(arr) - 1]])
        for a0, a1 in zip(starts, ends):
            if a1 - a0 + 1 < min_hits:
                continue
            p, q = p0 + tan * arr[a0, 0], p0 + tan * arr[a1, 0]
            c = _clip_segment(p, q, half_extent_m)
            if c is None or np.hypot(*(c[1] - c[0])) < min_len_m:
                continue
            walls.append(GtWall((float(c[0][0]), float(c[0][1])), (float(c[1][0]), float(c[1][1])), float(thick),
                                float(band + 4 * sensor.sigma_m)))
    return walls, cols


def box_corners(cx, cy, w, h, ang) -> np.ndarray:
    """(4, 2) corners of a rotated box (any frame): centre ± R(ang)·(±w/2, ±h/2)."""
    c, s = math.cos(ang), math.sin(ang)
    v1 = np.array([c * w / 2, s * w / 2])
    v2 = np.array([-s * h / 2, c * h / 2])
    ctr = np.array([cx, cy])
    return np.stack([ctr + v1 + v2, ctr + v1 - v2, ctr - v1 - v2, ctr - v1 + v2])


def metric_to_input(p_m: np.ndarray, res: float, cu: float, cv: float, x0: int, y0: int, scale: float) -> np.ndarray:
    """Sensor-frame metres → model-input edge coordinates (q_x, q_y) [input px].
    Inverse of the C++ runner's input → BevGrid mapping."""
    u = cu - p_m[..., 1] / res
    v = cv - p_m[..., 0] / res
    return np.stack([(u + 0.5 - x0) / scale, (v + 0.5 - y0) / scale], -1)


def labels_for(walls: List[GtWall], cols: List[GtColumn], res: float, cu: float, cv: float, x0: int, y0: int,
               scale: float, input_px: int) -> List[Tuple[int, np.ndarray]]:
    """YOLO-OBB labels: (class, (4, 2) normalised corners)."""
    out = []
    m_per_in = res * scale
    for w in walls:
        p = metric_to_input(np.array([w.p1, w.p2]), res, cu, cv, x0, y0, scale)
        d = p[1] - p[0]
        L = float(np.hypot(*d))
        h = max(w.band_m / m_per_in, MIN_BOX_PX)
        ctr = (p[0] + p[1]) / 2
        cs = box_corners(ctr[0], ctr[1], L, h, math.atan2(d[1], d[0]))
        out.append((0, np.clip(cs / input_px, 0.0, 1.0)))
    for c in cols:
        cx, cy, bw, bh, ang = c.box
        q = metric_to_input(np.array([cx, cy]), res, cu, cv, x0, y0, scale)
        # Metric angle → image angle: u = −y, v = −x swaps the axes (a reflection).
        img_ang = math.atan2(-math.cos(ang), -math.sin(ang))
        cs = box_corners(q[0], q[1], max(bw / m_per_in, MIN_BOX_PX), max(bh / m_per_in, MIN_BOX_PX), img_ang)
        out.append((1, np.clip(cs / input_px, 0.0, 1.0)))
    return out


# ---------------------------------------------------------------------------
# Frames and datasets
# ---------------------------------------------------------------------------
@dataclass
class SynthConfig:
    """One knob set for the generator (saved next to every dataset)."""
    input_px: int = 320                  #: model input side [px]
    crop_half_extent_m: float = 8.0      #: half side of the square crop around the sensor [m]
    bev_px: int = 1024                   #: BEV image side [px]
    resolutions_m_per_px: Tuple[float, ...] = (0.02, 0.02, 0.02, 0.025, 0.03, 0.04)  #: sampled BEV resolutions
    seed: int = 7                        #: base seed; frame i uses seed + i


def render_frame(index: int, cfg: SynthConfig, res: Optional[float] = None):
    """Renders frame `index`: returns dict(bev uint8 (H, W), res, grid params,
    input float32 (N, N), labels, walls, columns)."""
    from bevstruct import BevGrid, RasterizeConfig, Rasterizer

    rng = np.random.default_rng([cfg.seed, index])
    if res is None:
        res = float(rng.choice(cfg.resolutions_m_per_px))
    sensor = SensorSpec(n_azimuth=int(rng.choice([512, 1024, 2048])), n_rings=int(rng.integers(2, 10)),
                        sigma_m=float(rng.uniform(0.005, 0.03)), dropout=float(rng.uniform(0.0, 0.4)))
    sc = make_scene(rng)
    pts, hits = simulate_points(sc, rng, sensor)
    rc = RasterizeConfig()
    rc.grid = BevGrid(res, cfg.bev_px, cfg.bev_px)
    rc.dilation_px = 1 if (res <= 0.02 and rng.random() < 0.2) else 0
    bev = Rasterizer(rc).rasterize(pts)
    g = rc.grid
    cu, cv = g.sensor_col_px, g.sensor_row_px
    x0, y0, side, scale = crop_transform(res, cu, cv, cfg.input_px, cfg.crop_half_extent_m)
    half = min(cfg.crop_half_extent_m, cfg.bev_px * res / 2)
    walls, cols = visible_ground_truth(sc, hits, sensor, half)
    inp = preprocess_bev(bev, res, cu, cv, cfg.input_px, cfg.crop_half_extent_m)
    labels = labels_for(walls, cols, res, cu, cv, x0, y0, scale, cfg.input_px)
    return dict(bev=bev, res=res, cu=cu, cv=cv, input=inp, labels=labels, walls=walls, columns=cols,
                m_per_input_px=res * scale, points=pts)


#: write_dataset's default config (never modified).
_DEFAULT_SYNTH_CONFIG = SynthConfig()


def write_dataset(out_dir: str, n_train: int, n_val: int, cfg: SynthConfig = _DEFAULT_SYNTH_CONFIG, progress=True,
                  shard: Tuple[int, int] = (0, 1)) -> str:
    """Writes the Ultralytics layout: images/{train,val}/*.png (the model input,
    uint8), labels/{train,val}/*.txt, meta/{train,val}/*.json (metric ground
    truth incl. wall thickness) and data.yaml. Frames are seeded by index, so
    the same config gives the same dataset; `shard` = (k, K) writes only the
    frames with index % K == k (parallel workers). Returns the YAML path."""
    from PIL import Image

    for split, n, off in (("train", n_train, 0), ("val", n_val, 10_000_000)):
        for sub in ("images", "labels", "meta"):
            os.makedirs(os.path.join(out_dir, sub, split), exist_ok=True)
        for i in range(shard[0], n, shard[1]):
            name = f"{i:06d}"
            if os.path.exists(os.path.join(out_dir, "meta", split, name + ".json")):
                continue  # resumable
            fr = render_frame(off + i, cfg)
            img = np.clip(np.round(fr["input"] * 255.0), 0, 255).astype(np.uint8)
            Image.fromarray(img).save(os.path.join(out_dir, "images", split, name + ".png"))
            with open(os.path.join(out_dir, "labels", split, name + ".txt"), "w") as f:
                for c, cs in fr["labels"]:
                    f.write(f"{c} " + " ".join(f"{v:.6f}" for v in cs.reshape(-1)) + "\n")
            with open(os.path.join(out_dir, "meta", split, name + ".json"), "w") as f:
                json.dump({"m_per_input_px": fr["m_per_input_px"], "res_m_per_px": fr["res"],
                           "walls": [asdict(w) for w in fr["walls"]],
                           "columns": [asdict(c) for c in fr["columns"]]}, f)
            if progress and i % 500 == 0:
                print(f"[synth] {split} {i}/{n}", flush=True)
    yaml_path = os.path.join(out_dir, "data.yaml")
    with open(yaml_path, "w") as f:
        f.write(f"# {GENERATOR_VERSION}, config {json.dumps(asdict(cfg))}\n")
        f.write(f"path: {os.path.abspath(out_dir)}\ntrain: images/train\nval: images/val\n")
        f.write("names:\n  0: wall\n  1: column\n")
        f.write(f"m_per_input_px: {cfg.crop_half_extent_m * 2 / cfg.input_px}\n")
    return yaml_path


def main(argv=None) -> None:
    """``python -m bevstruct.train.synth OUT --train N --val M [--seed S] [--shard k K]``"""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--train", type=int, default=4000)
    ap.add_argument("--val", type=int, default=400)
    ap.add_argument("--seed", type=int, default=SynthConfig.seed)
    ap.add_argument("--input-px", type=int, default=SynthConfig.input_px)
    ap.add_argument("--crop-half-extent-m", type=float, default=SynthConfig.crop_half_extent_m)
    ap.add_argument("--shard", type=int, nargs=2, default=(0, 1))
    a = ap.parse_args(argv)
    cfg = SynthConfig(input_px=a.input_px, crop_half_extent_m=a.crop_half_extent_m, seed=a.seed)
    print(write_dataset(a.out, a.train, a.val, cfg, shard=tuple(a.shard)))


if __name__ == "__main__":
    main()
