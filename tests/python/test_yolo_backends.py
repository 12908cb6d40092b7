"""YOLO-OBB inference backends: OpenCV DNN, and ONNX Runtime (C++ where the
build links it, else the onnxruntime package through the binding). The
default picks ONNX Runtime where there is one, and says so; both backends give
the same detections on the bundled frames."""
import json
from pathlib import Path

import numpy as np
import pytest
from bevstruct import _core, resources

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "tests" / "fixtures" / "yolo"
ort = pytest.importorskip("onnxruntime")


def _frames():
    from PIL import Image

    for j in sorted(FIX.glob("frame_*.json")):
        d = json.loads(j.read_text())
        bev = np.asarray(Image.open(FIX / d["image"]).convert("L"))
        yield bev, _core.BevGrid(d["resolution_m_per_px"], bev.shape[1], bev.shape[0], d["sensor_col_px"],
                                 d["sensor_row_px"])


def _detector(backend, model=None):
    cfg = _core.YoloObbConfig()
    cfg.model_path = str(model or resources.model_path())
    cfg.backend = backend
    return _core.YoloObbDetector(cfg)


def test_auto_picks_onnx_runtime_and_says_why():
    det = _detector("auto")
    assert det.backend.startswith("onnxruntime")
    assert det.backend_reason.startswith("auto:")
    assert _detector("opencv-dnn").backend == "opencv-dnn"
    with pytest.raises(ValueError, match="YoloObbConfig.backend"):
        _detector("tensorrt")


def test_both_backends_give_the_same_detections_on_the_bundled_frames():
    a, b = _detector("onnxruntime"), _detector("opencv-dnn")
    n = 0
    for bev, g in _frames():
        ra, rb = a.run(image=bev, grid=g), b.run(image=bev, grid=g)
        assert ra["walls"].shape == rb["walls"].shape
        np.testing.assert_allclose(ra["walls"], rb["walls"], atol=1e-3)
        np.testing.assert_allclose(ra["wall_scores"], rb["wall_scores"], atol=1e-3)
        np.testing.assert_allclose(ra["columns"], rb["columns"], atol=1e-3)
        n += len(ra["walls"])
        # The raw tensors agree too, on the runner's own input.
        x = a.preprocess(bev, g)
        np.testing.assert_allclose(a.infer(x), b.infer(x), atol=1e-3, rtol=1e-3)
    assert n >= 15  # the bundled frames hold 24 walls


def test_the_pipeline_reports_its_backend():
    cfg = _core.PipelineConfig()
    cfg.detector = "yolo"
    cfg.yolo.model_path = str(resources.model_path())
    p = _core.Pipeline(cfg)
    assert p.detector_backend.startswith("onnxruntime")
    assert "auto" in p.detector_backend_reason
    cfg.yolo.backend = "opencv-dnn"
    assert _core.Pipeline(cfg).detector_backend == "opencv-dnn"
    cfg.detector = "hough"
    assert _core.Pipeline(cfg).detector_backend == ""


def test_onnx_runtime_rejects_a_corrupt_model_and_a_wrong_input_size(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x00garbage\x01\x02")
    with pytest.raises(RuntimeError, match="onnxruntime|ONNX Runtime"):
        _detector("onnxruntime", bad)
    cfg = _core.YoloObbConfig()
    cfg.model_path = str(resources.model_path())
    cfg.backend = "onnxruntime"
    cfg.input_px = 256  # the shipped model was exported at 640
    with pytest.raises(RuntimeError):
        _core.YoloObbDetector(cfg)
    cfg.input_px = 640
    cfg.threads = 0
    with pytest.raises(ValueError, match="threads"):
        _core.YoloObbDetector(cfg)


def test_int8_quantization_keeps_the_layout_and_runs_on_onnx_runtime(tmp_path):
    from bevstruct.train import quantize

    pytest.importorskip("onnx")
    model = resources.model_path()
    imgs = quantize.calibration_images(tmp_path, 4, 640, 16.0, seed=7)
    assert len(imgs) == 4
    out = quantize.quantize(model, tmp_path / "int8.onnx", imgs)
    q, f = _detector("onnxruntime", out), _detector("onnxruntime")
    bev, g = next(_frames())
    x = f.preprocess(bev, g)
    a, b = f.infer(x), q.infer(x)
    assert a.shape == b.shape
    # Only the convolutions are quantized: the boxes and scores stay near fp32.
    assert np.abs(a[0, 4:6] - b[0, 4:6]).max() < 0.3
    hit = a[0, 4:6].max(axis=0) > 0.4  # the anchors that detect something in fp32
    assert hit.sum() > 10
    assert np.median(np.abs(a[0, :2, hit] - b[0, :2, hit])) < 2.0  # their box centres [input px]
    with pytest.raises(ValueError, match="no calibration images"):
        quantize.quantize(model, tmp_path / "x.onnx", [])
