"""YOLO-OBB training data rendered from SIMULATED scans.

Each image is one scan of the C++ LiDAR simulator in a procedural floor plan
(offices with rooms, corridors, glass walls, thin partitions, a slanted wall
now and then; garages with column grids and parked cars) or an external plan
(e.g. the r2v plans, see :mod:`bevstruct.r2v`), flattened with the z band,
rasterised with the project's Rasterizer and area-resized to the model input.

Image (one function of its parameters, the same as the detector's input)::

    BEV  = Rasterizer(BevGrid(res, S, S, S/2 - 0.5, S/2 - 0.5)),  S = round(2E / res)
    image = cv::resize(BEV, (N, N), INTER_AREA)                   uint8, grey levels

i.e. a square crop of half side E metres centred on the sensor, rasterised at
``res`` m/px and area-resized to N px (``image_size_px``). Up in the image is
the (rotated) sensor's +x, left is +y. A sensor-frame point (x, y) lands at
image edge coordinates ``((S/2 - y/res)·N/S, (S/2 - x/res)·N/S)``.

Labels (``labels/<split>/NNNNNNN.txt``): one line per box,
``class x1 y1 x2 y2 x3 y3 x4 y4`` normalised by N and clamped to 0..1;
class 0 = wall, 1 = column. A wall's box is its visible band in THIS scan:
long axis along the wall face from the first to the last return (split at
gaps > 0.3 m), short side the band its returns occupy (+ half a BEV pixel,
+ the dilation), never thinner than ``min_box_px`` output pixels. A column's
box is its footprint. Furniture, cars, pedestrians, speckle and glass
phantoms are background; glass panes are walls when their sparse returns
form a band (same rule).

Randomised per sample: BEV resolution (``bev_resolutions_m_per_px``), crop
half extent (``crop_half_extents_m``), rotation, sensor (OS2-32/64/128,
VLP-16, OS1-64, 2D laser), ranging noise σ (thin sharp ↔ thick noisy bands),
dropout, 1-px dilation, speckle, empty azimuth sectors (missing returns),
sensor height and pose (level); sample i is a pure function of (seed, i).

The z band is the sensor-frame ``z_band_m`` by default. On a share
``floor_band_prob`` of the 3D samples it is what :mod:`bevstruct.autoconfig`
chooses at run time for the sample's sensor and height: relative to the
floor, by the highest beam's elevation, kept under the ceiling, with the
reach-top filter and its ring-step slack,
so the model sees the images the pipeline gives it. Labels then come from
the returns that filter keeps.

Layout (Ultralytics)::

    OUT/images/{train,val}/NNNNNNN.png
    OUT/labels/{train,val}/NNNNNNN.txt
    OUT/data.yaml      path, train, val, names {0: wall, 1: column}
    OUT/dataset.json   the generator config (reproduce with the same seed)

Entry points: :func:`write_yolo_dataset` (the whole dataset, 2 threads in
C++), :func:`render_yolo_sample` (sample i as arrays), :class:`YoloDataConfig`.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core

_sim = _core.sim


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    """z of the cross product of two 2D vectors (np.cross of 2D vectors is deprecated in NumPy 2)."""
    return float(a[0] * b[1] - a[1] * b[0])


GENERATOR_VERSION = "bevstruct-sim-yolo-1"
CLASS_NAMES = {0: "wall", 1: "column"}


@dataclass
class YoloDataConfig:
    """Knobs of the generator (saved as dataset.json next to the data)."""
    image_size_px: int = 320                     #: model input side N [px]
    crop_half_extents_m: Tuple[float, ...] = (8.0,)  #: crop half side E drawn per sample [m]
    bev_resolutions_m_per_px: Tuple[float, ...] = (0.02, 0.02, 0.025, 0.03, 0.04)  #: drawn per sample
    sensors: Tuple[str, ...] = ("os2-32", "os2-64", "os2-64", "os2-128", "laser-2d")  #: drawn per scene
    noise_sigma_m: Tuple[float, float] = (0.005, 0.04)  #: ranging noise range [m]
    dropout_max: float = 0.3                     #: return dropout drawn in [0, max)
    dilation_prob: float = 0.15                  #: probability of a 1-px dilation
    speckle_max_per_m2: float = 0.3              #: speckle drawn in [0, max] [1/m²]
    sector_dropout_prob: float = 0.25            #: probability of 1-3 empty azimuth sectors
    garage_prob: float = 0.2                     #: procedural scenes that are garages
    external_prob: float = 0.3                   #: scenes from external plans (when given)
    frames_per_scene: int = 16                   #: consecutive samples per scene
    min_box_px: float = 2.0                      #: thinnest box side [output px]
    label_glass: bool = True                     #: glass panes are walls (phantoms never are)
    z_band_m: Tuple[float, float] = (-0.3, 1.2)  #: flatten z band, sensor frame [m]
    mount_height_m: Tuple[float, float] = (0.4, 1.0)  #: 3D sensor height above the floor, drawn per sample [m]
    planar_mount_height_m: Tuple[float, float] = (0.4, 1.0)  #: 2D laser height above the floor [m]
    floor_band_prob: float = 0.0                 #: share of 3D samples with the run-time band (autoconfig)
    seed: int = 0                                #: dataset seed

    @classmethod
    def robust(cls, seed: int = 7) -> "YoloDataConfig":
        """The domain-randomised recipe: the tuning sensors of the robustness
        benchmark (VLP-16, OS1-64, 2D laser) beside the OS2s, mounting heights
        0.3-1.8 m (a 2D laser 0.2-0.5 m), the run-time band on 80 % of the 3D
        samples, and half the scenes from external plans (tools/train_yolo.sh
        passes the benchmark's tuning families,
        benchmarks/robustness/training_plans.py)."""
        return cls(sensors=("os2-32", "os2-64", "os2-128", "vlp16", "vlp16", "os1-64", "os1-64",
                            "laser-2d", "laser-2d"),
                   mount_height_m=(0.3, 1.8), planar_mount_height_m=(0.2, 0.5), floor_band_prob=0.8,
                   external_prob=0.5, seed=int(seed))

    def to_cpp(self) -> "_sim.YoloDatasetConfig":
        c = _sim.YoloDatasetConfig()
        c.sample.image_size_px = int(self.image_size_px)
        c.sample.min_box_px = float(self.min_box_px)
        c.sample.label_glass = bool(self.label_glass)
        fl = c.sample.flatten
        fl.z_min_m, fl.z_max_m = float(self.z_band_m[0]), float(self.z_band_m[1])
        c.sample.flatten = fl
        c.bev_resolutions_m_per_px = [float(r) for r in self.bev_resolutions_m_per_px]
        c.crop_half_extents_m = [float(e) for e in self.crop_half_extents_m]
        c.sensors = [str(s) for s in self.sensors]
        c.noise_sigma_min_m, c.noise_sigma_max_m = float(self.noise_sigma_m[0]), float(self.noise_sigma_m[1])
        c.dropout_max = float(self.dropout_max)
        c.dilation_prob = float(self.dilation_prob)
        c.speckle_max_per_m2 = float(self.speckle_max_per_m2)
        c.sector_dropout_prob = float(self.sector_dropout_prob)
        c.garage_prob = float(self.garage_prob)
        c.external_prob = float(self.external_prob)
        c.frames_per_scene = int(self.frames_per_scene)
        c.mount_height_min_m, c.mount_height_max_m = (float(v) for v in self.mount_height_m)
        c.planar_height_min_m, c.planar_height_max_m = (float(v) for v in self.planar_mount_height_m)
        c.floor_band_prob = float(self.floor_band_prob)
        if self.floor_band_prob > 0:  # the constants autoconfig chooses the run-time band with
            from . import autoconfig as ac

            c.band_wide_m = [float(v) for v in ac.BAND_ABOVE_FLOOR_M]
            c.band_narrow_m = [float(v) for v in ac.NARROW_BAND_ABOVE_FLOOR_M]
            c.narrow_up_rad = float(ac.NARROW_UP_RAD)
            c.ceiling_clearance_m = float(ac.CEILING_CLEARANCE_M)
        c.seed = int(self.seed)
        c.validate()  # ValueError naming the field
        return c


def _plans_json(plans: Optional[Sequence[Any]], r2v_dir: Optional[Union[str, Path]], r2v_limit: int) -> List[str]:
    out: List[str] = []
    for p in plans or []:
        if isinstance(p, (dict, list)):
            out.append(json.dumps(p))
        elif isinstance(p, _sim.FloorPlan):
            out.append(p.to_json())
        else:
            out.append(Path(p).read_text())
    if r2v_dir is not None:
        from .r2v import read_r2v_plans

        out.extend(json.dumps(p) for p in read_r2v_plans(r2v_dir, limit=r2v_limit))
    return out


def write_yolo_dataset(out_dir: Union[str, Path], n_train: int = 10000, n_val: int = 1000, seed: int = 0,
                       progress: bool = True, image_size_px: int = 320,
                       crop_half_extents_m: Sequence[float] = (8.0,),
                       bev_resolutions_m_per_px: Sequence[float] = (0.02, 0.02, 0.025, 0.03, 0.04),
                       threads: int = 2, plans: Optional[Sequence[Any]] = None,
                       r2v_dir: Optional[Union[str, Path]] = None, r2v_limit: int = 400,
                       config: Optional[YoloDataConfig] = None, chunk: int = 512) -> Path:
    """Writes a YOLO-OBB dataset in the Ultralytics layout; returns data.yaml.

    Parameters
    ----------
    out_dir : the dataset root (created).
    n_train, n_val : images per split.
    seed : dataset seed (sample i is a pure function of (seed, i)).
    image_size_px : model input side N [px] (e.g. 256-512).
    crop_half_extents_m : crop half sides E drawn per sample [m]; the
        detector must crop the same way (E and N fix the metres per input px).
    bev_resolutions_m_per_px : rasterisation resolutions drawn per sample.
    threads : C++ worker threads.
    plans : extra external plans (dicts, JSON paths or FloorPlans).
    r2v_dir : folder of r2v plans (``.../r2v/plans``), converted with
        :func:`bevstruct.r2v.read_r2v_plans`; absent folder = ignored.
    config : a full :class:`YoloDataConfig` (overrides the keyword knobs).
    """
    cfg = config or YoloDataConfig(image_size_px=int(image_size_px), crop_half_extents_m=tuple(crop_half_extents_m),
                                   bev_resolutions_m_per_px=tuple(bev_resolutions_m_per_px), seed=int(seed))
    if config is not None and seed:
        cfg.seed = int(seed)
    if n_train < 0 or n_val < 0:
        raise ValueError(f"n_train and n_val must be >= 0, got {n_train}, {n_val}")
    c = cfg.to_cpp()
    if r2v_dir is not None and not Path(r2v_dir).is_dir():
        r2v_dir = None
    pj = _plans_json(plans, r2v_dir, r2v_limit)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    boxes = 0
    for split, n in (("train", int(n_train)), ("val", int(n_val))):
        for b in range(0, n, chunk):
            e = min(n, b + chunk)
            boxes += _sim.write_yolo_split(out, split, b, e, c, pj, int(threads))
            if progress:
                print(f"\r{split}: {e}/{n} images, {time.time() - t0:.0f} s", end="", flush=True)
        if progress and n:
            print()
    (out / "data.yaml").write_text(
        f"# bevstruct simulated BEV, YOLO-OBB ({GENERATOR_VERSION})\n"
        f"path: {out.resolve()}\ntrain: images/train\nval: images/val\n"
        "names:\n  0: wall\n  1: column\n")
    meta: Dict[str, Any] = dict(generator=GENERATOR_VERSION, n_train=int(n_train), n_val=int(n_val),
                                boxes=int(boxes), external_plans=len(pj), seconds=round(time.time() - t0, 2),
                                config=asdict(cfg))
    (out / "dataset.json").write_text(json.dumps(meta, indent=1))
    return out / "data.yaml"


def render_yolo_sample(index: int, config: Optional[YoloDataConfig] = None, split: str = "train",
                       plans: Optional[Sequence[Any]] = None) -> Tuple[np.ndarray, np.ndarray, Dict[str, Any]]:
    """Sample ``index`` of a dataset as arrays: (image (N, N) uint8, labels
    (M, 9) float64 [class, x1, y1, ..., x4, y4] normalised (unclamped), info
    dict with the pose, sensor, resolution, crop and rotation drawn). The
    same (config, split, index) gives the same sample as the writer."""
    cfg = config or YoloDataConfig()
    offset = {"train": 0, "val": 1_000_000_000, "test": 2_000_000_000}[split]
    gen = _sim.YoloSampleGenerator(cfg.to_cpp(), _plans_json(plans, None, 0))
    return gen.render(int(index) + offset)


def draw_labels(labels: np.ndarray, image_size_px: int, cls: Optional[int] = None) -> np.ndarray:
    """Rasterises label boxes into an (N, N) bool mask (pixel centres inside a
    box). For checks and previews; pure numpy."""
    n = int(image_size_px)
    v, u = np.mgrid[0:n, 0:n] + 0.5  # pixel centres, edge coordinates
    mask = np.zeros((n, n), bool)
    for row in np.asarray(labels, float).reshape(-1, 9):
        if cls is not None and int(row[0]) != cls:
            continue
        c = row[1:].reshape(4, 2) * n
        inside = np.ones((n, n), bool)
        sgn = np.sign(_cross2(c[1] - c[0], c[2] - c[1]))
        for k in range(4):
            a, b = c[k], c[(k + 1) % 4]
            cr = (b[0] - a[0]) * (v - a[1]) - (b[1] - a[1]) * (u - a[0])
            inside &= sgn * cr >= -1e-9
        mask |= inside
    return mask


def main(argv: Optional[List[str]] = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Write simulated YOLO-OBB training data.")
    ap.add_argument("--out", required=True)
    ap.add_argument("--train", type=int, default=10000)
    ap.add_argument("--val", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", type=int, default=320, help="image side [px]")
    ap.add_argument("--crop", type=float, nargs="+", default=[8.0], help="crop half extents [m]")
    ap.add_argument("--res", type=float, nargs="+", default=[0.02, 0.02, 0.025, 0.03, 0.04], help="BEV m/px")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--r2v", default=None, help="folder of r2v plans to mix in")
    a = ap.parse_args(argv)
    y = write_yolo_dataset(a.out, a.train, a.val, a.seed, True, a.size, a.crop, a.res, a.threads, r2v_dir=a.r2v)
    print(f"wrote {y}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
