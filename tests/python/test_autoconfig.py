"""Settings chosen from the data (bevstruct.autoconfig over _core.SceneProbe):
what is measured, what is chosen, that presets and --set still win, and that
`bevstruct run` prints and saves the choices."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from bevstruct import _core, autoconfig, cli, config, sim
from bevstruct.datasets import Frame, open_dataset

ROOT = Path(__file__).resolve().parents[2]


class _Frames:
    """A dataset of given frames (points, pose)."""

    def __init__(self, frames):
        self.frames = frames

    def __len__(self):
        return len(self.frames)

    def __getitem__(self, i):
        pts, pose = self.frames[i]
        return Frame(points=pts, pose=pose)


@pytest.fixture(scope="module")
def garage_seq(tmp_path_factory):
    out = tmp_path_factory.mktemp("garage")
    return sim.simulate("garage", out, seed=0, frames=6, sensor="os2-64", mount_height_m=0.9)


def _half_plane_scan(step_deg: float, wall_m: float = 4.0) -> np.ndarray:
    a = np.radians(np.arange(-90.0, 90.0 + 1e-9, step_deg))
    r = np.where(np.cos(a) > 0.2, wall_m / np.maximum(np.cos(a), 1e-9), 20.0)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1).astype(np.float32)


def test_a_3d_sequence_gets_a_floor_relative_band_and_the_ring_step_slack(garage_seq):
    ac = autoconfig.auto_config(open_dataset(garage_seq))
    assert ac.kind == "3d"
    assert ac.probe.floor_z_m == pytest.approx(-0.9, abs=0.02)
    ov = ac.overrides()
    # the OS2's top beam looks up 11.25 deg: a narrow sensor, the lower band and the height test
    assert ac.probe.elevation_max_rad < autoconfig.NARROW_UP_RAD
    lo, hi = autoconfig.NARROW_BAND_ABOVE_FLOOR_M
    assert ov["height.enabled"] is True
    assert ov["flatten.z_min_m"] == pytest.approx(-0.9 + lo, abs=0.02)
    ceiling = ac.probe.ceiling_z_m
    expect_hi = -0.9 + hi if ceiling is None else min(-0.9 + hi, ceiling - autoconfig.CEILING_CLEARANCE_M)
    assert ov["flatten.z_max_m"] == pytest.approx(expect_hi, abs=0.02)
    assert ov["flatten.reach_top_filter"] is True
    assert ov["flatten.overhang_filter"] is True
    # the OS2-64 preset: 64 beams over 22.5 deg, one step = 22.5/63 deg
    assert ov["flatten.top_tolerance_per_m"] == pytest.approx(math.tan(math.radians(22.5 / 63)), rel=0.05)
    assert ov["flatten.sensor_fov_up_rad"] == pytest.approx(math.radians(11.25), abs=1e-3)
    assert not ac.warnings
    # every choice is a real config key with its reason
    cfg = config.load_config(None, overrides=ov)
    for c in ac.choices:
        got = config.get_value(cfg, c.key)
        assert got == (pytest.approx(c.value) if isinstance(c.value, float) else c.value), c.key
        assert c.reason


def test_a_wide_sensor_gets_the_tall_band_and_no_height_test(tmp_path):
    seq = sim.simulate("corridor", tmp_path / "c", seed=0, frames=4,
                       sensor=sim.lidar_config("os2-64", model=_core.SensorModel.uniform(32, 512, math.radians(-22.5),
                                                                                        math.radians(22.5))),
                       mount_height_m=0.8)
    ac = autoconfig.auto_config(open_dataset(seq))
    # the steepest rings hit the floor nearer than ring_min_range_m (3 m) and are not counted
    assert 20 <= ac.probe.rings <= 32 and ac.probe.elevation_max_rad >= autoconfig.NARROW_UP_RAD
    ov = ac.overrides()
    assert ov["flatten.z_min_m"] == pytest.approx(-0.8 + autoconfig.BAND_ABOVE_FLOOR_M[0], abs=0.02)
    assert "height.enabled" not in ov
    assert ov["flatten.top_tolerance_per_m"] == pytest.approx(math.tan(math.radians(45.0 / 31)), rel=0.05)


def test_a_sparse_half_plane_scanner_gets_its_field_of_view_and_the_sparse_settings():
    frames = [(_half_plane_scan(1.0), np.eye(4)) for _ in range(3)]
    ac = autoconfig.auto_config(_Frames(frames))
    assert ac.kind == "2d"
    ov = ac.overrides()
    assert ov["global_.visibility.fov_rad"] == pytest.approx(math.pi, abs=math.radians(2))
    assert ov["bev.dilation_px"] == 2
    assert ov["global_.confirm_hits"] == 3
    assert ov["hough.columns.enabled"] is False and ov["lsd.columns.enabled"] is False
    assert ov["hough.threshold"] == autoconfig.HOUGH_VOTES_2D
    assert math.degrees(ac.probe.azimuth_step_rad) == pytest.approx(1.0, abs=1e-3)


def test_a_dense_360_scanner_gets_only_the_2d_vote_threshold():
    a = np.radians(np.arange(0.0, 360.0, 0.25))
    pts = np.stack([5 * np.cos(a), 5 * np.sin(a)], axis=1).astype(np.float32)
    ac = autoconfig.auto_config(_Frames([(pts, np.eye(4))] * 2))
    assert ac.kind == "2d"
    assert ac.overrides() == {"hough.threshold": autoconfig.HOUGH_VOTES_2D}
    cfg = ac.base_config()
    assert cfg.hough.threshold == autoconfig.HOUGH_VOTES_2D < 40


def test_unposed_frames_are_warned_about_and_a_floorless_cloud_keeps_the_sensor_band():
    rng = np.random.default_rng(0)
    wall = np.column_stack([np.full(2000, 5.0), rng.uniform(-3, 3, 2000), rng.uniform(0.1, 1.0, 2000)])
    ac = autoconfig.auto_config(_Frames([(wall.astype(np.float32), None)] * 3))
    assert ac.kind == "3d-no-floor"
    assert ac.overrides() == {}
    assert any("no poses" in w for w in ac.warnings)
    assert any("no floor" in w for w in ac.warnings)


def test_empty_frames_choose_nothing_and_say_so():
    ac = autoconfig.auto_config(_Frames([(np.zeros((0, 3), np.float32), np.eye(4))]))
    assert ac.overrides() == {}
    assert any("no returns" in w for w in ac.warnings)
    with pytest.raises(ValueError, match="no frames"):
        autoconfig.probe_dataset(_Frames([]))


def test_the_probe_names_a_bad_frame_and_a_bad_pose():
    with pytest.raises(ValueError, match="frames\\[1\\]"):
        _core.SceneProbe().run([np.zeros((3, 3), np.float32), np.zeros((3, 2), np.float32)])
    with pytest.raises(TypeError, match="frames\\[0\\]"):
        _core.SceneProbe().run([np.zeros((3, 3), np.int32)])
    with pytest.raises(ValueError, match="2 poses for 1 frames"):
        _core.SceneProbe().run([np.zeros((3, 3), np.float32)], [np.eye(4), np.eye(4)])
    with pytest.raises(ValueError, match="not finite"):
        _core.SceneProbe().run([np.array([[1.0, 1.0, np.nan]], np.float32)])


def test_run_prints_and_saves_the_choices_and_set_overrides_them(garage_seq, tmp_path, capsys):
    out = tmp_path / "auto"
    assert cli.main(["run", str(garage_seq), "--out", str(out), "--max-frames", "3"]) == 0
    text = capsys.readouterr().out
    assert "auto-config" in text and "flatten.z_min_m" in text
    saved = (out / "config.yaml").read_text()
    assert saved.startswith("# Chosen from the data")
    assert "flatten.reach_top_filter = True" in saved
    cfg = config.load_config(out / "config.yaml")  # the saved file still loads
    assert cfg.flatten.reach_top_filter is True
    # --set and --z-band win over the data's choices; --no-auto drops them
    out2 = tmp_path / "set"
    assert cli.main(["run", str(garage_seq), "--out", str(out2), "--max-frames", "3", "--quiet",
                     "--z-band", "-0.4", "1.0", "--set", "flatten.reach_top_filter=false"]) == 0
    cfg2 = config.load_config(out2 / "config.yaml")
    assert (cfg2.flatten.z_min_m, cfg2.flatten.z_max_m, cfg2.flatten.reach_top_filter) == (-0.4, 1.0, False)
    out3 = tmp_path / "plain"
    assert cli.main(["run", str(garage_seq), "--out", str(out3), "--max-frames", "3", "--quiet", "--no-auto"]) == 0
    assert not (out3 / "config.yaml").read_text().startswith("#")
    assert config.load_config(out3 / "config.yaml").flatten.z_min_m == config.default_config().flatten.z_min_m


def test_run_warns_when_frames_without_poses_are_stacked(tmp_path, capsys):
    rng = np.random.default_rng(1)
    seq = tmp_path / "unposed"
    room = np.column_stack([rng.uniform(-4, 4, 3000), np.full(3000, 3.0), rng.uniform(-0.2, 1.0, 3000)])
    sim.write_kitti_sequence(seq, [room, room])
    # Stacked only when asked: without poses the default is KISS-ICP odometry where it is installed.
    assert cli.main(["run", str(seq), "--out", str(tmp_path / "o"), "--quiet", "--pose-source", "identity"]) == 0
    err = capsys.readouterr().err
    assert "2 frames and no poses" in err


sys.path.insert(0, str(ROOT / "benchmarks" / "robustness"))


def test_every_benchmark_family_builds_a_valid_plan_with_its_walk_inside():
    import buildings as bl

    for fam in bl.FAMILIES:
        for seed in (0, 100):
            b = bl.building(fam, seed)
            plan = sim.FloorPlan.from_json(json.dumps(b.plan))
            assert plan.num_walls >= 4, fam
            ends = np.array([w["p1"] for w in b.plan["walls"]] + [w["p2"] for w in b.plan["walls"]])
            lo, hi = ends.min(0), ends.max(0)
            wp = np.asarray(b.waypoints)
            assert len(wp) >= 2 and np.all(wp >= lo) and np.all(wp <= hi), fam
            assert bl.building(fam, seed).plan == b.plan  # seeded
    for sen in bl.SENSORS:
        m = bl.mounting(sen, 3)
        assert 0.2 <= m.height_m <= 1.8 and 0.01 <= m.noise_m <= 0.03
        assert max(abs(t) for t in m.tilt_rad) <= math.radians(3.0)
        bl.lidar_config(m, 3).validate()
    with pytest.raises(ValueError, match="unknown family"):
        bl.building("castle", 0)
