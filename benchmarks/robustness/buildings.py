"""Procedural buildings and sensors for the robustness benchmark.

Every family returns a :class:`Building`: a floor plan in the external-plan
JSON of ``include/bevstruct/sim/floorplan.hpp``, the people walking in it and a
walk through it. Sizes follow ../shared/SENSORS.md (ceilings, wall
thicknesses, doors, desks, shelves, cars, people, columns).

Families:
  office      rooms off a corridor, partitions 8-15 cm, desks, chairs, shelves;
              the walk enters some rooms.
  laboratory  two labs off a corridor, benches, 1.8-2.1 m shelves and racks,
              a glass wall onto the corridor.
  garage      a column grid, cars and vans in bays, a wide gateway.
  corridor    a long corridor, glass with mullions onto an atrium on one side,
              doors on the other, people.
  apartment   small rooms off a hall, short stubs (closets, jambs), counters.
  warehouse   a high hall with open pallet racks (posts and shelves) in rows.
  hall        a non-Manhattan outline, one curved wall, columns.

Sensors: vlp16, hdl32, os1-64, os0-128, livox (an irregular 96-beam pattern
over -7..+52 deg: a static stand-in for a rosette) and laser-2d. Each seed
also draws the mounting height (0.3-1.8 m; a 2D laser 0.2-0.5 m), a tilt of
up to 3 deg (1 deg for a 2D laser) and a range noise of 1-3 cm.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Tuple

import numpy as np

FAMILIES = ("office", "laboratory", "garage", "corridor", "apartment", "warehouse", "hall")
SENSORS = ("vlp16", "hdl32", "os1-64", "os0-128", "livox", "laser-2d")


@dataclass
class Building:
    plan: Dict[str, Any]                      #: external-plan JSON
    waypoints: List[Tuple[float, float]]      #: the walk, metres
    closed: bool = False                      #: the walk returns to its start
    people: List[Tuple[Tuple[float, float], Tuple[float, float]]] = field(default_factory=list)  #: (a, b) paths


class _Plan:
    def __init__(self, rng: np.random.Generator, ceiling: float):
        self.rng = rng
        self.d: Dict[str, Any] = {"units": "m", "ceiling_height": ceiling, "walls": [], "doors": [], "columns": [],
                                  "boxes": []}

    def u(self, a: float, b: float) -> float:
        return float(self.rng.uniform(a, b))

    def wall(self, x1: float, y1: float, x2: float, y2: float, th: float, glass: bool = False,
             openings: Any = None, extend: bool = True) -> Dict[str, Any]:
        w: Dict[str, Any] = {"p1": [x1, y1], "p2": [x2, y2], "thickness": 0.02 if glass else th,
                             "material": "glass" if glass else "opaque"}
        if not extend:
            w["extend_ends"] = False
        if openings:
            w["openings"] = [{"start": s, "end": e, "top": 2.05} for s, e in openings]
        self.d["walls"].append(w)
        return w

    def door(self, x1: float, y1: float, x2: float, y2: float) -> None:
        self.d["doors"].append({"p1": [x1, y1], "p2": [x2, y2]})

    def box(self, cx: float, cy: float, sx: float, sy: float, h: float, yaw: float = 0.0, kind: str = "furniture",
            z_min: float = 0.0) -> None:
        self.d["boxes"].append({"center": [cx, cy], "size": [sx, sy], "yaw": yaw, "height": h, "z_min": z_min,
                                "kind": kind})

    def column(self, cx: float, cy: float, r: float, square: bool = True) -> None:
        self.d["columns"].append({"center": [cx, cy], "radius": r, "shape": "square" if square else "round", "yaw": 0})

    def furnish(self, lo: Tuple[float, float], hi: Tuple[float, float], density: float, tall: float = 0.3,
                keep: Tuple[Tuple[float, float, float, float], ...] = ()) -> None:
        """Desks, chairs, cabinets and (share `tall`) 1.8-2.1 m shelves in the room [lo, hi],
        against its walls or free, away from the `keep` rectangles (doorways)."""
        taken: List[Tuple[float, float, float, float]] = list(keep)
        area = (hi[0] - lo[0]) * (hi[1] - lo[1])
        for _ in range(int(round(density * area / 4.0 * self.u(0.6, 1.4)))):
            r = self.rng.uniform()
            against = False
            if r < tall:
                sx, sy, h, against = self.u(0.8, 2.0), self.u(0.3, 0.5), self.u(1.8, 2.1), True
            elif r < tall + 0.35:
                sx, sy, h = self.u(1.2, 1.8), self.u(0.6, 0.8), self.u(0.72, 0.76)
            elif r < tall + 0.55:
                sx, sy, h = self.u(0.4, 0.55), self.u(0.4, 0.55), self.u(0.8, 1.1)
            else:
                sx, sy, h = self.u(0.4, 1.0), self.u(0.4, 0.6), self.u(0.5, 1.4)
            for _try in range(15):
                rot = self.rng.uniform() < 0.5
                hx, hy = (sy / 2, sx / 2) if rot else (sx / 2, sy / 2)
                if hi[0] - lo[0] < 2 * hx + 0.2 or hi[1] - lo[1] < 2 * hy + 0.2:
                    break
                cx, cy = self.u(lo[0] + hx, hi[0] - hx), self.u(lo[1] + hy, hi[1] - hy)
                if against:
                    side = int(self.rng.integers(4))
                    cx = lo[0] + hx + 0.03 if side == 0 else hi[0] - hx - 0.03 if side == 1 else cx
                    cy = lo[1] + hy + 0.03 if side == 2 else hi[1] - hy - 0.03 if side == 3 else cy
                rect = (cx - hx, cy - hy, cx + hx, cy + hy)
                if any(rect[0] < t[2] + 0.2 and rect[2] > t[0] - 0.2 and rect[1] < t[3] + 0.2 and rect[3] > t[1] - 0.2
                       for t in taken):
                    continue
                taken.append(rect)
                self.box(cx, cy, sx, sy, h, (math.pi / 2 if rot else 0.0) + self.u(-0.04, 0.04))
                break


def _rooms_off_corridor(p: _Plan, W: float, yc: float, cw: float, depth: float, th_out: float, th_in: float,
                        widths: Tuple[float, float], glass_prob: float, density: float, tall: float
                        ) -> List[Tuple[float, float, float]]:
    """Rooms on both sides of the corridor [yc, yc + cw] along x in [0, W];
    returns the doors as (x, y_corridor_side, y_room_centre)."""
    doors = []
    for side in (0, 1):
        y0, y1 = (yc - depth, yc) if side == 0 else (yc + cw, yc + cw + depth)
        yw = yc if side == 0 else yc + cw
        x = 0.0
        while x < W - 1.5:
            xb = min(W, x + p.u(*widths))
            if W - xb < 1.5:
                xb = W
            dw = p.u(0.85, 1.0)
            ds = p.u(0.3, max(0.35, xb - x - dw - 0.3))
            glass = p.rng.uniform() < glass_prob
            p.wall(x, yw, xb, yw, th_in, glass=glass, openings=[(ds, ds + dw)])
            if xb < W:
                p.wall(xb, y0, xb, y1, th_in)
            lo = (x + 0.1, y0 + 0.15) if side == 0 else (x + 0.1, y1 - (y1 - y0) + 0.1)
            hi = (xb - 0.1, y1 - 0.1) if side == 0 else (xb - 0.1, y1 - 0.15)
            door_x = x + ds + dw / 2
            keep = ((door_x - 0.7, yw - 1.0, door_x + 0.7, yw + 1.0),)
            p.furnish(lo, hi, density, tall, keep)
            doors.append((door_x, yc + cw / 2, (y0 + y1) / 2))
            x = xb
    return doors


def _office(rng: np.random.Generator, lab: bool = False) -> Building:
    p = _Plan(rng, float(rng.uniform(2.5, 3.0)))
    W = p.u(12, 22) if not lab else p.u(14, 20)
    cw = p.u(1.6, 2.4)
    depth = p.u(3.5, 5.0) if not lab else p.u(5.5, 7.5)
    yc = depth
    H = 2 * depth + cw
    tho = p.u(0.25, 0.35)
    p.wall(0, 0, W, 0, tho)
    p.wall(W, 0, W, H, tho)
    p.wall(W, H, 0, H, tho)
    p.wall(0, H, 0, 0, tho, openings=[(yc + 0.1 + depth * 0, yc + cw - 0.1)] if rng.uniform() < 0.5 else None)
    widths = (3.0, 5.0) if not lab else (6.0, 10.0)
    doors = _rooms_off_corridor(p, W, yc, cw, depth, tho, p.u(0.08, 0.15), widths, 0.15 if not lab else 0.6,
                                1.0 if not lab else 1.6, 0.25 if not lab else 0.45)
    ym = yc + cw / 2
    wp: List[Tuple[float, float]] = [(0.6, ym)]
    visit = sorted(rng.choice(len(doors), size=min(len(doors), 3 if lab else 2), replace=False))
    for k in sorted(visit, key=lambda k: doors[k][0]):
        dx, _, ry = doors[k]
        wp += [(dx, ym), (dx, ry), (dx, ym)]
    wp.append((W - 0.6, ym))
    people = [((p.u(0.5, W / 2), ym + p.u(-0.3, 0.3)), (p.u(W / 2, W - 0.5), ym + p.u(-0.3, 0.3)))
              for _ in range(int(rng.integers(0, 3)))]
    return Building(p.d, wp, False, people)


def _garage(rng: np.random.Generator) -> Building:
    p = _Plan(rng, float(rng.uniform(2.6, 3.4)))
    W, H = p.u(25, 40), p.u(16, 24)
    th = p.u(0.3, 0.45)
    gate = p.u(4, 6)
    g0 = p.u(2, W - gate - 2)
    p.wall(0, 0, W, 0, th)
    p.wall(W, 0, W, H, th)
    p.wall(W, H, 0, H, th, openings=[(W - g0 - gate, W - g0)])
    p.wall(0, H, 0, 0, th)
    bay = 5.2  # car length + aisle margin: rows of bays along both long walls and one island
    rows = [bay / 2 + 0.2, H - bay / 2 - 0.2, H / 2]
    lanes = [(rows[0] + rows[2]) / 2, (rows[1] + rows[2]) / 2]
    sx = p.u(7.5, 8.5)
    for x in np.arange(p.u(3, 5), W - 2, sx):
        for y in (rows[2] - 1.5, rows[2] + 1.5):
            p.column(float(x), y, p.u(0.25, 0.35), rng.uniform() < 0.6)
    for y in rows:
        for x in np.arange(1.5, W - 1.5, 2.5):
            if rng.uniform() > 0.7:
                continue
            van = rng.uniform() < 0.25
            p.box(float(x), y, p.u(4.3, 4.9), p.u(1.75, 1.95), p.u(1.7, 2.0) if van else p.u(1.4, 1.6),
                  math.pi / 2 + p.u(-0.05, 0.05), "vehicle")
    wp = [(1.5, lanes[0]), (W - 1.5, lanes[0]), (W - 1.5, lanes[1]), (1.5, lanes[1])]
    people = [((p.u(2, W - 2), lanes[0]), (p.u(2, W - 2), lanes[1])) for _ in range(int(rng.integers(1, 4)))]
    return Building(p.d, wp, True, people)


def _corridor(rng: np.random.Generator) -> Building:
    p = _Plan(rng, float(rng.uniform(2.5, 3.0)))
    L, cw, th = p.u(20, 32), p.u(1.6, 2.6), p.u(0.1, 0.2)
    atrium = p.u(4, 7)
    g0, g1 = p.u(2, 5), L - p.u(2, 5)
    p.wall(0, 0, L, 0, th)                       # south: doors into rooms behind
    p.wall(0, cw, g0, cw, th)                    # north: opaque, glass, opaque
    p.d["walls"].append({"p1": [g0, cw], "p2": [g1, cw], "thickness": 0.02, "material": "glass",
                         "mullion_spacing": p.u(1.2, 1.8)})
    p.wall(g1, cw, L, cw, th)
    p.wall(0, 0, 0, cw, th)
    p.wall(L, 0, L, cw, th)
    p.wall(g0, cw + atrium, g1, cw + atrium, 0.3)  # the atrium behind the glass
    p.wall(g0, cw, g0, cw + atrium, 0.2)
    p.wall(g1, cw, g1, cw + atrium, 0.2)
    p.furnish((g0 + 0.3, cw + 0.4), (g1 - 0.3, cw + atrium - 0.3), 0.6, 0.2)
    x = p.u(1, 3)
    while x < L - 2:
        p.door(x, 0, x + 0.9, 0)
        rd = p.u(3, 4.5)
        p.wall(x - 0.6, 0, x - 0.6, -rd, 0.12)
        p.wall(x - 0.6, -rd, x + 2.4, -rd, 0.12)
        p.wall(x + 2.4, -rd, x + 2.4, 0, 0.12)
        p.furnish((x - 0.5, -rd + 0.1), (x + 2.3, -0.1), 1.0, 0.3, ((x - 0.2, -1.2, x + 1.1, 0.0),))
        x += p.u(4, 7)
    ym = cw / 2
    wp = [(0.6, ym - 0.2), (L - 0.6, ym - 0.2), (L - 0.8, ym + 0.2), (0.8, ym + 0.2)]
    people = [((p.u(0.5, L / 2), ym + p.u(-0.4, 0.4)), (p.u(L / 2, L - 0.5), ym + p.u(-0.4, 0.4)))
              for _ in range(int(rng.integers(2, 5)))]
    return Building(p.d, wp, False, people)


def _apartment(rng: np.random.Generator) -> Building:
    p = _Plan(rng, float(rng.uniform(2.4, 2.7)))
    hall = p.u(1.1, 1.5)
    depth = (p.u(3.0, 4.2), p.u(3.0, 4.2))
    W = p.u(9, 14)
    yc = depth[0]
    H = depth[0] + hall + depth[1]
    tho = p.u(0.25, 0.35)
    p.wall(0, 0, W, 0, tho)
    p.wall(W, 0, W, H, tho)
    p.wall(W, H, 0, H, tho)
    p.wall(0, H, 0, 0, tho, openings=[(depth[1] + 0.15, depth[1] + hall - 0.15)])  # the flat's door
    rooms = []
    for side in (0, 1):
        yw = yc if side == 0 else yc + hall
        y_far = 0.0 if side == 0 else H
        x = 0.0
        while x < W - 1.5:
            xb = min(W, x + p.u(2.5, 4.2))
            if W - xb < 2.0:
                xb = W
            dw = p.u(0.75, 0.9)
            ds = p.u(0.25, max(0.3, xb - x - dw - 0.25))
            p.wall(x, yw, xb, yw, 0.1, openings=[(ds, ds + dw)])
            if xb < W:
                p.wall(xb, y_far, xb, yw, 0.1)
            # a stub: a closet partition or a jamb, 0.4-1.0 m, off the far wall
            sl = p.u(0.4, 1.0)
            sx = p.u(x + 0.6, xb - 0.6)
            p.wall(sx, y_far, sx, y_far + (sl if side == 0 else -sl), 0.1, extend=False)
            lo, hi = (x + 0.1, min(y_far, yw) + 0.1), (xb - 0.1, max(y_far, yw) - 0.1)
            door_x = x + ds + dw / 2
            keep = ((door_x - 0.6, yw - 1.0, door_x + 0.6, yw + 1.0), (sx - 0.4, min(y_far, y_far + (sl if side == 0 else -sl)) - 0.2,
                                                                      sx + 0.4, max(y_far, y_far + (sl if side == 0 else -sl)) + 0.2))
            if rng.uniform() < 0.4:  # a kitchen counter along the far wall
                cl = min(xb - x - 0.4, p.u(1.5, 3.0))
                cy = y_far + (0.35 if side == 0 else -0.35)
                p.box(x + 0.2 + cl / 2, cy, cl, 0.6, 0.9)
            else:
                p.furnish(lo, hi, 1.2, 0.3, keep)
            rooms.append((door_x, (yw + y_far) / 2))
            x = xb
    ym = yc + hall / 2
    wp: List[Tuple[float, float]] = [(0.5, ym)]
    for dx, ry in sorted(rooms):
        if rng.uniform() < 0.6:
            wp += [(dx, ym), (dx, ry), (dx, ym)]
    wp.append((W - 0.5, ym))
    return Building(p.d, wp, False, [])


def _warehouse(rng: np.random.Generator) -> Building:
    p = _Plan(rng, float(rng.uniform(6.0, 8.0)))
    W, H = p.u(30, 45), p.u(20, 28)
    th = p.u(0.3, 0.5)
    p.wall(0, 0, W, 0, th)
    p.wall(W, 0, W, H, th)
    p.wall(W, H, 0, H, th)
    p.wall(0, H, 0, 0, th, openings=[(H / 2 - 2.5, H / 2 + 2.5)])
    aisle, depth = p.u(2.8, 3.5), 1.1
    x0, x1 = 4.0, W - 4.0
    y = 4.0
    aisles = []
    while y + 2 * depth + aisle < H - 4.0:
        for yy in (y, y + depth + 0.1):  # back-to-back racks: posts every 2.7 m, three shelves
            cy = yy + depth / 2
            for x in np.arange(x0, x1 + 0.01, 2.7):
                for dy in (-depth / 2 + 0.05, depth / 2 - 0.05):
                    p.box(float(x), cy + dy, 0.1, 0.1, p.u(4.5, 6.0))
            for z in (0.15, p.u(1.4, 1.7), p.u(2.8, 3.2)):
                p.box((x0 + x1) / 2, cy, x1 - x0, depth, z + 0.12, 0.0, "furniture", z)
            for x in np.arange(x0 + 0.5, x1 - 1.0, 1.35):  # loaded pallets on the lowest shelf
                if rng.uniform() < 0.6:
                    p.box(float(x) + 0.6, cy, 1.1, 0.9, 0.27 + p.u(0.6, 1.1), 0.0, "furniture", 0.27)
        y += 2 * depth + 0.1 + aisle
        aisles.append(y - aisle / 2)
    wp = [(2.0, 2.0), (W - 2.0, 2.0), (W - 2.0, H - 2.0), (2.0, H - 2.0)]
    if aisles:
        a = aisles[len(aisles) // 2]
        wp = [(2.0, 2.0), (W - 2.0, 2.0), (W - 2.0, a), (2.0, a), (2.0, H - 2.0), (W - 2.0, H - 2.0)]
    people = [((p.u(2, W - 2), 2.0), (p.u(2, W - 2), 2.0)) for _ in range(int(rng.integers(0, 3)))]
    return Building(p.d, wp, False, people)


def _hall(rng: np.random.Generator) -> Building:
    p = _Plan(rng, float(rng.uniform(3.0, 4.5)))
    n = int(rng.integers(5, 8))
    R = p.u(7, 11)
    rot = p.u(0, math.pi)
    angles = np.sort(rng.uniform(0, 2 * math.pi, n)) + rot
    radii = R * rng.uniform(0.8, 1.1, n)
    pts = [(float(r * math.cos(a)), float(r * math.sin(a))) for r, a in zip(radii, angles)]
    curved = int(rng.integers(n))
    th = p.u(0.2, 0.35)
    for k in range(n):
        a, b = pts[k], pts[(k + 1) % n]
        if k != curved:
            p.wall(a[0], a[1], b[0], b[1], th)
            continue
        # a curved wall: an outward arc through a and b, as 10 chords
        mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
        L = math.hypot(b[0] - a[0], b[1] - a[1])
        nx, ny = mx / max(math.hypot(mx, my), 1e-9), my / max(math.hypot(mx, my), 1e-9)
        sag = p.u(0.15, 0.3) * L
        prev = a
        for j in range(1, 11):
            t = j / 10
            s = 4 * sag * t * (1 - t)
            q = (a[0] + t * (b[0] - a[0]) + s * nx, a[1] + t * (b[1] - a[1]) + s * ny)
            p.wall(prev[0], prev[1], q[0], q[1], th)
            prev = q
    for _ in range(int(rng.integers(2, 5))):
        r, a = p.u(2.0, 0.45 * R), p.u(0, 2 * math.pi)
        p.column(r * math.cos(a), r * math.sin(a), p.u(0.2, 0.4), rng.uniform() < 0.5)
    p.furnish((-R * 0.35, -R * 0.35), (R * 0.35, R * 0.35), 0.4, 0.2)
    rw = 0.55 * R
    wp = [(rw * math.cos(a), rw * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 9)[:-1] + rot]
    return Building(p.d, wp, True, [])


_MAKERS = {"office": lambda r: _office(r), "laboratory": lambda r: _office(r, lab=True), "garage": _garage,
           "corridor": _corridor, "apartment": _apartment, "warehouse": _warehouse, "hall": _hall}


def building(family: str, seed: int) -> Building:
    """The building of `family` with layout `seed` (the same pair, the same building)."""
    if family not in _MAKERS:
        raise ValueError(f"unknown family {family!r}; expected one of {', '.join(FAMILIES)}")
    return _MAKERS[family](np.random.default_rng([FAMILIES.index(family), int(seed)]))


@dataclass
class Mounting:
    sensor: str
    height_m: float
    tilt_rad: Tuple[float, float]   #: roll, pitch
    noise_m: float


def mounting(sensor: str, seed: int) -> Mounting:
    """The seed's draw of mounting height, tilt and range noise for `sensor`."""
    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}; expected one of {', '.join(SENSORS)}")
    rng = np.random.default_rng([1000 + SENSORS.index(sensor), int(seed)])
    planar = sensor == "laser-2d"
    h = float(rng.uniform(0.2, 0.5) if planar else rng.uniform(0.3, 1.8))
    tmax = math.radians(1.0 if planar else 3.0)
    tilt = (float(rng.uniform(-tmax, tmax)), float(rng.uniform(-tmax, tmax)))
    return Mounting(sensor, h, tilt, float(rng.uniform(0.01, 0.03)))


def lidar_config(m: Mounting, seed: int) -> Any:
    """The simulator's LidarConfig of a mounting."""
    from bevstruct import _core, sim

    d = math.radians
    if m.sensor == "laser-2d":
        cfg = sim.lidar_config("laser-2d")
    else:
        cfg = sim.lidar_config("os2-64")
        if m.sensor == "livox":
            rng = np.random.default_rng([77, int(seed)])
            model = _core.SensorModel.uniform(96, 1024, d(-7.0), d(52.0))
            model.altitude_rad = sorted((float(a) for a in rng.uniform(d(-7.0), d(52.0), 96)), reverse=True)
            model.azimuth_offset_rad = [float(a) for a in rng.uniform(-d(0.35), d(0.35), 96)]
        else:
            rows, lo, hi = {"vlp16": (16, -15.0, 15.0), "hdl32": (32, -30.67, 10.67), "os1-64": (64, -22.5, 22.5),
                            "os0-128": (128, -45.0, 45.0)}[m.sensor]
            model = _core.SensorModel.uniform(rows, 1024, d(lo), d(hi))
        cfg.model = model
        cfg.max_range_m = 100.0
        cfg.dropout_prob = 0.01
    cfg.range_noise_sigma_m = m.noise_m
    cfg.mount_height_m = m.height_m
    cfg.seed = int(seed)
    cfg.validate()
    return cfg


def tilted(poses: np.ndarray, m: Mounting, seed: int) -> np.ndarray:
    """`poses` with the mounting's tilt plus a slow wobble of a third of it."""
    rng = np.random.default_rng([99, int(seed)])
    out = poses.copy()
    ph = rng.uniform(0, 2 * math.pi, 2)
    for i in range(len(out)):
        roll = m.tilt_rad[0] * (1 + math.sin(0.2 * i + ph[0]) / 3)
        pitch = m.tilt_rad[1] * (1 + math.sin(0.17 * i + ph[1]) / 3)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        out[i, :3, :3] = out[i, :3, :3] @ Ry @ Rx
    return out
