"""Global fusion through the bindings: the mapper on simulated frames, ids,
map arrays, map.json round trip, pictures, association and levelling."""
import json
import math

import numpy as np
import pytest

import bevstruct as bs
from bevstruct import _core
from bevstruct import map as bmap

ROOM = np.array([[0, 0, 8, 0], [8, 0, 8, 6], [8, 6, 0, 6], [0, 6, 0, 0]], dtype=np.float64)


def se2_inv_apply(pose, pts):
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    d = pts - np.array([x, y])
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def observe(walls_map, pose, rng, sigma=0.01):
    """The room's walls in the sensor frame with endpoint noise (no occlusion: a convex room)."""
    a = se2_inv_apply(pose, walls_map[:, :2]) + rng.normal(0, sigma, (len(walls_map), 2))
    b = se2_inv_apply(pose, walls_map[:, 2:]) + rng.normal(0, sigma, (len(walls_map), 2))
    return np.hstack([a, b])


def output_map(mapper):
    """The tracked map through the default output stages (Manhattan, rooms, filters)."""
    return bs.PostProcessor().run(mapper.tracked_map(), mapper)


def run_room(n=30, cfg=None, seed=0):
    rng = np.random.default_rng(seed)
    mapper = bs.GlobalMapper(cfg or bs.GlobalMapConfig())
    for k in range(n):
        pose = (3 + 0.05 * k, 2 + 0.03 * k, 0.05 * k)
        cols = np.array([[5.0, 4.0, 0.3]]) + np.r_[rng.normal(0, 0.01, 2), 0.0]
        cols[:, :2] = se2_inv_apply(pose, cols[:, :2])
        st = mapper.update(observe(ROOM, pose, rng), pose=pose, columns=cols)
        assert st.frame_index == k
    return mapper


def test_room_is_mapped_with_stable_ids_and_one_room():
    mapper = run_room()
    m = output_map(mapper)
    assert len(m.walls) == 4 and len(m.columns) == 1
    arr = m.wall_array()
    assert arr.shape == (4, 9)
    assert sorted(arr[:, 0].astype(int)) == [1, 2, 3, 4]
    assert (arr[:, 5] >= 0).all()  # rho >= 0
    assert (arr[:, 7] == 30).all()  # every wall hit in every frame
    assert len(m.rooms) == 1
    assert m.rooms[0].area_m2 == pytest.approx(48.0, rel=0.02)
    assert sorted(m.rooms[0].wall_ids) == [1, 2, 3, 4]
    for w in m.walls:
        assert w.room_ids == [m.rooms[0].id]
        assert w.cov.shape == (2, 2) and w.cov[0, 0] > 0
        assert w.first_frame == 0 and w.last_frame == 29
    c = m.columns[0]
    assert np.allclose(c.center_m, [5, 4], atol=0.02)
    assert m.column_array().shape == (1, 4)
    assert m.find_wall(2).id == 2 and m.find_wall(99) is None


def test_variance_falls_with_observations():
    mapper = bs.GlobalMapper()
    rng = np.random.default_rng(3)
    var = []
    for k in range(40):
        mapper.update(observe(ROOM[:1], (4, 3, 0), rng, sigma=0.03), pose=(4, 3, 0))
        var.append(mapper.tracked_map(include_candidates=True).walls[0].cov[0, 0])
    assert all(b <= a * (1 + 1e-9) for a, b in zip(var, var[1:]))
    assert var[-1] < var[0] / 10


def test_candidates_are_hidden_until_confirmed():
    cfg = bs.GlobalMapConfig()
    cfg.confirm_hits = 4
    mapper = bs.GlobalMapper(cfg)
    w = np.array([[3.0, -1.0, 3.0, 1.0]])
    for k in range(3):
        mapper.update(w)
        assert len(output_map(mapper).walls) == 0
        assert len(mapper.tracked_map(include_candidates=True).walls) == 1
    mapper.update(w)
    assert len(output_map(mapper).walls) == 1
    assert output_map(mapper).walls[0].status == bs.ElementStatus.kConfirmed


def test_poses_in_every_form_agree():
    w = np.array([[2.0, -1.0, 2.0, 1.0]])
    T4 = np.eye(4)
    T4[:2, :2] = [[0, -1], [1, 0]]
    T4[:3, 3] = [5, 1, 0.8]
    T3 = np.eye(3)
    T3[:2, :2] = T4[:2, :2]
    T3[:2, 2] = [5, 1]
    out = []
    for pose in (bs.SE2(5, 1, math.pi / 2), (5, 1, math.pi / 2), T3, T4, T4[:3]):
        cfg = bs.GlobalMapConfig()
        cfg.confirm_hits = 1
        mapper = bs.GlobalMapper(cfg)
        mapper.update(w, pose=pose)
        out.append(mapper.wall_array()[0, 1:7])
    for o in out[1:]:
        assert np.allclose(o, out[0], atol=1e-9)
    assert out[0][4] == pytest.approx(3.0)  # rho of y = 3


def test_bad_input_is_a_clear_error():
    mapper = bs.GlobalMapper()
    with pytest.raises(ValueError, match="walls"):
        mapper.update(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="equal endpoints"):
        mapper.update(np.zeros((1, 4)))
    with pytest.raises(ValueError, match="not finite"):
        mapper.update(np.array([[0, 0, np.nan, 1.0]]))
    with pytest.raises(TypeError):
        mapper.update(np.array([[0, 0, 1, 1]], dtype=np.int64))
    with pytest.raises(ValueError, match="pose"):
        mapper.update(np.array([[0, 0, 1, 1.0]]), pose=(1, 2))
    mapper.update(np.zeros((0, 4)), frame_index=5)
    with pytest.raises(ValueError, match="frame_index"):
        mapper.update(np.zeros((0, 4)), frame_index=2)
    cfg = bs.GlobalMapConfig()
    cfg.association.min_overlap_ratio = 1.5
    with pytest.raises(ValueError, match="min_overlap_ratio"):
        bs.GlobalMapper(cfg)


def test_map_json_round_trip_and_schema(tmp_path):
    m = output_map(run_room())
    d = json.loads(m.to_json())
    assert d["frame"] == "map" and d["units"] == "m"
    for k in ("id", "p1", "p2", "rho", "alpha", "hits", "cov"):
        assert k in d["walls"][0]
    assert {"id", "center", "radius"} <= set(d["columns"][0])
    assert {"id", "polygon", "walls"} <= set(d["rooms"][0])
    paths = bmap.save_map(m, tmp_path / "out")
    back = bmap.load_map(paths["json"])
    assert np.allclose(back.wall_array(), m.wall_array())
    assert np.allclose(back.column_array(), m.column_array())
    assert [r.wall_ids for r in back.rooms] == [r.wall_ids for r in m.rooms]
    assert paths["svg"].read_text().startswith("<?xml")
    assert paths["png"].stat().st_size > 0
    img = m.render(0.1)
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert (img != 255).any()
    assert bmap.map_to_dict(m)["walls"][0]["id"] == 1
    with pytest.raises(RuntimeError, match="units"):
        bs.StructuralMap.from_json('{"frame": "map", "units": "ft", "walls": [], "columns": [], "rooms": []}')


def test_rooms_of_a_tangle_of_walls_and_the_cpp_writers(tmp_path):
    """Room extraction on many crossing walls, then the C++ map writers (the
    path of Pipeline.save_map). Every crossing adds a graph node while the
    neighbours of the current wall are walked; a buffer shared by the two once
    made this a use-after-free that crashed save_map on real logs (this tangle
    segfaults the unfixed code). The rooms must tile at most the 8 x 8 m box."""
    cfg = bs.GlobalMapConfig()
    cfg.merge_duplicates = False
    post = bs.PostProcessConfig()
    post.manhattan.enabled = False  # keep the walls as inserted (no snapping or merging)
    mapper = bs.GlobalMapper(cfg)
    rng = np.random.default_rng(11)
    for _ in range(150):
        a, b = rng.uniform(0, 8, 2), rng.uniform(0, 8, 2)
        if np.hypot(*(b - a)) >= 0.5:
            mapper.insert_wall(a, b, hits=10)
    m = bs.PostProcessor(post).run(mapper.tracked_map(), mapper)
    assert len(m.walls) == 149 and len(m.relations) > 100
    assert m.rooms, "the tangle encloses faces"
    for room in m.rooms:
        assert room.area_m2 > 0 and len(room.polygon) >= 3
    assert sum(room.area_m2 for room in m.rooms) <= 64.0 * 1.05
    paths = bmap.save_map(m, tmp_path / "tangle")
    assert [r.wall_ids for r in bmap.load_map(paths["json"]).rooms] == [r.wall_ids for r in m.rooms]


def test_greedy_and_hungarian_differ_on_a_stolen_partner():
    # A fits wall 0 best and wall 1 too; B fits only wall 0 (see test_global_map.cpp).
    cost = np.array([[0.1, 0.2], [0.15, np.inf]])
    g, gc = bs.assign(cost, 1.0, bs.AssociationPolicy.kGreedy)
    h, hc = bs.assign(cost, 1.0, bs.AssociationPolicy.kHungarian)
    assert g == [0, -1] and h == [1, 0]
    assert hc < gc
    s = bs.wall_match_score(bs.PolarSegment.from_endpoints([0, 0.1], [4, 0.1]),
                            bs.PolarSegment.from_endpoints([0, 0], [4, 0]))
    assert not s.gated and s.perpendicular_m == pytest.approx(0.1)


def test_level_cloud_removes_roll_and_pitch():
    roll, pitch, yaw = 0.1, -0.15, 0.7
    cr, sr, cp, sp, cy, sy = map(lambda f: f, (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                                               math.cos(yaw), math.sin(yaw)))
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ Rx
    T[:3, 3] = [1, 2, 0.7]
    floor_map = np.array([[x, y, 0.0] for x in range(-3, 4) for y in range(-3, 4)], dtype=np.float64)
    floor_sensor = (floor_map - T[:3, 3]) @ T[:3, :3]  # R^T (p - t)
    lev, se2 = bmap.level_cloud(floor_sensor, T)
    assert np.allclose(lev[:, 2], -0.7, atol=1e-9)
    assert se2.yaw_rad == pytest.approx(yaw)
    assert np.allclose(se2.apply(lev[:, :2]), floor_map[:, :2], atol=1e-9)
    lp = bs.level_pose(T)
    assert lp.roll_rad == pytest.approx(roll) and lp.pitch_rad == pytest.approx(pitch)
    with pytest.raises(ValueError, match="orthonormal"):
        bs.level_pose(np.diag([2.0, 1, 1, 1]))


def test_build_map_helper_and_config_fields():
    rng = np.random.default_rng(1)
    frames = [(observe(ROOM, (4, 3, 0), rng), np.zeros((0, 3))) for _ in range(10)]
    cfg = bs.GlobalMapConfig()
    cfg.wall_filter = bs.WallFilterModel.kJoint4
    cfg.association.policy = bs.AssociationPolicy.kGreedy
    post = bs.PostProcessConfig()
    post.manhattan.enabled = False
    m, mapper = bmap.build_map(frames, poses=[(4, 3, 0)] * 10, config=cfg, post=post)
    assert len(m.walls) == 4
    assert mapper.config.wall_filter == bs.WallFilterModel.kJoint4
    assert mapper.config.association.policy == bs.AssociationPolicy.kGreedy
    assert mapper.last_wall_id == 4


def test_config_is_a_copy_and_wrong_input_types_are_named():
    mapper = bs.GlobalMapper()
    c = mapper.config
    c.confirm_hits = 99
    assert mapper.config.confirm_hits == bs.GlobalMapConfig().confirm_hits
    with pytest.raises(TypeError, match="local"):
        mapper.update("not walls")


# ----------------------------------------------------------------- mirror phantoms behind glass
def test_find_reflections_names_phantom_glass_and_source():
    # Solid wall y = -1.5, glass y = 1, its mirror image y = 3.5, a real wall y = 6.7 behind the glass.
    segs = np.array([[-6, -1.5, 6, -1.5], [-6, 1, 6, 1], [-6, 3.5, 6, 3.5], [-6, 6.7, 6, 6.7]], float)
    obs = np.tile([0.5, 0.0], (4, 1))
    r = _core.find_reflections(segs, obs)
    assert r.dtype == np.int64 and r.tolist() == [[2, 1, 0]]
    # Seen directly from its closest view, it is kept.
    second = obs.copy()
    second[2] = [0.5, 5.0]
    assert _core.find_reflections(segs, obs, second).shape == (0, 3)
    cfg = _core.ReflectionConfig()
    cfg.enabled = False
    assert _core.find_reflections(segs, obs, config=cfg).shape == (0, 3)


@pytest.mark.parametrize("segs,obs,word", [
    (np.zeros((3, 3)), np.zeros((3, 2)), "segments"),
    (np.ones((2, 4)), np.zeros((2, 2)), "segments"),  # zero-length rows
    (np.array([[0, 0, 1, 0], [0, 1, 1, 1]], float), np.zeros((3, 2)), "observers"),
    (np.array([[0, 0, np.nan, 0], [0, 1, 1, 1]], float), np.zeros((2, 2)), "segments"),
])
def test_find_reflections_bad_input(segs, obs, word):
    with pytest.raises(ValueError, match=word):
        _core.find_reflections(segs, obs)


def test_reflection_config_is_part_of_the_output_stages():
    cfg = _core.PostProcessConfig()
    assert cfg.reflections.enabled
    cfg.reflections.min_overlap = 2.0
    with pytest.raises(ValueError, match="min_overlap"):
        cfg.validate()
    with pytest.raises(ValueError, match="min_overlap"):
        _core.PostProcessor(cfg)
    assert not hasattr(_core.GlobalMapConfig(), "reflections")  # tracking knows no output stage


def test_a_short_wall_is_kept_for_the_rooms_and_not_shown():
    # The room plus a 0.5 m jamb at x = 4 (y 0 -> 0.5): confirmed for the life cycle, too short for the
    # output walls (global_.min_short_length_m 0.3 .. min_confirm_length_m 0.8).
    walls = np.vstack([ROOM, [[4.0, 0.0, 4.0, 0.5]]])
    rng = np.random.default_rng(3)
    cfg = bs.GlobalMapConfig()
    mapper = bs.GlobalMapper(cfg)
    for k in range(12):
        pose = (3 + 0.05 * k, 2 + 0.03 * k, 0.0)
        mapper.update(observe(walls, pose, rng, sigma=0.005), pose=pose)
    t = mapper.tracked_map()
    assert len(t.walls) == 4
    assert len(t.short_walls) == 1
    jamb = t.short_walls[0]
    assert 0.4 < math.dist(jamb.p1, jamb.p2) < 0.6
    m = output_map(mapper)
    assert sorted(w.id for w in m.walls) == sorted(w.id for w in t.walls)
    assert [w.id for w in m.short_walls] == [jamb.id]
    assert all(jamb.id not in r.wall_ids for r in m.rooms)
    cfg.min_short_length_m = cfg.min_confirm_length_m  # off
    off = bs.GlobalMapper(cfg)
    for k in range(12):
        pose = (3 + 0.05 * k, 2 + 0.03 * k, 0.0)
        off.update(observe(walls, pose, rng, sigma=0.005), pose=pose)
    assert off.tracked_map().short_walls == []
