"""YOLO-OBB: the C++ runner through bevstruct._core, the ONNX export (OpenCV 4.6
vs PyTorch), the shipped model on the bundled frames, and the training code."""
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import bevstruct
from bevstruct import _core, resources

ROOT = Path(__file__).resolve().parents[2]
MODEL = resources.model_path()  # the model shipped in the package
FIX = ROOT / "tests" / "fixtures" / "yolo"

torch = pytest.importorskip("torch")
torch.set_num_threads(2)

from bevstruct.train import loss as L  # noqa: E402
from bevstruct.train import metrics as M  # noqa: E402
from bevstruct.train.model import SIZES, ObbNet, export_onnx  # noqa: E402



def _output(boxes, nc=2, n=32):
    out = np.zeros((1, 4 + nc + 1, n), np.float32)
    for i, (cx, cy, w, h, a, s, c) in enumerate(boxes):
        out[0, :4, i] = (cx, cy, w, h)
        out[0, 4:4 + nc, i] = 0.01
        out[0, 4 + c, i] = s
        out[0, 4 + nc, i] = a
    return out


def test_decode_hand_made_tensor_both_classes_and_wrap():
    boxes = [(50, 60, 100, 3, -math.pi / 4, 0.9, 0), (50, 60, 100, 3, 3 * math.pi / 4 - 1e-4, 0.8, 0),
             (200, 20, 12, 12, 0.0, 0.7, 1), (10, 10, 5, 5, 0.0, 0.1, 1)]
    got = _core.decode_obb_output(_output(boxes), 2, 0.25)
    assert got.shape == (3, 7)
    got = got[np.argsort(-got[:, 5])]
    np.testing.assert_allclose(got[:, :5], np.array([b[:5] for b in boxes[:3]], np.float32), rtol=1e-6)
    assert list(got[:, 6]) == [0, 0, 1]
    # θ and θ + π − ε are the same box: NMS keeps one.
    kept = _core.rotated_nms(got, 0.45, 6.0, 100)
    assert len(kept) == 2
    with pytest.raises(RuntimeError, match="4 \\+ nc \\+ 1"):
        _core.decode_obb_output(np.zeros((1, 6, 10), np.float32), 2, 0.25)


def test_nms_keeps_one_of_overlapping_duplicates_python_and_cpp_agree():
    rng = np.random.default_rng(0)
    base = np.array([[100, 100, 80, 4, 0.3], [200, 200, 60, 3, 1.2], [150, 60, 10, 10, 0.0]], np.float32)
    rows = []
    for k, b in enumerate(base):
        for j in range(4):  # jittered duplicates
            d = b + np.array([rng.normal(0, 0.7), rng.normal(0, 0.7), rng.normal(0, 2), 0, rng.normal(0, 0.01)])
            rows.append([*d, 0.9 - 0.1 * j - 0.01 * k, 0 if k < 2 else 1])
    rows = np.array(rows, np.float32)
    kept = _core.rotated_nms(rows, 0.45, 6.0, 100)
    assert len(kept) == 3
    py = M.nms_rotated(rows[:, :5].astype(float), rows[:, 5].astype(float), 0.45, 6.0)
    # Python NMS is class-agnostic here; the three objects do not overlap.
    assert len(py) == 3


def test_rotated_iou_against_monte_carlo_oracle():
    rng = np.random.default_rng(1)
    for _ in range(20):
        b1 = [rng.uniform(40, 60), rng.uniform(40, 60), rng.uniform(5, 40), rng.uniform(2, 20), rng.uniform(-3, 3)]
        b2 = [b1[0] + rng.normal(0, 5), b1[1] + rng.normal(0, 5), rng.uniform(5, 40), rng.uniform(2, 20),
              rng.uniform(-3, 3)]
        pts = rng.uniform(0, 100, (200000, 2))

        def inside(b):
            c, s = math.cos(b[4]), math.sin(b[4])
            d = pts - b[:2]
            return (np.abs(d[:, 0] * c + d[:, 1] * s) <= b[2] / 2) & (np.abs(-d[:, 0] * s + d[:, 1] * c) <= b[3] / 2)

        i1, i2 = inside(np.array(b1)), inside(np.array(b2))
        mc = (i1 & i2).sum() / max((i1 | i2).sum(), 1)
        assert abs(M.rotated_iou(b1, b2) - mc) < 0.03


def test_probiou_invariances_and_assignment_covers_every_box():
    b = torch.tensor([[50.0, 60.0, 80.0, 3.0, 0.4]])
    same = torch.tensor([[50.0, 60.0, 3.0, 80.0, 0.4 + math.pi / 2]])
    flip = torch.tensor([[50.0, 60.0, 80.0, 3.0, 0.4 + math.pi]])
    assert float(L.probiou(b, b)) > 0.999
    # Invariant up to float32 noise (the Hellinger root amplifies it near 1).
    assert abs(float(L.probiou(b, same)) - 1) < 5e-3 and abs(float(L.probiou(b, flip)) - 1) < 5e-3
    assert float(L.probiou(b, b + torch.tensor([[0, 10.0, 0, 0, 0]]))) < 0.1
    r = L.regularize(torch.tensor([[0, 0, 3.0, 80.0, 0.0], [0, 0, 80.0, 3.0, 3.0]]))
    assert torch.all(r[:, 2] >= r[:, 3]) and torch.all(r[:, 4] >= -math.pi / 4) and torch.all(r[:, 4] < 3 * math.pi / 4)
    lf = L.ObbLoss(256)
    gt = L.regularize(torch.tensor([[[30.0, 40.0, 200.0, 1.0, 0.7], [128.0, 128.0, 8.0, 8.0, 0.0],
                                     [200.0, 30.0, 40.0, 2.0, 1.9]]]))
    idx, pos = L.assign(gt, torch.tensor([[0, 1, 0]]), torch.ones(1, 3, dtype=torch.bool), lf.anchors, lf.strides,
                        lf.level)
    assert set(idx[pos].tolist()) == {0, 1, 2}


def _rand_bn(m):
    g = torch.Generator().manual_seed(0)
    for mod in m.modules():
        if isinstance(mod, torch.nn.BatchNorm2d):
            mod.running_mean.uniform_(-0.1, 0.1, generator=g)
            mod.running_var.uniform_(0.5, 1.5, generator=g)
    return m


@pytest.mark.parametrize("size", ["xs", "s"])
def test_onnx_export_opset12_loads_in_opencv_and_matches_pytorch(tmp_path, size):
    torch.manual_seed(0)
    m = _rand_bn(ObbNet(SIZES[size])).eval()
    p = tmp_path / f"{size}.onnx"
    export_onnx(m, str(p), 320, opset=12)
    cfg = _core.YoloObbConfig()
    cfg.model_path = str(p)
    cfg.input_px = 320
    det = _core.YoloObbDetector(cfg)
    x = (np.random.default_rng(0).random((320, 320)) > 0.92).astype(np.float32)
    import copy

    ref = copy.deepcopy(m).set_export_size(320)(torch.from_numpy(x)[None, None]).detach().numpy()
    got = det.infer(x)
    assert got.shape == ref.shape == (1, 7, 2100)
    err = np.abs(got - ref) / np.maximum(1.0, np.abs(ref))
    assert err.max() < 1e-4


def test_errors_missing_corrupt_wrong_layout(tmp_path):
    cfg = _core.YoloObbConfig()
    cfg.model_path = str(tmp_path / "nope.onnx")
    with pytest.raises(RuntimeError, match="not found"):
        _core.YoloObbDetector(cfg)
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x00garbage\x01\x02")
    cfg.model_path = str(bad)
    with pytest.raises(RuntimeError):
        _core.YoloObbDetector(cfg)
    cfg.model_path = str(FIX / "wrong_layout.onnx")
    cfg.input_px = 320  # the size the fixture was exported at
    with pytest.raises(RuntimeError, match="Ultralytics OBB layout"):
        _core.YoloObbDetector(cfg)
    cfg.input_px = 300
    with pytest.raises(ValueError, match="input_px"):
        _core.YoloObbDetector(cfg)


def test_committed_model_wrong_input_size_and_bad_frames():
    cfg = _core.YoloObbConfig()
    cfg.model_path = str(MODEL)
    cfg.input_px = 256
    with pytest.raises(RuntimeError):
        _core.YoloObbDetector(cfg)
    cfg.input_px = 640  # the shipped model's size (the default)
    det = _core.YoloObbDetector(cfg)
    g = _core.BevGrid(0.02, 64, 64)
    with pytest.raises(ValueError, match="frame.bev"):
        det.run(image=np.zeros((32, 64), np.uint8), grid=g)
    with pytest.raises(TypeError):
        det.run(image=np.zeros((64, 64), np.float32), grid=g)


def test_preprocess_matches_the_training_transform():
    from bevstruct.train import synth

    cfg = _core.YoloObbConfig()
    cfg.model_path = str(MODEL)
    det = _core.YoloObbDetector(cfg)
    rng = np.random.default_rng(3)
    for res, w, h in ((0.02, 1024, 1024), (0.025, 700, 500), (0.05, 320, 320), (0.03, 333, 901)):
        bev = ((rng.random((h, w)) > 0.97) * 255).astype(np.uint8)
        g = _core.BevGrid(res, w, h)
        a = det.preprocess(bev, g)
        b = synth.preprocess_bev(bev, res, g.sensor_col_px, g.sensor_row_px, cfg.input_px, cfg.crop_half_extent_m)
        np.testing.assert_allclose(a, b, atol=2e-5)


def _f1(det):
    tp = fp = fn = 0
    for j in sorted(FIX.glob("frame_*.json")):
        d = json.loads(j.read_text())
        from PIL import Image

        bev = np.asarray(Image.open(FIX / d["image"]).convert("L"))
        g = _core.BevGrid(d["resolution_m_per_px"], bev.shape[1], bev.shape[0], d["sensor_col_px"], d["sensor_row_px"])
        out = det.run(image=bev, grid=g)
        used = [False] * len(d["walls"])
        for seg in out["walls"].reshape(-1, 2, 2):
            hit = next((k for k, w in enumerate(d["walls"]) if not used[k] and M.segments_match(
                seg[0], seg[1], np.array(w["p1"]), np.array(w["p2"]), w["band_m"])), -1)
            if hit >= 0:
                used[hit] = True
                tp += 1
            else:
                fp += 1
        fn += used.count(False)
    p, r = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    return 2 * p * r / max(p + r, 1e-9)


def test_shipped_model_reaches_f1_0_9_on_the_bundled_frames():
    # The shipped model measured F1 0.95 here with the default config (its MODEL_CARD.md).
    cfg = _core.YoloObbConfig()
    cfg.model_path = str(MODEL)
    assert _f1(_core.YoloObbDetector(cfg)) >= 0.9


@pytest.mark.parametrize("iou_aware", [False, True])
def test_training_step_reduces_the_loss_on_a_tiny_batch(iou_aware):
    torch.manual_seed(0)
    m = ObbNet(SIZES["xs"])
    lf = L.ObbLoss(128, iou_aware=iou_aware)
    gt = L.regularize(torch.tensor([[[40.0, 50.0, 90.0, 3.0, 0.3], [90.0, 90.0, 8.0, 8.0, 0.0]]]))
    x = torch.zeros(1, 1, 128, 128)
    for cx, cy, w, h, t in gt[0].tolist():  # draw the boxes
        c, s = math.cos(t), math.sin(t)
        for a in np.linspace(-w / 2, w / 2, 200):
            for b in np.linspace(-h / 2, h / 2, 5):
                u, v = int(cx + a * c - b * s), int(cy + a * s + b * c)
                if 0 <= u < 128 and 0 <= v < 128:
                    x[0, 0, v, u] = 1
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)
    gc, gm = torch.tensor([[0, 1]]), torch.ones(1, 2, dtype=torch.bool)
    first = first_box = None
    for _ in range(25):
        loss, parts = lf(m.raw(x), gt, gc, gm)
        first = float(loss) if first is None else first
        first_box = parts["box"] if first_box is None else first_box
        opt.zero_grad()
        loss.backward()
        opt.step()
    # Binary targets: the class loss starts high and falls fast. IoU-aware targets start
    # near 0 (the first boxes fit badly) and rise as the boxes fit, so the total falls
    # less; the box loss must fall in both.
    assert float(loss) < (0.7 if not iou_aware else 0.85) * first
    assert parts["box"] < 0.8 * first_box


def test_own_generator_labels_line_up_with_the_image():
    from bevstruct.train import synth

    fr = synth.render_frame(3, synth.SynthConfig())
    img = fr["input"]
    assert img.shape == (320, 320) and fr["labels"]
    # Ink is far denser inside the wall boxes than outside them.
    v, u = np.mgrid[0:320, 0:320] + 0.5
    mask = np.zeros_like(img, bool)
    for c, cs in fr["labels"]:
        if c != 0:
            continue
        b = L.corners_to_xywht(torch.from_numpy(cs * 320).float()).numpy()
        co, si = math.cos(b[4]), math.sin(b[4])
        du, dv = u - b[0], v - b[1]
        mask |= (np.abs(du * co + dv * si) <= b[2] / 2 + 1) & (np.abs(-du * si + dv * co) <= b[3] / 2 + 1)
    assert mask.any()
    assert img[mask].mean() > 5 * img[~mask].mean()
