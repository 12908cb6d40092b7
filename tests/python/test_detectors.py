"""The classic detectors through the bindings: synthetic rooms with known walls."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

import bevstruct as bs
from bevstruct import _core, resources
from bevstruct.detect import Detections, detect, make_detector

YOLO_FIX = Path(__file__).resolve().parents[1] / "fixtures" / "yolo"

X0, X1, Y0, Y1 = -2.6, 3.4, -1.7, 2.3  # the 6 x 4 m room, sensor at the origin
ROOM = np.array([[X0, Y0, X1, Y0], [X1, Y0, X1, Y1], [X1, Y1, X0, Y1], [X0, Y1, X0, Y0]])


def cast_room(rays=4096, sigma=0.02, seed=0, sensor=(0.0, 0.0)):
    """Ray-cast the axis-aligned room from `sensor`, N(0, sigma) range noise."""
    rng = np.random.default_rng(seed)
    a = 2 * np.pi * (np.arange(rays) + 0.5) / rays
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    sx, sy = sensor
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, (X1 - sx) / d[:, 0], (X0 - sx) / d[:, 0])
        ty = np.where(d[:, 1] > 0, (Y1 - sy) / d[:, 1], (Y0 - sy) / d[:, 1])
    r = np.minimum(np.abs(tx), np.abs(ty)) + rng.normal(0, sigma, rays)
    return (np.array(sensor) + r[:, None] * d).astype(np.float32)


def rasterize(pts, grid=None):
    rc = bs.RasterizeConfig()
    if grid is not None:
        rc.grid = grid
    return bs.Rasterizer(rc).rasterize(pts), rc.grid


def run(name, pts, grid=None, **fields):
    det = make_detector(name, **fields)
    if name == "ransac":
        return detect(det, points=pts)
    img, g = rasterize(pts, grid)
    return detect(det, image=img, grid=g)


def match(gt, walls):
    """(angle deg, worst GT-endpoint distance to the line, coverage) of the best match."""
    best = (1e9, 1e9, 0.0)
    g1, g2 = gt[:2], gt[2:]
    t = (g2 - g1) / np.linalg.norm(g2 - g1)
    for w in walls:
        p1, p2 = w[:2], w[2:]
        d = p2 - p1
        n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        ang = math.degrees(bs.line_angle_diff(math.atan2(d[1], d[0]), math.atan2(t[1], t[0])))
        off = max(abs(n @ (g1 - p1)), abs(n @ (g2 - p1)))
        a, b = sorted([t @ (p1 - g1), t @ (p2 - g1)])
        L = np.linalg.norm(g2 - g1)
        cov = max(0.0, min(b, L) - max(a, 0.0)) / L
        if ang < 5 and off < 0.3 and cov > best[2]:
            best = (ang, off, cov)
    return best


@pytest.mark.parametrize("name", ["hough", "lsd", "ransac"])
def test_room_walls_within_3cm_and_half_a_degree(name):
    out = run(name, cast_room(seed=1))
    assert isinstance(out, Detections)
    assert out.walls.shape[1] == 4 and out.walls.dtype == np.float64
    for gt in ROOM:
        ang, off, cov = match(gt, out.walls)
        assert ang <= 0.5, (name, gt, ang)
        assert off <= 0.03, (name, gt, off)
        assert cov >= 0.85, (name, gt, cov)
    assert ((out.wall_scores >= 0) & (out.wall_scores <= 1)).all()
    assert out.columns.shape[1] == 3
    if name == "ransac":
        assert np.isnan(out.wall_thickness_m).all()  # one face seen: unknown
    else:
        assert out.pixel_segments.shape[0] > 0 and out.pixel_segments.shape[1] == 4
        assert np.nanmax(out.wall_thickness_m) < 0.3


@pytest.mark.parametrize("name", ["hough", "lsd", "ransac"])
def test_vertical_horizontal_and_diagonal_walls(name):
    c = math.sqrt(0.5)
    gts = np.array([[4.0, -3.0, 4.0, 3.0], [-3.0, -5.0, 3.0, -5.0], [-6.0, 1.0, -6.0 + 4 * c, 1.0 + 4 * c]])
    rng = np.random.default_rng(2)
    s = np.linspace(0, 1, 601)[:, None]
    pts = np.concatenate([g[:2] + s * (g[2:] - g[:2]) for g in gts]) + rng.normal(0, 0.01, (3 * 601, 2))
    out = run(name, pts.astype(np.float32))
    for gt in gts:
        ang, off, cov = match(gt, out.walls)
        assert ang <= 0.5 and off <= 0.03 and cov >= 0.9, (name, gt, ang, off, cov)


@pytest.mark.parametrize("name", ["hough", "lsd", "ransac"])
def test_empty_and_speckle(name):
    empty = run(name, np.zeros((0, 2), np.float32))
    assert empty.num_walls == 0 and empty.columns.shape == (0, 3)
    rng = np.random.default_rng(3)
    speckle = rng.uniform(-10, 10, (3000, 2)).astype(np.float32)
    out = run(name, speckle)
    assert out.num_walls == 0 or out.wall_lengths_m.max() <= 1.0


def test_same_seed_same_output_and_float64_input():
    pts = cast_room(rays=2048, sigma=0.03, seed=4)
    a = run("ransac", pts, seed=11)
    b = run("ransac", pts.astype(np.float64), seed=11)  # one documented float32 conversion
    np.testing.assert_array_equal(a.walls, b.walls)
    np.testing.assert_array_equal(a.point_labels, b.point_labels)
    assert a.point_labels.shape == (pts.shape[0],)


def test_small_inputs_and_big_images():
    ten = np.stack([np.linspace(1, 1.1, 10), np.full(10, 2.0)], axis=1).astype(np.float32)
    assert run("ransac", ten).num_walls == 0
    big = bs.BevGrid(0.02, 4096, 4096)
    for name in ("hough", "lsd"):
        out = run(name, cast_room(seed=5), grid=big)
        assert out.num_walls >= 4
        x, y, w, h = out.crop
        assert 0 < w * h < 4096 * 4096


def test_bad_configs_and_inputs_are_clear_errors():
    with pytest.raises(ValueError, match="inlier_threshold_m"):
        make_detector("ransac", inlier_threshold_m=-0.1)
    cfg = bs.RansacConfig()
    cfg.dbscan.eps = 0.0
    with pytest.raises(ValueError, match="eps"):
        bs.RansacDetector(cfg)
    with pytest.raises(ValueError, match="threshold"):
        make_detector("hough", threshold=-3)
    with pytest.raises(ValueError, match="quant"):
        make_detector("lsd", quant=-1.0)
    with pytest.raises(ValueError, match="no field"):
        make_detector("hough", not_a_field=1)
    with pytest.raises(ValueError, match="unknown detector"):
        make_detector("sift")
    img, grid = rasterize(cast_room(rays=512, seed=6), bs.BevGrid(0.02, 256, 256))
    with pytest.raises(ValueError, match="exceeds the image size"):
        detect(make_detector("hough", min_length_m=10.0), image=img, grid=grid)
    with pytest.raises(ValueError, match="grid"):
        make_detector("lsd").run(image=img)
    with pytest.raises(ValueError, match="points"):
        make_detector("ransac").run(points=np.zeros((5, 3), np.float32))
    with pytest.raises(TypeError, match="image"):
        make_detector("hough").run(image=img.astype(np.float32), grid=grid)
    bad = np.array([[0.0, 0.0], [np.nan, 1.0]], np.float32)
    with pytest.raises(ValueError, match=r"points_m\[1\]"):
        make_detector("ransac").run(points=bad)


def test_merge_envelopes_pairs_two_faces():
    segs = np.array([[0.0, 0.95, 4.0, 0.95], [3.9, 1.05, 0.2, 1.05]])
    walls, thick, members = bs.merge_envelopes(segs)
    assert walls.shape == (1, 4) and members.tolist() == [2]
    assert thick[0] == pytest.approx(0.10)
    np.testing.assert_allclose(walls[0, [1, 3]], [1.0, 1.0], atol=1e-12)


def test_global_ransac_baseline_and_stats():
    pts = cast_room(seed=7, sensor=(0.4, -0.3))
    det = make_detector("ransac", use_clustering=False)
    out = detect(det, points=pts)
    for gt in ROOM:
        assert match(gt, out.walls)[2] >= 0.85
    st = det.stats
    assert st["clusters"] == 1 and st["points_in"] == pts.shape[0] and st["hypotheses"] > 0


def test_options_from_python():
    pts = cast_room(seed=8)
    img, grid = rasterize(pts)
    full = detect(make_detector("lsd", use_crop=False, dilate_px=1), image=img, grid=grid)
    assert full.crop == (0, 0, img.shape[1], img.shape[0])
    for gt in ROOM:
        assert match(gt, full.walls)[2] >= 0.85
    cfg = bs.HoughConfig()
    cfg.preprocess = bs.HoughPreprocess.kEdges
    cfg.merge.max_thickness_m = 0.25
    out = detect(bs.HoughDetector(cfg), image=img, grid=grid)
    assert out.num_walls >= 4
    assert bs.HoughDetector(cfg).config.merge.max_thickness_m == pytest.approx(0.25)


def test_yolo_runs_through_detect_like_the_classic_detectors():
    j = sorted(YOLO_FIX.glob("frame_*.json"))[0]
    d = json.loads(j.read_text())
    from PIL import Image

    bev = np.asarray(Image.open(YOLO_FIX / d["image"]).convert("L"))
    g = _core.BevGrid(d["resolution_m_per_px"], bev.shape[1], bev.shape[0], d["sensor_col_px"], d["sensor_row_px"])
    det = make_detector("yolo", model_path=str(resources.model_path()))
    out = detect(det, image=bev, grid=g)
    raw = det.run(image=bev, grid=g)
    assert out.num_walls > 0 and out.walls.shape == (out.num_walls, 4)
    np.testing.assert_array_equal(out.walls, raw["walls"])
    assert out.wall_scores.shape == out.wall_thickness_m.shape == (out.num_walls,)
    assert out.columns.shape[1] == 3
    with pytest.raises(ValueError, match="image"):
        det.run(points=np.zeros((3, 2), np.float32))
