"""Simulator through Python: scenarios to disk, the sequence reader, the YOLO
generator (labels drawn over the image), the r2v reader, bad input."""
import json
import math

import numpy as np
import pytest

import bevstruct as bs
from bevstruct import sim
from bevstruct import yolo_data
from bevstruct.datasets import DatasetError


def test_simulate_writes_a_sequence_that_reads_back(tmp_path):
    out = sim.simulate("hallway", tmp_path / "seq", seed=1, frames=5, sensor="os2-32")
    seq = sim.read_kitti_sequence(out)
    assert len(seq) == 5 and len(seq.frames) == 5
    assert seq.poses.shape == (5, 4, 4)
    for pts in seq.frames:
        assert pts.dtype == np.float32 and pts.ndim == 2 and pts.shape[1] == 4 and len(pts) > 1000
    # Poses: level sensor at 0.7 m, valid rotations.
    assert np.allclose(seq.poses[:, 2, 3], 0.7)
    for T in seq.poses:
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-8)
    gt = seq.ground_truth
    assert gt["units"] == "m" and gt["frame"] == "map"
    assert len(gt["walls"]) > 3
    for w in gt["walls"]:
        assert len(w["p1"]) == 2 and len(w["p2"]) == 2
    assert seq.meta["scenario"] == "hallway" and seq.meta["frames"] == 5
    # The same call gives the same bytes; another seed other clutter.
    again = sim.read_kitti_sequence(sim.simulate("hallway", tmp_path / "b", seed=1, frames=5, sensor="os2-32"))
    assert all(np.array_equal(a, b) for a, b in zip(seq.frames, again.frames))
    other = sim.read_kitti_sequence(sim.simulate("hallway", tmp_path / "c", seed=2, frames=5, sensor="os2-32"))
    assert not np.array_equal(seq.frames[0], other.frames[0])


def test_points_are_sensor_frame_and_land_on_the_gt_walls(tmp_path):
    seq = sim.read_kitti_sequence(sim.simulate("corridor", tmp_path / "c", frames=3, sensor="os2-64"))
    walls = np.array([w["p1"] + w["p2"] for w in seq.ground_truth["walls"] if not w.get("glass")])
    T = seq.poses[1]
    p = seq.frames[1]
    band = (p[:, 2] > -0.3) & (p[:, 2] < 1.2)
    pm = (T[:3, :3] @ p[band, :3].T).T + T[:3, 3]
    # The south face of the corridor (y = 0) is a gt wall, and many in-band points lie on it.
    south = [w for w in walls if abs(w[1]) < 1e-6 and abs(w[3]) < 1e-6]
    assert south, "the corridor's south face is in gt.json"
    on_south = np.abs(pm[:, 1]) < 0.08
    assert on_south.sum() > 500
    # Points far from every gt wall (clutter, phantoms, pedestrians) are a minority.
    a, b = walls[:, None, :2], walls[:, None, 2:]
    d = b - a
    t = np.clip(np.einsum("wnk,wnk->wn", pm[None, :, :2] - a, d) / np.einsum("wnk,wnk->wn", d, d), 0, 1)
    dist = np.linalg.norm(pm[None, :, :2] - (a + t[..., None] * d), axis=2).min(axis=0)
    assert np.mean(dist < 0.1) > 0.5


def test_write_then_read_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.normal(size=(n, 4)).astype(np.float32) for n in (0, 10, 1000)]
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, 0, 3] = [0.0, 1.5, -2.25]
    gt = {"units": "m", "frame": "map", "walls": [{"p1": [0, 0], "p2": [1, 0]}], "columns": []}
    sim.write_kitti_sequence(tmp_path / "s", frames, poses, gt)
    back = sim.read_kitti_sequence(tmp_path / "s")
    assert [f.shape for f in back.frames] == [(0, 4), (10, 4), (1000, 4)]
    for a, b in zip(frames, back.frames):
        assert np.array_equal(a, b)
    assert np.allclose(back.poses, poses)
    assert back.ground_truth == gt
    lazy = sim.read_kitti_sequence(tmp_path / "s", load_points=False)
    assert lazy.frames == [] and np.array_equal(lazy.points(2), frames[2])
    # Bad inputs are DatasetErrors naming the file (the dataset reader's).
    (tmp_path / "s" / "velodyne" / "000003.bin").write_bytes(b"abc")
    with pytest.raises(DatasetError, match="4 scans but 3 poses in poses.txt"):
        sim.read_kitti_sequence(tmp_path / "s")
    (tmp_path / "s" / "poses.txt").unlink()
    with pytest.raises(DatasetError, match="000003.bin: 3 bytes is not a whole number"):
        sim.read_kitti_sequence(tmp_path / "s")
    assert len(sim.read_kitti_sequence(tmp_path / "s", load_points=False)) == 4
    with pytest.raises(DatasetError, match="no velodyne"):
        sim.read_kitti_sequence(tmp_path / "nope")
    # Frames are in the order of their numbers, also without zero padding.
    d = tmp_path / "unpadded"
    for i in (10, 9, 100):
        (d / "velodyne").mkdir(parents=True, exist_ok=True)
        np.full((1, 4), i, np.float32).tofile(d / "velodyne" / f"{i}.bin")
    assert [int(f[0, 0]) for f in sim.read_kitti_sequence(d).frames] == [9, 10, 100]
    # Writing a shorter sequence into the folder leaves none of the old scans.
    assert len(sim.read_kitti_sequence(sim.write_kitti_sequence(tmp_path / "s", frames[:1]))) == 1


def test_z_band_removes_floor_and_ceiling_through_the_flattener():
    sc = sim.make_scenario("laboratory", 0, 3)
    lid = sim.LidarSimulator(sim.lidar_config("os2-128"))
    f = lid.scan(sc.scene, sc.poses[1], 0.1, 1)
    surf = f["surface"].ravel()[f["point_pixel"]]
    flags = f["flags"].ravel()[f["point_pixel"]]
    planes = np.isin(surf, [int(sim.HitSurface.FLOOR), int(sim.HitSurface.CEILING)]) & (flags & 1 == 0)
    assert planes.sum() > 300
    z = f["points"][planes, 2]
    assert ((z < -0.3) | (z > 1.2)).all()
    flat = bs.Flattener(bs.FlattenConfig()).flatten_points(f["points"][:, :3].copy())
    p = f["points"]
    keep = (p[:, 2] >= -0.3) & (p[:, 2] <= 1.2) & (np.hypot(p[:, 0], p[:, 1]) >= 0.3) & (np.hypot(p[:, 0], p[:, 1]) <= 60)
    assert len(flat) == keep.sum() and not (keep & planes).any()


def test_a_ray_hits_a_known_wall_and_glass_returns_behind_the_pane():
    s = sim.Scene()
    s.add_wall([5.1, -10], [5.1, 10], 0.2)
    s.build_index()
    r, surf, prism, face = s.cast([0, 0, 1.0], [1, 0, 0])
    assert r == pytest.approx(5.0) and surf == int(sim.HitSurface.SIDE) and prism == 0 and face >= 0
    cfg = sim.lidar_config("laser-2d", range_noise_sigma_m=0.02, dropout_prob=0.0)
    T = np.eye(4)
    T[2, 3] = 0.7
    f = sim.LidarSimulator(cfg).scan(s, T, 0.0, 0)
    assert abs(f["range_m"][0, 0] - 5.0) < 0.1
    # Glass: the corridor's pane gives phantoms beyond it (its y = 1.61).
    sc = sim.make_scenario("corridor", 0, 10)
    lid = sim.LidarSimulator(sim.lidar_config("os2-64"))
    behind = 0
    for i in range(0, 10, 3):
        f = lid.scan(sc.scene, sc.poses[i], sc.time_s(i), i)
        fl = f["flags"].ravel()[f["point_pixel"]]
        T = sc.poses[i]
        pm = (T[:3, :3] @ f["points"][:, :3].T).T + T[:3, 3]
        behind += int(((fl & sim._sim.RAY_REFLECTED) != 0)[pm[:, 1] > 1.8].sum())
    assert behind > 1000


def test_pedestrians_move():
    s = sim.Scene()
    s.add_wall([9, -5], [9, 5], 0.2)
    p = sim.Pedestrian()
    p.a_m, p.b_m, p.speed_mps = [3.0, -3.0], [3.0, 3.0], 1.0
    s.add_pedestrian(p)
    s.build_index()
    lid = sim.LidarSimulator(sim.lidar_config("os2-32"))
    T = np.eye(4)
    T[2, 3] = 0.7
    cent = []
    for t in (0.5, 4.0):
        f = lid.scan(s, T, t, 0)
        ped = f["surface"].ravel()[f["point_pixel"]] == int(sim.HitSurface.PEDESTRIAN)
        assert ped.sum() > 20
        cent.append(f["points"][ped, 1].mean())
    assert cent[0] == pytest.approx(-2.5, abs=0.3) and cent[1] == pytest.approx(1.0, abs=0.3)


def test_ground_truth_matches_a_simple_room(tmp_path):
    plan = {"walls": [[0, 0, 6, 0], [6, 0, 6, 4], [6, 4, 0, 4], [0, 4, 0, 0]],
            "columns": [{"center": [4.5, 2.0], "radius": 0.2}]}
    out = sim.simulate_plan(plan, tmp_path / "room", waypoints=[[2.0, 1.5], [3.0, 2.5]], frames=6)
    gt = sim.read_ground_truth(out)
    assert len(gt["walls"]) == 4
    lengths = sorted(math.dist(w["p1"], w["p2"]) for w in gt["walls"])
    # Inner faces of 0.15 m walls: 5.85 and 3.85 m.
    assert lengths == pytest.approx([3.85, 3.85, 5.85, 5.85], abs=0.05)
    assert len(gt["columns"]) == 1 and gt["columns"][0]["radius"] == pytest.approx(0.2)


def test_yolo_labels_line_up_with_the_image():
    cfg = yolo_data.YoloDataConfig(image_size_px=256, crop_half_extents_m=(5.12,), bev_resolutions_m_per_px=(0.04,),
                                   dilation_prob=0.0, speckle_max_per_m2=0.0, sector_dropout_prob=0.0, seed=3)
    checked = 0
    for i in range(6):
        img, lab, info = yolo_data.render_yolo_sample(i, cfg)
        assert img.shape == (256, 256) and img.dtype == np.uint8
        assert lab.shape[1] == 9 and set(np.unique(lab[:, 0])) <= {0.0, 1.0}
        if not len(lab):
            continue
        mask = yolo_data.draw_labels(lab, 256)
        occ = img > 0
        # Boxes sit on occupied pixels: nearly all box pixels are within 1 px of a return.
        near = occ.copy()
        for dv in (-1, 0, 1):
            for du in (-1, 0, 1):
                near |= np.roll(np.roll(occ, dv, 0), du, 1)
        walls = yolo_data.draw_labels(lab, 256, cls=0)
        if walls.sum():
            assert near[walls].mean() > 0.75
        # And a good share of the occupied pixels are labelled structure
        # (the rest is clutter, cars, pedestrians, phantoms).
        assert mask[occ].mean() > 0.3
        checked += 1
    assert checked >= 4


def test_yolo_robust_recipe_draws_the_run_time_band_of_autoconfig():
    from bevstruct import autoconfig

    cfg = yolo_data.YoloDataConfig.robust(seed=3)
    c = cfg.to_cpp()
    assert tuple(c.band_wide_m) == autoconfig.BAND_ABOVE_FLOOR_M
    assert tuple(c.band_narrow_m) == autoconfig.NARROW_BAND_ABOVE_FLOOR_M
    assert c.narrow_up_rad == autoconfig.NARROW_UP_RAD and c.ceiling_clearance_m == autoconfig.CEILING_CLEARANCE_M
    seen = set()
    for i in range(0, 400, 5):
        img, lab, info = yolo_data.render_yolo_sample(i, cfg)
        h = info["T_map_sensor"][2, 3]
        lo, hi = info["z_band_m"]
        seen.add((info["sensor"], info["reach_top_filter"]))
        if info["sensor"] == "laser-2d":
            assert 0.2 <= h <= 0.5 and not info["reach_top_filter"] and (lo, hi) == (-0.3, 1.2)
            continue
        assert 0.3 <= h <= 1.8
        if info["reach_top_filter"]:  # the floor-relative band, 0.3 m under the ceiling or lower
            narrow = info["sensor"].startswith("os2")
            band = autoconfig.NARROW_BAND_ABOVE_FLOOR_M if narrow else autoconfig.BAND_ABOVE_FLOOR_M
            assert lo + h == pytest.approx(band[0])
            assert band[0] + 0.3 <= hi + h <= band[1] + 1e-9
    sensors = {s for s, _ in seen}
    assert {"vlp16", "os1-64", "laser-2d"} <= sensors
    assert any(s != "laser-2d" and not rt for s, rt in seen)  # 20 % keep the sensor-frame band
    with pytest.raises(ValueError, match="floor_band_prob"):
        yolo_data.YoloDataConfig(floor_band_prob=2.0).to_cpp()


def test_training_plans_are_tuning_families_on_unused_seeds(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "robustness" / "training_plans.py"
    spec = importlib.util.spec_from_file_location("training_plans", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    paths = mod.write_plans(tmp_path, 2, 1000)
    assert sorted(p.name for p in paths) == sorted(f"{f}-{s}.json" for f in ("office", "garage", "corridor")
                                                   for s in (1000, 1001))
    plan = sim.FloorPlan.from_json(paths[0].read_text())
    assert plan.num_walls > 3 and json.loads(paths[0].read_text())["units"] == "m"
    with pytest.raises(ValueError, match="benchmark seeds"):
        mod.write_plans(tmp_path, 3, 99)  # 100 and 101 are the held-out seeds


def test_yolo_dataset_layout_and_determinism(tmp_path):
    y = yolo_data.write_yolo_dataset(tmp_path / "ds", n_train=6, n_val=2, seed=1, progress=False, image_size_px=128)
    text = y.read_text()
    assert "train: images/train" in text and "val: images/val" in text and "0: wall" in text and "1: column" in text
    imgs = sorted((tmp_path / "ds" / "images" / "train").glob("*.png"))
    labs = sorted((tmp_path / "ds" / "labels" / "train").glob("*.txt"))
    assert len(imgs) == 6 and len(labs) == 6 and len(list((tmp_path / "ds" / "images" / "val").glob("*.png"))) == 2
    n_boxes = 0
    for lf in labs:
        for line in lf.read_text().splitlines():
            v = line.split()
            assert len(v) == 9 and v[0] in ("0", "1")
            c = np.array(v[1:], float)
            assert (c >= 0).all() and (c <= 1).all()
            n_boxes += 1
    assert n_boxes > 0
    meta = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    assert meta["n_train"] == 6 and meta["config"]["image_size_px"] == 128
    # Sample 3 written == sample 3 rendered.
    _, lab, _ = yolo_data.render_yolo_sample(3, yolo_data.YoloDataConfig(image_size_px=128, seed=1))
    rows = [l.split() for l in (tmp_path / "ds" / "labels" / "train" / "0000003.txt").read_text().splitlines()]
    assert len(rows) == len(lab)
    if rows:
        assert np.allclose(np.array(rows, float)[:, 1:], np.clip(lab[:, 1:], 0, 1), atol=1e-5)


def test_bad_input_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="unknown scenario"):
        sim.simulate("moon", tmp_path / "x")
    with pytest.raises(ValueError, match="velodyne"):
        sim.lidar_config("velodyne-16")
    with pytest.raises(ValueError, match="no field"):
        sim.lidar_config("os2-64", sigma=0.1)
    with pytest.raises(ValueError, match="dropout_prob"):
        sim.lidar_config("os2-64", dropout_prob=1.5)
    with pytest.raises(ValueError, match="image_size_px"):
        yolo_data.YoloDataConfig(image_size_px=4).to_cpp()
    with pytest.raises(RuntimeError, match="floor plan"):
        sim.simulate_plan({"walls": [{"p1": [0, 0], "p2": [0, 0]}]}, tmp_path / "p", waypoints=[[0, 0], [1, 1]])
    with pytest.raises(ValueError, match="poses or waypoints"):
        sim.simulate_plan({"walls": [[0, 0, 1, 0]]}, tmp_path / "p")


def test_r2v_plans_scale_from_doors_and_simulate(shared_data, tmp_path):
    from bevstruct import r2v

    plans = r2v.read_r2v_plans(shared_data / "r2v" / "plans", limit=20)
    assert len(plans) == 20
    for p in plans:
        doors = [math.dist(d["p1"], d["p2"]) for d in p["doors"]]
        if p["scale_source"] == "doors":
            assert np.median(doors) == pytest.approx(0.8, rel=1e-6)
        else:
            assert 0.35 * 0.019 - 1e-12 <= p["m_per_px"] <= 2.5 * 0.019 + 1e-12
        xs = [c for w in p["walls"] for c in (w["p1"][0], w["p2"][0])]
        # Real apartments: a few metres to a few tens of metres across.
        assert 1.0 < max(xs) - min(xs) < 60.0
    assert sum(p["scale_source"] == "doors" for p in plans) >= 17
    fp = sim.FloorPlan.from_json(json.dumps(plans[0]))
    assert fp.num_walls == len(plans[0]["walls"])
    scene = fp.build_scene()
    assert scene.num_prisms > len(plans[0]["walls"])  # doors split walls into pieces + lintels
    xs = [c for w in plans[0]["walls"] for c in (w["p1"][0], w["p2"][0])]
    ys = [c for w in plans[0]["walls"] for c in (w["p1"][1], w["p2"][1])]
    # A short trajectory through the middle of the flat, only points in free space.
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    wp = [[cx + dx, cy] for dx in (-1.0, 1.0) if scene.clearance([cx + dx, cy], 0.5) >= 0.3]
    if len(wp) == 2:
        out = sim.simulate_plan(plans[0], tmp_path / "r2v", waypoints=wp, frames=3, sensor="os2-32")
        assert len(sim.read_kitti_sequence(out)) == 3


def test_real_ouster_beam_table_drives_the_simulator(shared_data, tmp_path):
    meta = shared_data / "ouster" / "OS-1-128_v2.3.0_1024x10.json"
    if not meta.exists():
        pytest.skip("no Ouster metadata")
    cfg = sim.lidar_config(str(meta))
    assert cfg.model.rows == 128 and cfg.model.columns == 1024
    sc = sim.make_scenario("laboratory", 0, 2)
    f = sim.LidarSimulator(cfg).scan(sc.scene, sc.poses[0], 0.0, 0)
    assert f["range_m"].shape == (128, 1024)
    # The points are the flatten stage's unprojection of the simulated range image.
    lut = bs.BeamLut(cfg.model)
    pts = np.asarray(bs.unproject_range_image(lut, f["range_m"], 1.0))
    assert len(pts) == len(f["points"])
    assert np.abs(pts[:, :3] - f["points"][:, :3]).max() < 1e-3
    out = sim.simulate("laboratory", tmp_path / "os1", frames=2, sensor=str(meta))
    assert len(sim.read_kitti_sequence(out)) == 2
