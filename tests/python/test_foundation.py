"""Geometry, flatten and BEV through the bindings, including bad input."""
import math

import numpy as np
import pytest

import bevstruct as bs


def test_version_is_the_header_version():
    from pathlib import Path
    import re

    text = (Path(__file__).resolve().parents[2] / "include/bevstruct/version.hpp").read_text()
    nums = [re.search(rf"VERSION_{k} (\d+)", text).group(1) for k in ("MAJOR", "MINOR", "PATCH")]
    assert bs.__version__ == ".".join(nums)


def test_polar_round_trip_and_invariants():
    rng = np.random.default_rng(0)
    segs = rng.uniform(-10, 10, size=(500, 4))
    pol = bs.segments_to_polar(segs)
    assert (pol[:, 0] >= 0).all()
    assert (pol[:, 1] > -math.pi).all() and (pol[:, 1] <= math.pi).all()
    assert (pol[:, 2] <= pol[:, 3]).all()
    back = bs.polar_to_segments(pol)
    same = np.minimum(
        np.abs(back - segs).max(axis=1),
        np.abs(back[:, [2, 3, 0, 1]] - segs).max(axis=1),
    )
    assert same.max() < 1e-9


def test_line_through_origin_rule():
    s = bs.PolarSegment.from_endpoints([-1.0, -1.0], [2.0, 2.0])
    assert s.rho == 0.0
    assert -math.pi / 2 < s.alpha <= math.pi / 2


def test_se2_apply_and_polar_transform_agree():
    T = bs.SE2(1.0, -2.0, 0.7)
    s = bs.PolarSegment.from_endpoints([1.0, 0.0], [1.0, 3.0])
    p1, p2 = s.transformed(T).endpoints()
    q = T.apply(np.array([[1.0, 0.0], [1.0, 3.0]]))
    d = min(np.abs(np.array([p1, p2]) - q).max(), np.abs(np.array([p2, p1]) - q).max())
    assert d < 1e-9


def test_flatten_and_rasterize_a_wall():
    ys = np.linspace(-2, 2, 400, dtype=np.float32)
    wall = np.stack([np.full_like(ys, 3.0), ys, np.zeros_like(ys)], axis=1)
    floor = wall.copy()
    floor[:, 2] = -1.0
    fl = bs.Flattener(bs.FlattenConfig())
    pts = fl.flatten_points(np.concatenate([wall, floor]))
    assert pts.shape == (400, 2) and pts.dtype == np.float32
    cfg = bs.RasterizeConfig()
    cfg.grid = bs.BevGrid(0.02, 512, 512)
    img = bs.Rasterizer(cfg).rasterize(pts)
    assert img.shape == (512, 512) and img.dtype == np.uint8
    assert set(np.unique(img)) <= {0, bs.OCCUPIED}
    x, y, w, h = bs.occupied_bounds(img)
    # Wall at x = 3 m → row 256 - 150 = 106; y in [-2, 2] → cols 156..356.
    assert (y, h) == (106, 1)
    assert abs(x - 156) <= 1 and abs(w - 201) <= 1
    uv = cfg.grid.metric_to_pixel(np.array([[3.0, 0.0]]))
    assert np.allclose(uv, [[256, 106]])
    assert np.allclose(cfg.grid.pixel_to_metric(uv), [[3.0, 0.0]])


def test_flatten_accepts_float64_strided_and_wide_arrays():
    rng = np.random.default_rng(1)
    cloud = rng.uniform(-5, 5, size=(1000, 4))  # float64, x y z intensity
    fl = bs.Flattener()
    a = fl.flatten_points(cloud)
    b = fl.flatten_points(np.ascontiguousarray(cloud[:, :3], dtype=np.float32))
    c = fl.flatten_points(cloud[:, :3])  # strided view
    assert np.array_equal(a, b) and np.array_equal(b, c)


def test_range_image_through_beam_tables():
    model = bs.SensorModel.uniform(32, 256, math.radians(-20), math.radians(20))
    lut = bs.BeamLut(model)
    rng_img = np.full((32, 256), 4.0, dtype=np.float32)
    pts = bs.Flattener().flatten_range_image(lut, rng_img)
    r = np.hypot(pts[:, 0], pts[:, 1])
    assert len(pts) > 0 and np.all(r <= 4.0 + 1e-5)
    mm = (rng_img * 1000).astype(np.uint16)
    pts_mm = bs.Flattener().flatten_range_image(lut, mm, range_scale=1e-3)
    assert np.allclose(np.sort(pts_mm, axis=0), np.sort(pts, axis=0), atol=1e-4)
    xyz = bs.unproject_range_image(lut, rng_img)
    assert xyz.shape == (32 * 256, 3)


def test_real_ouster_metadata(shared_data):
    m = bs.SensorModel.from_ouster_json(str(shared_data / "ouster" / "OS-1-32-G_v2.1.1_1024x10.json"))
    assert m.rows == 32 and m.columns == 1024


@pytest.mark.parametrize(
    "bad, exc, words",
    [
        (np.array([[0.0, 0.0, np.nan]]), ValueError, "not finite"),
        (np.array([[np.inf, 0.0, 0.0]]), ValueError, "not finite"),
        (np.zeros((10, 2)), ValueError, "shape"),
        (np.zeros(10), ValueError, "shape"),
        (np.zeros((10, 3), dtype=np.int32), TypeError, "dtype"),
        ("not an array", TypeError, "dtype"),
    ],
)
def test_flatten_bad_input(bad, exc, words):
    with pytest.raises(exc, match=words):
        bs.Flattener().flatten_points(bad)


def test_empty_cloud_gives_empty_result():
    assert bs.Flattener().flatten_points(np.zeros((0, 3), np.float32)).shape == (0, 2)


def test_bad_parameters_name_the_argument():
    with pytest.raises(ValueError, match="resolution_m_per_px"):
        bs.BevGrid(0.0, 10, 10)
    with pytest.raises(ValueError, match="width_px"):
        bs.BevGrid(0.02, 0, 10)
    with pytest.raises(ValueError, match="height_px"):
        bs.BevGrid(0.02, 10, 20000)
    cfg = bs.FlattenConfig()
    cfg.z_min_m, cfg.z_max_m = 1.0, 0.0
    with pytest.raises(ValueError, match="z_min_m"):
        bs.Flattener(cfg)
    lut = bs.BeamLut(bs.SensorModel.uniform(16, 64, -0.2, 0.2))
    with pytest.raises(ValueError, match="rows"):
        bs.Flattener().flatten_range_image(lut, np.ones((15, 64), np.float32))
    with pytest.raises(TypeError, match="dtype"):
        bs.Flattener().flatten_range_image(lut, np.ones((16, 64), np.int8))
