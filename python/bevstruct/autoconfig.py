"""Settings chosen from the data: what the first frames say about the sensor
and the building (``_core.SceneProbe``, include/bevstruct/cloud/scene_probe.hpp)
turned into config overrides, each with the measurement behind it.

``bevstruct run`` applies them under any preset and ``--set`` (which still
override them), prints them, and writes them, with their reasons, at the
top of the run's config.yaml. ``--no-auto`` turns them off.

The rules (chosen on the tuning half of benchmarks/robustness.py only):

- **3D clouds with a floor in view**: the 2D band is set relative to the
  floor and kept 0.3 m under a ceiling when one is in view. The reach-top
  filter runs, with the highest beam's elevation measured and a slack of one
  ring step per metre of range (``top_tolerance_per_m``), so that sparse
  rings do not make walls look low. So does the overhang filter: a cell high
  in the band with see-through space under it (a door's lintel, a shelf's
  top board) leaves the band, so that a doorway stays open. How high the band
  reaches depends on how far up the sensor looks:

  - a sensor whose highest beam looks up 13 deg or more (VLP-16, OS1, OS0,
    a Livox): ``[floor + 0.8, floor + 2.6]`` m, above desks, chairs and
    counters and high enough that walls reach into it while shelves, cars
    and people stop short; the height test stays off (on the tuning half it
    helped garages and hurt offices);
  - a narrower one (an OS2's 11.25 deg): the reach-top filter would see the
    top of that band only from far away, so the band is the paper's
    ``[floor + 0.4, floor + 1.9]`` m and the height test (with its height
    memory) runs up to ``floor + 2.3`` m, with the same ring-step slack.
- **3D clouds without a floor in view**: the band stays in the sensor frame
  and the reach-top filter stays off (nothing says where the floor is).
- **2D scans** (every z = 0): the visibility model's field of view is the
  scanner's own azimuth coverage, so walls behind a half-plane scanner are
  not "expected but missed". The Hough detector needs ``HOUGH_VOTES_2D``
  votes instead of 40: a scan puts one return per beam on a wall, where a
  multi-ring sensor puts one per ring, so a wall gets a fraction of the
  votes and whole walls went unseen (on the tuning half the 2D laser's
  Hough F1 rose 0.594 -> 0.671, and the tuning logs' explained endpoints
  78.6/81.2/83.7 -> 86.2/86.6/90.3 %). A sparse scanner (beams more than 0.35 deg
  apart) draws dotted lines, which a 2 px dilation joins, and puts few
  returns on each wall per scan, so walls are confirmed after 3 hits,
  forgive 10 misses and may be 0.4 m long; and its image detectors look for
  no columns (on the tuning logs they strung 490-920 "columns" along the
  walls).
- **Several frames and no poses** get a warning: they are stacked at the
  identity pose.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np

from . import _core

#: The 2D band relative to the floor [m], for a sensor whose highest beam
#: looks up at least NARROW_UP_RAD.
BAND_ABOVE_FLOOR_M = (0.8, 2.6)
#: A sensor whose highest beam looks up less than this [rad] is narrow: the
#: reach-top filter sees the top of a tall band only from far away, so the band
#: stays lower and the height test (with its height memory) judges clutter.
NARROW_UP_RAD = math.radians(13.0)
#: The narrow sensor's 2D band relative to the floor [m] (the paper's band for
#: a sensor 0.7 m up) and the top of its height test above the floor [m].
NARROW_BAND_ABOVE_FLOOR_M = (0.4, 1.9)
NARROW_HEIGHT_TOP_M = 2.3
#: A 2D scanner with beams farther apart than this [rad] is sparse: at 5 m
#: its returns are over 1.5 px (3 cm) apart in the 2 cm BEV.
SPARSE_STEP_RAD = math.radians(0.35)
#: Votes the Hough detector needs on a 2D scan (the default, 40, suits the
#: dense multi-ring bands).
HOUGH_VOTES_2D = 15
#: Clearance kept under a ceiling that the probe found [m].
CEILING_CLEARANCE_M = 0.3
#: Frames probed, spread over the first PROBE_WINDOW frames.
PROBE_FRAMES = 5
PROBE_WINDOW = 50


@dataclass
class Choice:
    """One setting chosen from the data."""

    key: str      #: dotted config key
    value: Any    #: the value chosen
    reason: str   #: the measurement behind it


@dataclass
class AutoConfig:
    """What the probe measured and what it chose."""

    probe: Any                                   #: _core.SceneProbeResult
    kind: str                                    #: "2d", "3d" or "3d-no-floor"
    choices: List[Choice] = field(default_factory=list)
    warnings: List[str] = field(default_factory=list)

    def overrides(self) -> Dict[str, Any]:
        """The choices as dotted config overrides."""
        return {c.key: c.value for c in self.choices}

    def base_config(self) -> Any:
        """The defaults with the choices applied: the ``base`` that a preset
        and ``--set`` go on top of (``config.load_config(path, overrides, base=...)``)."""
        from .config import load_config

        return load_config(None, overrides=self.overrides())

    def summary(self) -> str:
        """One line: what the data is."""
        p = self.probe
        if self.kind == "2d":
            return (f"a 2D scanner: {p.returns} returns in {p.frames} frames, "
                    f"{math.degrees(p.azimuth_coverage_rad):.0f} deg of azimuth")
        pattern = ("a non-repetitive pattern" if p.non_repetitive else f"{p.rings} rings")
        s = (f"a 3D sensor with {pattern} over {math.degrees(p.elevation_min_rad):+.1f}.."
             f"{math.degrees(p.elevation_max_rad):+.1f} deg (top step {math.degrees(p.top_gap_rad):.2f} deg)")
        if p.floor_z_m is not None:
            s += f", the floor {-p.floor_z_m:.2f} m below it"
        if p.ceiling_z_m is not None:
            s += f", a ceiling {p.ceiling_z_m:.2f} m above it"
        return s + f"; median range {p.range_median_m:.1f} m"

    def lines(self) -> List[str]:
        """The summary and one line a choice, for printing."""
        return [self.summary()] + [f"{c.key} = {_fmt(c.value)}  ({c.reason})" for c in self.choices]

    def yaml_comment(self) -> str:
        """The choices as a YAML comment block (config.yaml's header)."""
        out = ["# Chosen from the data (bevstruct.autoconfig; --no-auto turns this off; a preset or --set",
               "# overrides it):", f"#   {self.summary()}"]
        out += [f"#   {c.key} = {_fmt(c.value)}: {c.reason}" for c in self.choices]
        return "\n".join(out) + "\n"


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def probe_dataset(dataset: Any, frames: int = PROBE_FRAMES, window: int = PROBE_WINDOW) -> Any:
    """``_core.SceneProbe().run`` over `frames` frames spread over the first
    `window` of the dataset (each with its pose, when it has one)."""
    n = len(dataset)
    if n == 0:
        raise ValueError("the dataset has no frames")
    idx = sorted({int(i) for i in np.linspace(0, min(n, window) - 1, min(frames, n))})
    clouds, poses = [], []
    for i in idx:
        f = dataset[i]
        pts = np.asarray(f.points, dtype=np.float32)
        if pts.ndim == 2 and pts.shape[1] == 2:
            pts = np.hstack([pts, np.zeros((len(pts), 1), np.float32)])
        clouds.append(np.ascontiguousarray(pts[:, :3]))
        poses.append(None if f.pose is None else np.asarray(f.pose, np.float64))
    return _core.SceneProbe().run(clouds, poses)


def choose(probe: Any, unposed_frames: int = 0) -> AutoConfig:
    """The settings for what `probe` measured (see the module doc).
    `unposed_frames` > 1 adds the warning that frames without poses are
    stacked at identity."""
    warnings: List[str] = []
    if unposed_frames > 1:
        warnings.append(f"{unposed_frames} frames and no poses: every frame is mapped at the identity pose "
                        "(one static sensor). Give poses (a KITTI poses.txt, or the loader's pose option) for a "
                        "moving sensor.")
    if probe.returns == 0:
        return AutoConfig(probe, "3d-no-floor", [], warnings + ["the probed frames hold no returns: nothing chosen"])
    if probe.planar:
        return AutoConfig(probe, "2d", _choose_2d(probe), warnings)
    if probe.floor_z_m is None:
        warnings.append("no floor in view of the probed frames: the z band stays in the sensor frame "
                        "(--z-band ZMIN ZMAX to place it) and the reach-top filter stays off")
        return AutoConfig(probe, "3d-no-floor", [], warnings)
    choices = _choose_3d(probe)
    if not choices:
        ceiling = "no ceiling" if probe.ceiling_z_m is None else f"a ceiling {probe.ceiling_z_m:.2f} m above it"
        warnings.append(f"the floor {-probe.floor_z_m:.2f} m below the sensor and {ceiling} leave no room for the "
                        f"band {BAND_ABOVE_FLOOR_M} m above the floor: the defaults are kept")
    return AutoConfig(probe, "3d", choices, warnings)


def _choose_2d(p: Any) -> List[Choice]:
    cov = float(p.azimuth_coverage_rad)
    out: List[Choice] = []
    if cov < 2 * math.pi - math.radians(5):
        out.append(Choice("global_.visibility.fov_rad", round(cov, 4),
                          f"the scanner sees {math.degrees(cov):.0f} deg of azimuth"))
    out.append(Choice("hough.threshold", HOUGH_VOTES_2D, "a 2D scan puts one return per beam on a wall (a "
                                                        "multi-ring sensor one per ring): fewer votes per wall"))
    step = float(p.azimuth_step_rad)
    if step > SPARSE_STEP_RAD:
        why = f"returns {math.degrees(step):.2f} deg apart"
        out += [Choice("bev.dilation_px", 2, f"{why} draw dotted lines"),
                Choice("global_.confirm_hits", 3, f"{why}: few fall on a wall per scan"),
                Choice("global_.candidate_max_misses", 10, f"{why}: a wall is missed often"),
                Choice("global_.min_confirm_length_m", 0.4, f"{why}: short walls are seen in pieces"),
                Choice("hough.columns.enabled", False, f"{why}: a few returns of a wall or a chair look like a column"),
                Choice("lsd.columns.enabled", False, f"{why}: a few returns of a wall or a chair look like a column")]
    return out


def _choose_3d(p: Any) -> List[Choice]:
    floor = float(p.floor_z_m)
    ceiling: Optional[float] = None if p.ceiling_z_m is None else float(p.ceiling_z_m)
    up = float(p.elevation_max_rad)
    narrow = up < NARROW_UP_RAD
    band = NARROW_BAND_ABOVE_FLOOR_M if narrow else BAND_ABOVE_FLOOR_M
    lo, hi = floor + band[0], floor + band[1]
    why = f"{band[1]:.1f} m above the floor"
    if ceiling is not None and hi > ceiling - CEILING_CLEARANCE_M:
        hi, why = ceiling - CEILING_CLEARANCE_M, f"{CEILING_CLEARANCE_M:.1f} m under the ceiling"
    if hi - lo < 0.3:
        return []  # a room too low for the band: choose() warns
    sensor = (f"the highest beam looks up {math.degrees(up):.1f} deg, "
              f"{'under' if narrow else 'at least'} {math.degrees(NARROW_UP_RAD):.0f}")
    out = [Choice("flatten.z_min_m", round(lo, 3), f"{band[0]:.1f} m above the floor found {-floor:.2f} m below "
                                                   f"the sensor ({sensor})"),
           Choice("flatten.z_max_m", round(hi, 3), why)]
    gap = float(p.top_gap_rad)
    slack = round(math.tan(gap), 4) if gap > 0 else 0.0
    out.append(Choice("flatten.reach_top_filter", True, "a 3D sensor and a floor: clutter that stops short of "
                                                         "the visible top leaves the band"))
    out.append(Choice("flatten.overhang_filter", True, "a 3D sensor and a floor: what hangs over space the sensor "
                                                        "saw through (a door's lintel, a shelf's board) leaves the band"))
    if 0.0 < up < 1.5:
        out.append(Choice("flatten.sensor_fov_up_rad", round(up, 5),
                          f"the highest ring is at {math.degrees(up):+.2f} deg"))
    out.append(Choice("flatten.top_tolerance_per_m", slack,
                      f"one ring step ({math.degrees(gap):.2f} deg) under the band's top, per metre of range"))
    if narrow:
        top, why_top = floor + NARROW_HEIGHT_TOP_M, f"{NARROW_HEIGHT_TOP_M:.1f} m above the floor"
        if ceiling is not None and top > ceiling - CEILING_CLEARANCE_M:
            top, why_top = ceiling - CEILING_CLEARANCE_M, f"{CEILING_CLEARANCE_M:.1f} m under the ceiling"
        if top > hi + 0.1:
            out += [Choice("height.enabled", True, f"a narrow sensor ({sensor}): walls whose height cells stop "
                                                    "short of the visible top are clutter"),
                    Choice("height.z_top_m", round(top, 3), why_top),
                    Choice("height.tolerance_per_m", slack, "one ring step per metre of range")]
    return out


def auto_config(dataset: Any, frames: int = PROBE_FRAMES) -> AutoConfig:
    """Probes `dataset` and chooses (``choose(probe_dataset(dataset))``),
    with the unposed-stack warning when a probed frame had no pose."""
    probe = probe_dataset(dataset, frames)
    return choose(probe, len(dataset) if not probe.posed and len(dataset) > 1 else 0)


__all__ = ["Choice", "AutoConfig", "probe_dataset", "choose", "auto_config", "BAND_ABOVE_FLOOR_M"]
