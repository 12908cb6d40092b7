"""An Ultralytics OBB model drops into bevstruct's runner: an untrained model
built from Ultralytics' own yaml (no weights are downloaded) is exported to
ONNX offline; the runner loads it, runs it as Ultralytics does and decodes its
output layout as Ultralytics reads it."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from bevstruct import _core

if importlib.util.find_spec("ultralytics") is None or importlib.util.find_spec("onnxruntime") is None:
    pytest.skip("the Ultralytics peer needs ultralytics and onnxruntime (pip install 'bevstruct[peer,ort]')",
                allow_module_level=True)
torch = pytest.importorskip("torch")

from bevstruct.train import ultralytics_peer as peer  # noqa: E402

FIX = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "yolo"
S = 320


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    work = tmp_path_factory.mktemp("ultralytics")
    torch.manual_seed(0)
    model = peer.build("yolo11n-obb", 2, work)
    # Untrained, every box is the same square. As a stand-in for trained
    # weights, the box and angle biases make every anchor predict a long box
    # (distances of ~8 strides along, ~1 across) turned by about 0.5 rad, as a
    # wall's box is; the layout and the rest of the network are unchanged.
    head = model.model.model[-1]
    bins = torch.arange(head.reg_max, dtype=torch.float32)
    with torch.no_grad():
        for box, ang in zip(head.cv2, head.cv4):
            box[-1].bias.copy_(torch.cat([-0.5 * (bins - t) ** 2 for t in (8.0, 1.0, 8.0, 1.0)]))  # l t r b
            ang[-1].bias.fill_(0.3)
    onnx = peer.export_onnx(model, work / "peer.onnx", S)
    return model, onnx, work


def _frame():
    from PIL import Image

    d = json.loads((FIX / "frame_000.json").read_text())
    bev = np.asarray(Image.open(FIX / d["image"]).convert("L"))
    return bev, _core.BevGrid(d["resolution_m_per_px"], bev.shape[1], bev.shape[0], d["sensor_col_px"],
                              d["sensor_row_px"])


def test_export_is_offline_and_keeps_ultralytics_settings_in_the_work_dir(exported):
    import os

    _, onnx, work = exported
    assert onnx.is_file() and onnx.stat().st_size > 100_000
    assert os.environ["YOLO_OFFLINE"] == "1" and os.environ["YOLO_AUTOINSTALL"] == "false"
    assert Path(os.environ["YOLO_CONFIG_DIR"]) == work / "config"
    from ultralytics.utils import SETTINGS

    assert SETTINGS["sync"] is False


def test_runner_runs_the_export_as_ultralytics_does(exported):
    model, onnx, _ = exported
    cfg = peer.runner_config(onnx, S, crop_half_extent_m=8.0)
    det = _core.YoloObbDetector(cfg)  # the load checks the layout: [1, 4 + 2 + 1, 2100]
    assert det.backend.startswith("onnxruntime")
    bev, grid = _frame()
    x = det.preprocess(bev, grid)
    raw = det.infer(x)
    assert raw.shape == (1, 7, 2100)
    net = model.model.float().eval()
    with torch.no_grad():
        ref = net(torch.from_numpy(x)[None, None].repeat(1, 3, 1, 1))[0].numpy()
    np.testing.assert_allclose(raw, ref, rtol=1e-3, atol=1e-3)


def test_runner_decodes_the_layout_as_ultralytics_reads_it(exported):
    from ultralytics.utils import nms, ops

    _, onnx, _ = exported
    cfg = peer.runner_config(onnx, S, crop_half_extent_m=8.0)
    det = _core.YoloObbDetector(cfg)
    bev, grid = _frame()
    raw = det.infer(det.preprocess(bev, grid))
    # Every anchor, read by both (no threshold, no suppression on either side).
    ours = _core.decode_obb_output(raw, 2, 0.0, 10_000)
    theirs = nms.non_max_suppression(torch.from_numpy(raw), conf_thres=0.0, iou_thres=1.0, rotated=True,
                                     max_det=10_000, nc=2)[0].numpy()  # x y w h conf cls angle
    assert len(ours) == len(theirs) == raw.shape[2]
    ours = ours[np.lexsort(ours[:, [4, 3, 2, 1, 0]].T)]
    theirs = theirs[np.lexsort(theirs[:, [6, 3, 2, 1, 0]].T)]
    np.testing.assert_allclose(ours[:, :4], theirs[:, :4], rtol=1e-6)
    np.testing.assert_allclose(ours[:, 4], theirs[:, 6], rtol=1e-6)  # angle
    np.testing.assert_allclose(ours[:, 5], theirs[:, 4], rtol=1e-6)  # score
    np.testing.assert_array_equal(ours[:, 6], theirs[:, 5])  # class

    # The walls the runner reports are the long axes of Ultralytics' own box corners.
    cfg.conf_threshold = float(ours[:, 5].min()) * 0.5  # every anchor
    cfg.wall_class, cfg.column_class = int(np.bincount(ours[:, 6].astype(int), minlength=2).argmax()), -1
    det = _core.YoloObbDetector(cfg)
    out = det.run(image=bev, grid=grid)
    boxes = det.boxes()
    walls = boxes[boxes[:, 6] == cfg.wall_class]
    assert len(walls) == len(out["walls"]) > 0
    corners = ops.xywhr2xyxyxyxy(torch.from_numpy(walls[:, [0, 1, 2, 3, 4]].astype(np.float64))).numpy()
    x0, y0, side, _ = out["crop"]
    s = side / S
    for c, seg in zip(corners, out["walls"].reshape(-1, 2, 2)):
        edges = [(c[k], c[(k + 1) % 4]) for k in range(4)]
        short = sorted(edges, key=lambda e: np.linalg.norm(e[1] - e[0]))[:2]
        ends_px = np.array([(a + b) / 2 for a, b in short])  # input px, edge coordinates
        ends_m = grid.pixel_to_metric(np.c_[x0 + ends_px[:, 0] * s - 0.5, y0 + ends_px[:, 1] * s - 0.5])
        d = min(np.abs(ends_m - seg).max(), np.abs(ends_m[::-1] - seg).max())
        assert d < 1e-3 * max(1.0, float(np.linalg.norm(seg[1] - seg[0])))


def test_model_yaml_rejects_unknown_archs_and_class_counts(tmp_path):
    with pytest.raises(ValueError, match="arch"):
        peer.model_yaml("yolo-nano-obb", 2, tmp_path)
    with pytest.raises(ValueError, match="nc"):
        peer.model_yaml("yolo11n-obb", 0, tmp_path)
