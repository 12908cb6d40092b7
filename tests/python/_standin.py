"""A stand-in with the methods of ``_core.Pipeline`` that the runner calls
(process(points, pose) -> a result with timings_ms, walls, columns and
points_2d; map_json(); save_map(), which writes map.json only), used by the
sweep tests: it is fast and its map is known. It flattens with the C++ Flattener and reports the
bounding box of the map-frame points as four walls: enough to exercise the
results folder, the timings and the scoring."""
import json
import time

import numpy as np

import bevstruct as bs


class StandInResult:
    def __init__(self, walls, timings, points_2d):
        self.walls = walls
        self.columns = []
        self.timings_ms = timings
        self.points_2d = points_2d


class StandInPipeline:
    detector_name = "standin"
    detector_backend = ""  # no YOLO backend, as for the classic detectors
    detector_backend_reason = ""

    def __init__(self, cfg=None):
        self.flattener = bs.Flattener(cfg.flatten.to_core() if cfg is not None else bs.FlattenConfig())
        self.lo = np.array([np.inf, np.inf])
        self.hi = -self.lo
        self.frames = 0

    def process(self, points, pose=None):
        t0 = time.perf_counter()
        pts = points if points.shape[1] == 2 else self.flattener.flatten_points(points)
        t1 = time.perf_counter()
        if pose is not None and np.shape(pose) == (3,):  # planar (x, y, yaw), as for 2D scans
            x, y, yaw = pose
            pose = np.array([[np.cos(yaw), -np.sin(yaw), 0, x], [np.sin(yaw), np.cos(yaw), 0, y], [0, 0, 1, 0], [0, 0, 0, 1]])
        if pose is not None and len(pts):
            pts = pts.astype(np.float64) @ pose[:2, :2].T + pose[:2, 3]
        if len(pts):
            self.lo = np.minimum(self.lo, np.percentile(pts, 1, axis=0))
            self.hi = np.maximum(self.hi, np.percentile(pts, 99, axis=0))
        self.frames += 1
        t2 = time.perf_counter()
        return StandInResult(self._walls(), {"flatten": (t1 - t0) * 1e3, "map": (t2 - t1) * 1e3}, len(pts))

    def _walls(self):
        if not np.isfinite(self.lo).all():
            return []
        (x0, y0), (x1, y1) = self.lo, self.hi
        c = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        return [(c[i], c[(i + 1) % 4]) for i in range(4)]

    def map_json(self, include_candidates=False):
        walls = [{"id": i, "p1": [float(a[0]), float(a[1])], "p2": [float(b[0]), float(b[1])], "hits": self.frames}
                 for i, (a, b) in enumerate(self._walls())]
        return json.dumps({"frame": "map", "units": "m", "walls": walls, "columns": [], "rooms": []})

    def save_map(self, json_path="", svg_path="", png_path="", include_candidates=False):
        """Writes map.json only (the sweep tests read no picture)."""
        if json_path:
            with open(json_path, "w") as f:
                f.write(self.map_json(include_candidates))


def room_sequence(path, frames=3, seed=0, size=(8.0, 5.0)):
    """A KITTI folder of a rectangular room seen from a sensor moving along x, with gt.json."""
    from bevstruct.datasets.kitti import write_kitti_sequence

    rng = np.random.default_rng(seed)
    W, H = size
    corners = np.array([[-W / 2, -H / 2], [W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2]])
    clouds, poses = [], []
    for k in range(frames):
        T = np.eye(4)
        T[0, 3] = -0.5 + 0.5 * k
        pts = []
        for i in range(4):
            a, b = corners[i], corners[(i + 1) % 4]
            t = rng.uniform(0, 1, 1500)
            xy = a + t[:, None] * (b - a) - T[:2, 3]
            z = rng.uniform(-0.5, 2.0, len(t))
            pts.append(np.column_stack([xy, z]))
        floor = np.column_stack([rng.uniform(-3, 3, (800, 2)), np.full(800, -0.7)])
        clouds.append(np.concatenate(pts + [floor]).astype(np.float32))
        poses.append(T)
    seq = write_kitti_sequence(path, clouds, np.stack(poses))
    gt = {"units": "m", "frame": "map",
          "walls": [{"p1": corners[i].tolist(), "p2": corners[(i + 1) % 4].tolist()} for i in range(4)], "columns": []}
    (seq / "gt.json").write_text(json.dumps(gt))
    return seq


def standin_run(cfg, sequence):
    """A sweep run_fn (module level, so it pickles): the stand-in pipeline over
    `sequence`, scored against its gt.json."""
    import tempfile

    from bevstruct.datasets import open_dataset
    from bevstruct.runner import run_dataset, summary_metrics

    ds = open_dataset(sequence)
    with tempfile.TemporaryDirectory() as tmp:
        res = run_dataset(ds, cfg, tmp, pipeline=StandInPipeline(cfg), progress=False)
    out = summary_metrics(res.metrics)
    out["frames"] = res.frames
    out["walls"] = len(res.map["walls"])
    return out
