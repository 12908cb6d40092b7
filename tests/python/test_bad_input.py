"""Bad-input matrix: every row is a bad input and the clear error it
must raise (exception type + a word naming the argument), or the correct empty
result. Nothing may crash or hang; every row runs in well under a second except
the 10^7-point row (one flatten call). The list is mirrored in RELIABILITY.md."""
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

import bevstruct._core as c
from bevstruct.datasets import DatasetError, kitti, pcd

RNG = np.random.default_rng(11)
CLOUD = RNG.uniform(-6, 6, (2000, 3)).astype(np.float32)
CLOUD[:, 2] = RNG.uniform(0.1, 1.5, 2000)


def _with(a, i, v):
    a = a.copy()
    a.flat[i] = v
    return a


# (row name, points, pose, expected exception or None, word the message must contain)
PROCESS_ROWS = [
    ("nan point", _with(CLOUD, 31, np.nan), None, ValueError, "not finite"),
    ("inf point", _with(CLOUD, 31, np.inf), None, ValueError, "not finite"),
    ("-inf point", _with(CLOUD, 0, -np.inf), None, ValueError, "not finite"),
    ("nan 2d scan", _with(CLOUD[:, :2].copy(), 5, np.nan), None, ValueError, "not finite"),
    ("int dtype", CLOUD.astype(np.int32), None, TypeError, "points"),
    ("string dtype", np.array([["a", "b", "c"]]), None, TypeError, "points"),
    ("object dtype", np.array([[None, 1, 2]], dtype=object), None, TypeError, "points"),
    ("1-D array", CLOUD.ravel(), None, ValueError, "points"),
    ("3-D array", CLOUD[None], None, ValueError, "points"),
    ("one column", CLOUD[:, :1], None, ValueError, "points"),
    ("pose nan (x y yaw)", CLOUD, (np.nan, 0.0, 0.0), ValueError, "finite"),
    ("pose nan yaw", CLOUD, (0.0, 0.0, np.nan), ValueError, "finite"),
    ("pose 4x4 nan", CLOUD, _with(np.eye(4), 3, np.nan), ValueError, "T_map_sensor"),
    ("pose 4x4 inf", CLOUD, _with(np.eye(4), 0, np.inf), ValueError, "T_map_sensor"),
    ("pose wrong shape", CLOUD, np.eye(5), ValueError, "pose"),
    ("pose wrong type", CLOUD, "identity", TypeError, "pose"),
    ("pose list of strings", CLOUD, ["a", "b", "c"], TypeError, "pose"),
    # correct empty results
    ("empty cloud", np.zeros((0, 3), np.float32), None, None, ""),
    ("empty 2d scan", np.zeros((0, 2), np.float32), None, None, ""),
    ("one point", CLOUD[:1].copy(), None, None, ""),
    ("all points at one location", np.tile(np.float32([[1.0, 1.0, 0.5]]), (5000, 1)), None, None, ""),
    ("points at 1e9 m", np.full((500, 3), [1e9, -1e9, 0.5], np.float32), None, None, ""),
    ("pose at 1e9 m", CLOUD, (1e9, -1e9, 0.3), None, ""),
    ("pose beyond 1e9 m", CLOUD, (1e23, 0.0, 0.0), ValueError, "1e9"),
]


@pytest.mark.parametrize("name,points,pose,exc,word", PROCESS_ROWS, ids=[r[0] for r in PROCESS_ROWS])
def test_pipeline_process_row(name, points, pose, exc, word):
    p = c.Pipeline()
    if exc is None:
        r = p.process(points, pose)
        assert r.points_in == len(points)
        if name != "pose at 1e9 m":
            assert r.walls.shape == (0, 4) and r.columns.shape == (0, 3)
        assert p.map().walls is not None  # the map stays readable
        p.map_json()
        return
    with pytest.raises(exc) as ei:
        p.process(points, pose)
    assert word in str(ei.value), str(ei.value)
    # A refused frame leaves the pipeline usable and the map untouched.
    p.process(CLOUD)
    assert p.frames == 1


def test_far_points_with_huge_range_limit():
    """Points at 1e9 m with max_range_m = 1e12: they fall outside the BEV grid, no overflow."""
    cfg = c.PipelineConfig()
    f = cfg.flatten
    f.max_range_m = 1e12
    cfg.flatten = f
    p = c.Pipeline(cfg)
    assert p.process(np.full((100, 3), [1e9, 1e9, 0.5], np.float32)).walls.shape == (0, 4)
    assert p.process(np.full((100, 2), -1e9, np.float32)).walls.shape == (0, 4)


def test_strided_arrays_match_contiguous():
    wide = np.zeros((len(CLOUD), 7), np.float64)
    wide[:, 0:3] = CLOUD
    strided = wide[:, 0:3]  # float64, row stride 56 bytes
    assert not strided.flags["C_CONTIGUOUS"]
    every_other = np.repeat(CLOUD, 2, axis=0)[::2]  # float32, row stride 24
    fortran = np.asfortranarray(CLOUD)
    ref = c.Pipeline().process(CLOUD)
    for arr in (strided, every_other, fortran, CLOUD[:, ::-1][:, ::-1]):
        r = c.Pipeline().process(arr)
        np.testing.assert_array_equal(r.walls, ref.walls)
        np.testing.assert_array_equal(r.columns, ref.columns)
        assert r.points_2d == ref.points_2d
    fl = c.Flattener(c.FlattenConfig())
    np.testing.assert_array_equal(fl.flatten_points(strided), fl.flatten_points(CLOUD))


def test_ten_million_points_one_flatten_call():
    n = 10_000_000
    pts = np.empty((n, 3), np.float32)
    pts[:, 0] = np.tile(np.linspace(-8, 8, 1000, dtype=np.float32), n // 1000)
    pts[:, 1] = 3.0
    pts[:, 2] = 0.5
    out = c.Flattener(c.FlattenConfig()).flatten_points(pts)
    assert out.dtype == np.float32 and out.shape[1] == 2 and 0 < len(out) <= n
    assert np.isfinite(out).all()


# ---------------------------------------------------------------- range images / beam tables
LUT = c.BeamLut(c.SensorModel.uniform(16, 512, -0.26, 0.26))


def test_beam_table_mismatch():
    fl = c.Flattener(c.FlattenConfig())
    with pytest.raises(ValueError, match="beam"):
        fl.flatten_range_image(LUT, np.ones((32, 512), np.float32))
    with pytest.raises(ValueError, match="beam table"):
        c.unproject_range_image(LUT, np.ones((16, 100), np.float32))


def test_range_image_nan_and_negative_are_no_returns():
    for v in (np.nan, -1.0, 0.0):
        assert c.unproject_range_image(LUT, np.full((16, 512), v, np.float32)).shape == (0, 3)


@pytest.mark.parametrize("rows,cols,word", [(0, 512, "rows"), (-3, 512, "rows"), (16, 0, "columns"), (16, -5, "columns")])
def test_sensor_model_zero_or_negative(rows, cols, word):
    with pytest.raises(ValueError, match=word):
        c.SensorModel.uniform(rows, cols, -0.26, 0.26)


# ---------------------------------------------------------------- zero / negative / NaN parameters
CONFIG_ROWS = [
    ("flatten", "max_range_m", -1.0), ("flatten", "max_range_m", 0.0), ("flatten", "z_min_m", np.nan),
    ("flatten", "vertical_cell_m", 0.0), ("flatten", "min_range_m", -1.0), ("flatten", "z_max_m", np.inf),
    ("bev", "dilation_px", -1),
]


@pytest.mark.parametrize("stage,field,value", CONFIG_ROWS, ids=[f"{r[0]}.{r[1]}={r[2]}" for r in CONFIG_ROWS])
def test_bad_config_names_the_field(stage, field, value):
    cfg = c.PipelineConfig()
    sub = getattr(cfg, stage)
    setattr(sub, field, value)
    setattr(cfg, stage, sub)
    with pytest.raises(ValueError, match=field):
        c.Pipeline(cfg)


def test_bev_grid_zero_resolution():
    with pytest.raises(ValueError):
        c.BevGrid(0.0, 100, 100)
    with pytest.raises(ValueError):
        c.BevGrid(0.02, -1, 100)


def test_unknown_detector_name():
    cfg = c.PipelineConfig()
    with pytest.raises((ValueError, TypeError), match="detector"):
        cfg.detector = "nonsense"


# ---------------------------------------------------------------- files
MAP_HEAD = '{"frame": "map", "units": "m", '


@pytest.mark.parametrize("name,text,word", [
    ("wall at 1e23 m", MAP_HEAD + '"walls": [{"id": 1, "p1": [1e23, 0], "p2": [1e23, 1]}], "columns": [], "rooms": []}',
     "walls[0]"),
    ("negative column radius", MAP_HEAD + '"walls": [], "columns": [{"id": 2, "center": [0, 0], "radius": -1}], "rooms": []}',
     "radius"),
    ("room vertex at 2e9 m", MAP_HEAD + '"walls": [], "columns": [], "rooms": [{"id": 1, "polygon": [[0, 0], [2e9, 0], [0, 1]]}]}',
     "polygon"),
    ("truncated map.json", MAP_HEAD + '"walls": [', "map.json"),
    ("room wall id 1e300 (a float)", MAP_HEAD + '"walls": [], "columns": [], "rooms": [{"id": 1, "polygon": [], "walls": [1e300]}]}',
     "must be an integer"),
    ("room id beyond the int range", MAP_HEAD + '"walls": [], "columns": [], "rooms": [{"id": 4294967297, "polygon": []}]}',
     "outside the int range"),
])
def test_bad_map_json(name, text, word):
    with pytest.raises(RuntimeError, match=word.replace("[", r"\[").replace("]", r"\]")):
        c.StructuralMap.from_json(text)


def test_truncated_kitti_bin(tmp_path):
    a = RNG.random((100, 4)).astype(np.float32)
    raw = a.tobytes()
    # 1586 bytes = 396.5 floats: a trailing partial float must not be dropped silently.
    for cut in (2, 14, 16 + 2):
        (tmp_path / "t.bin").write_bytes(raw[:-cut])
        with pytest.raises(DatasetError, match="truncated"):
            kitti.read_kitti_bin(tmp_path / "t.bin")
    (tmp_path / "e.bin").write_bytes(b"")
    assert kitti.read_kitti_bin(tmp_path / "e.bin").shape == (0, 4)
    with pytest.raises(FileNotFoundError):
        kitti.read_kitti_bin(tmp_path / "missing.bin")


def _pcd_bytes(tmp_path, data):
    pcd.write_pcd(tmp_path / "a.pcd", CLOUD[:100], data=data)
    return (tmp_path / "a.pcd").read_bytes()


PCD_ROWS = [
    ("truncated binary", "binary", lambda b: b[:-10], "truncated"),
    ("truncated compressed", "binary_compressed", lambda b: b[:-20], "truncated"),
    ("truncated ascii", "ascii", lambda b: b[:-30], "ascii"),
    ("POINTS not a number", "binary", lambda b: b.replace(b"POINTS 100", b"POINTS abc"), "POINTS"),
    ("negative WIDTH", "binary", lambda b: b.replace(b"WIDTH 100", b"WIDTH -5"), "WIDTH"),
    ("WIDTH x HEIGHT != POINTS", "binary", lambda b: b.replace(b"WIDTH 100", b"WIDTH 7"), "POINTS"),
    ("SIZE list too short", "binary", lambda b: b.replace(b"SIZE 4 4 4", b"SIZE 4 4"), "SIZE"),
    ("COUNT zero", "binary", lambda b: b.replace(b"COUNT 1 1 1", b"COUNT 0 1 1"), "COUNT"),
    ("unknown TYPE", "binary", lambda b: b.replace(b"TYPE F F F", b"TYPE Q Q Q"), "type"),
    ("unknown DATA", "binary", lambda b: b.replace(b"DATA binary", b"DATA weird"), "DATA"),
    ("absurd POINTS", "binary", lambda b: b.replace(b"POINTS 100", b"POINTS 99999999999").replace(b"WIDTH 100", b"WIDTH 99999999999"), "truncated"),
    ("header without DATA", "binary", lambda b: b.split(b"DATA")[0], "DATA"),
    ("binary garbage", "binary", lambda b: b"\x00\xff" * 50, "PCD"),
]


@pytest.mark.parametrize("name,data,mutate,word", PCD_ROWS, ids=[r[0] for r in PCD_ROWS])
def test_corrupt_pcd(tmp_path, name, data, mutate, word):
    bad = mutate(_pcd_bytes(tmp_path, data))
    (tmp_path / "c.pcd").write_bytes(bad)
    with pytest.raises(DatasetError, match=word):
        pcd.read_pcd(tmp_path / "c.pcd")


# ---------------------------------------------------------------- ONNX models
def _yolo_pipeline(model_path):
    cfg = c.PipelineConfig()
    cfg.detector = "yolo"
    y = cfg.yolo
    y.model_path = str(model_path)
    y.input_px = 64
    cfg.yolo = y
    return c.Pipeline(cfg)


def test_missing_onnx_model(tmp_path):
    with pytest.raises(RuntimeError, match="not found"):
        _yolo_pipeline(tmp_path / "nope.onnx")


@pytest.mark.parametrize("content", [b"", b"garbage" * 10, b"\x08\x07" + os.urandom(200)], ids=["empty", "text", "random"])
def test_corrupt_onnx_model(tmp_path, content):
    (tmp_path / "bad.onnx").write_bytes(content)
    with pytest.raises(RuntimeError, match="model"):
        _yolo_pipeline(tmp_path / "bad.onnx")
        c.Pipeline  # pragma: no cover


def _tiny_onnx(path, out_rows):
    """(1, 1, 64, 64) -> 1x1 conv to out_rows channels -> (1, out_rows, 84)."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper
    w = numpy_helper.from_array(np.full((out_rows, 1, 1, 1), 0.01, np.float32), "w")
    shape = numpy_helper.from_array(np.array([1, out_rows, -1], np.int64), "shape")
    # 84 anchors = (64/8)² + (64/16)² + (64/32)², what a 64-px YOLO head gives.
    consts = [numpy_helper.from_array(np.array([v], np.int64), n) for n, v in (("s0", 0), ("s1", 84), ("ax", 2))]
    g = helper.make_graph(
        [helper.make_node("Conv", ["images", "w"], ["y"], kernel_shape=[1, 1]),
         helper.make_node("Reshape", ["y", "shape"], ["r"]),
         helper.make_node("Slice", ["r", "s0", "s1", "ax"], ["output0"])],
        "tiny", [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 1, 64, 64])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, out_rows, 84])], [w, shape] + consts)
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)])
    m.ir_version = 8
    onnx.save(m, str(path))


def test_onnx_wrong_output_layout(tmp_path):
    _tiny_onnx(tmp_path / "wrong.onnx", out_rows=3)  # expected 4 + nc + 1 = 7 rows
    with pytest.raises(RuntimeError, match="rows|expected"):
        p = _yolo_pipeline(tmp_path / "wrong.onnx")
        p.process(CLOUD)


def test_onnx_right_layout_runs(tmp_path):
    """The control row: the same tiny model with 7 rows loads and runs (scores 0.01 < conf)."""
    _tiny_onnx(tmp_path / "ok.onnx", out_rows=7)
    r = _yolo_pipeline(tmp_path / "ok.onnx").process(CLOUD)
    assert r.walls.shape == (0, 4)


@pytest.mark.parametrize("shape", [(1, 3, 10), (2, 7, 10), (7,), (1, 7, 0)])
def test_decoder_wrong_tensor(shape):
    t = np.zeros(shape, np.float32)
    if shape == (1, 7, 0):
        assert c.decode_obb_output(t).shape == (0, 7)
        return
    with pytest.raises((RuntimeError, ValueError), match="output"):
        c.decode_obb_output(t)


def test_decoder_nan_tensor_gives_no_boxes():
    assert c.decode_obb_output(np.full((1, 7, 10), np.nan, np.float32)).shape == (0, 7)
    t = np.zeros((1, 7, 10), np.float32)
    t[0, 4] = 0.9  # confident, but the box is degenerate (w = h = 0)
    t[0, 0, 3] = np.inf
    out = c.decode_obb_output(t)
    assert np.isfinite(out).all()


@pytest.mark.parametrize("walls, points, exc, word", [
    (np.zeros((1, 4), np.int64), np.zeros((3, 2)), TypeError, "float32 or float64"),
    (np.zeros((1, 3)), np.zeros((3, 2)), ValueError, "walls: expected shape (N, 4)"),
    (np.zeros((1, 4)), np.zeros((3, 3)), ValueError, "points: expected shape (N, 2)"),
    (np.array([[0.0, 0.0, np.inf, 0.0]]), np.zeros((3, 2)), ValueError, "wall 0 has a non-finite end"),
    (np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([[0.0, 0.0], [np.nan, 0.0]]), ValueError, "point 1 is not finite"),
])
def test_refine_walls_bad_input(walls, points, exc, word):
    with pytest.raises(exc, match=word.replace("(", r"\(").replace(")", r"\)")):
        c.refine_walls(walls, points)
