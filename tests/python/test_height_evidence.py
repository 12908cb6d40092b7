"""Height evidence and the clutter test from Python: the config keys, the
map's tall / low lengths and clutter ids, map.json, and named errors.
The C++ side (oracle tests of the height cells) is tests/cpp/test_height_evidence.cpp."""
import json
import math

import numpy as np
import pytest

from bevstruct import _core
from bevstruct import config as bcfg
from bevstruct import runner

PHI_UP = 0.19635  # 11.25 deg, the OS2's highest beam


def face(x0, half_w, top):
    """Returns on the face x = x0, |y| <= half_w, of an object `top` above the sensor."""
    ys = np.arange(-half_w, half_w + 1e-9, 0.01)
    es = PHI_UP * np.arange(65) / 64.0
    y, e = np.meshgrid(ys, es)
    r = np.hypot(x0, y)
    z = r * np.tan(e)
    keep = z <= top
    return np.stack([np.full(keep.sum(), x0), y[keep], z[keep]], axis=1)


def scene():
    wall = face(12.0, 3.0, 3.0)
    box = face(8.0, 1.0, 0.5)
    shadow = (np.abs(wall[:, 1] * 8.0 / wall[:, 0]) <= 1.0) & (wall[:, 2] * 8.0 / wall[:, 0] <= 0.5)
    return np.ascontiguousarray(np.vstack([wall[~shadow], box]), dtype=np.float32)


def run(enabled):
    cfg = bcfg.load_config(None, overrides={"height.enabled": enabled, "flatten.sensor_fov_up_rad": PHI_UP,
                                            "global_.confirm_hits": 2})
    pipe = runner.make_pipeline(cfg)
    cloud = scene()
    for _ in range(6):
        pipe.process(cloud)
    return pipe


def test_low_box_is_withheld_and_the_wall_behind_it_kept():
    off, on = run(False).map(), run(True).map()
    xs_off = sorted(round(0.5 * (w.p1[0] + w.p2[0]), 1) for w in off.walls)
    xs_on = sorted(round(0.5 * (w.p1[0] + w.p2[0]), 1) for w in on.walls)
    assert 8.0 in xs_off and 12.0 in xs_off  # without the test the box face is a wall
    assert 12.0 in xs_on and 8.0 not in xs_on
    assert list(off.clutter_ids) == []
    assert len(on.clutter_ids) >= 1
    wall = next(w for w in on.walls if abs(0.5 * (w.p1[0] + w.p2[0]) - 12.0) < 0.1)
    assert wall.tall_m > 10.0 and wall.low_m == 0.0


def test_map_json_lists_clutter_and_the_evidence():
    pipe = run(True)
    doc = json.loads(pipe.map_json())
    assert doc["clutter"] == list(pipe.map().clutter_ids)
    assert all("tall" in w and "low" in w for w in doc["walls"])
    assert all(math.isfinite(w["tall"]) and w["low"] >= 0 for w in doc["walls"])


@pytest.mark.parametrize("key,value,message", [
    ("height.step_m", 0.0, "HeightEvidenceConfig.step_m"),
    ("height.z_top_m", float("nan"), "z_top_m: must be finite"),
    ("height.min_returns", -1, "min_returns"),
    ("post.clutter.max_tall_fraction", 2.0, "max_tall_fraction"),
    ("post.clutter.min_low_m", -1.0, "ClutterConfig.min_low_m"),
    ("post.clutter.memory_min_fraction", 1.5, "memory_min_fraction"),
    ("height.memory.cell_m", 0.0, "HeightMemoryConfig.cell_m"),
    ("height.memory.min_frames", 0, "HeightMemoryConfig.min_frames"),
    ("height.memory.min_below_m", -0.1, "HeightMemoryConfig.min_below_m"),
    ("height.memory.every_n_frames", 0, "HeightMemoryConfig.every_n_frames"),
    ("post.hidden.step_m", 0.0, "HiddenStretchConfig.step_m"),
    ("post.hidden.min_walls_crossed", 0, "HiddenStretchConfig.min_walls_crossed"),
])
def test_bad_values_are_named(key, value, message):
    with pytest.raises((bcfg.ConfigError, ValueError), match=message):
        bcfg.load_config(None, overrides={key: value})


def test_defaults_are_off_and_documented():
    c = _core.PipelineConfig()
    assert c.height.enabled is False
    assert not hasattr(c.post.clutter, "enabled")  # the height stage's switch is the clutter filter's
    assert "height band" in _core.HeightEvidenceConfig.z_top_m.__doc__
    # The height memory is on whenever the height test runs; its config round-trips through YAML.
    assert c.height.memory.enabled is True
    assert c.height.memory.cell_m == pytest.approx(0.10)
    cfg = bcfg.load_config(None, overrides={"height.memory.min_frames": 3,
                                            "height.memory.enabled": False})
    assert cfg.height.memory.min_frames == 3 and cfg.height.memory.enabled is False
    assert "min_frames: 3" in bcfg.to_yaml(cfg)


def far_then_close(memory):
    """Six frames from the origin (the box 8 m away, dropped by the reach-top filter: no
    wall there), then six from x = 6 m (the box 2 m away, no beam over it: mapped)."""
    cfg = bcfg.load_config(None, overrides={
        "height.enabled": True, "height.every_n_frames": 1, "flatten.reach_top_filter": True,
        "flatten.sensor_fov_up_rad": PHI_UP, "global_.confirm_hits": 2,
        "height.memory.enabled": memory, "height.memory.every_n_frames": 1})
    pipe = runner.make_pipeline(cfg)
    far = scene()
    wall, box = face(6.0, 3.0, 3.0), face(2.0, 1.0, 0.5)
    shadow = (np.abs(wall[:, 1] * 2.0 / wall[:, 0]) <= 1.0) & (wall[:, 2] * 2.0 / wall[:, 0] <= 0.5)
    close = np.ascontiguousarray(np.vstack([wall[~shadow], box]), dtype=np.float32)
    for _ in range(6):
        pipe.process(far, np.eye(4))
    pose = np.eye(4)
    pose[0, 3] = 6.0
    for _ in range(6):
        pipe.process(close, pose)
    return pipe.map()


def test_height_memory_withholds_a_car_first_mapped_from_close():
    with_memory, without = far_then_close(True), far_then_close(False)
    mid = lambda m: sorted(round(0.5 * (w.p1[0] + w.p2[0]), 1) for w in m.walls)  # noqa: E731
    assert 8.0 in mid(without) and 12.0 in mid(without)  # no far view of the box's own: kept
    assert 12.0 in mid(with_memory) and 8.0 not in mid(with_memory)
    assert len(with_memory.clutter_ids) == 1 and list(without.clutter_ids) == []
