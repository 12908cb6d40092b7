"""Rooms and doors through the bindings: the free-space segmentation on a
simulated walk, the room / door scores against brute-force oracles, and the
errors on bad input."""
import json

import bevstruct as b
import numpy as np
import pytest
from bevstruct import _core, runner, sim
from bevstruct.config import ConfigError
from bevstruct.eval import evaluate_rooms
from hypothesis import given, settings
from hypothesis import strategies as st

TWO_ROOMS = {"walls": [[0, 0, 8, 0], [8, 0, 8, 4], [8, 4, 0, 4], [0, 4, 0, 0], [4, 0, 4, 4]],
             "doors": [{"p1": [4, 1.5], "p2": [4, 2.4]}]}


def _rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


@pytest.fixture(scope="module")
def two_room_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rooms")
    seq = sim.simulate_plan(TWO_ROOMS, d / "seq", waypoints=[[2.0, 2.0], [6.0, 2.0]], frames=12)
    return runner.run_dataset(b.open_dataset(seq), b.load_config(None), d / "run", progress=False), d / "run"


def test_a_walk_through_two_rooms_gives_two_rooms_and_their_door(two_room_run):
    res, out = two_room_run
    m = _core.StructuralMap.load(str(out / "map.json"))
    assert m.rooms_method == "free_space" and res.map["rooms_method"] == "free_space"
    assert len(m.rooms) == 2 and len(m.doors) == 1
    door = m.doors[0]
    # The plan's walls are 0.15 m thick: the doorway is 0.9 m between the jambs, at x = 4.
    assert door.width_m == pytest.approx(0.9, abs=0.15)
    assert door.midpoint[0] == pytest.approx(4.0, abs=0.15) and door.midpoint[1] == pytest.approx(1.95, abs=0.15)
    assert sorted(door.rooms) == sorted(r.id for r in m.rooms)
    assert all(r.door_ids == [door.id] for r in m.rooms)
    truth = {"rooms": [{"polygon": _rect(0, 0, 4, 4)}, {"polygon": _rect(4, 0, 8, 4)}],
             "doors": [{"p1": [4, 1.5], "p2": [4, 2.4]}]}
    s = evaluate_rooms(m, truth)
    assert s["rooms"]["f1"] == 1.0 and s["mean_iou"] > 0.85
    assert s["doors"]["recall"] == 1.0
    # The run's own dict (map.json) gives the same scores.
    assert evaluate_rooms(res.map, truth)["rooms"]["f1"] == 1.0
    assert json.loads((out / "map.json").read_text())["rooms"][0]["doors"] == [door.id]


@pytest.mark.parametrize("regions", ["voronoi", "flood_and_voronoi"])
def test_the_voronoi_splits_give_the_same_two_rooms_and_door(two_room_run, regions, tmp_path):
    # The walk's own frames, rerun with the regions chosen by their config spelling.
    _, out = two_room_run
    cfg = b.load_config(None, overrides={"post.rooms.segmentation.regions": regions})
    assert cfg.to_core().post.rooms.segmentation.regions.name == {
        "voronoi": "kVoronoi", "flood_and_voronoi": "kFloodAndVoronoi"}[regions]
    res = runner.run_dataset(b.open_dataset(out.parent / "seq"), cfg, tmp_path / "run", progress=False)
    m = _core.StructuralMap.load(str(tmp_path / "run" / "map.json"))
    assert len(m.rooms) == 2 and len(m.doors) == 1, res.map["rooms"]
    assert m.doors[0].midpoint[0] == pytest.approx(4.0, abs=0.15)
    assert sorted(m.doors[0].rooms) == sorted(r.id for r in m.rooms)
    with pytest.raises(ConfigError, match="regions"):
        b.load_config(None, overrides={"post.rooms.segmentation.regions": "watershed"})


def test_without_free_space_the_rooms_are_the_wall_graphs_and_the_map_says_so(two_room_run):
    res, out = two_room_run
    pc = _core.PostProcessConfig()
    pc.rooms.method = _core.RoomMethod.kWallGraph
    g = _core.PostProcessor(pc).run(_core.StructuralMap.load(str(out / "map.json")))
    assert g.rooms_method == "wall_graph" and len(g.doors) == 0
    # The door leaves the wall graph one face for both rooms: one room of about 32 m² at most.
    assert len(g.rooms) <= 1


def test_room_scores_hand_cases():
    sq = _rect(0, 0, 2, 2)
    r = evaluate_rooms({"rooms": [{"polygon": sq}]}, {"rooms": [{"polygon": sq}]})
    assert r["rooms"]["f1"] == 1.0 and r["mean_iou"] == pytest.approx(1.0, abs=0.02)
    r = evaluate_rooms({"rooms": [{"polygon": _rect(1, 0, 3, 2)}]}, {"rooms": [{"polygon": sq}]})
    assert r["rooms"]["matched"] == 0 and r["mean_iou"] is None  # IoU 1/3; NaN becomes None
    r = evaluate_rooms({"rooms": [{"polygon": sq}, {"polygon": _rect(5, 0, 6, 1)}]}, {"rooms": [{"polygon": sq}]},
                       ignore=[_rect(4, -1, 7, 2)])
    assert r["ignored"] == [1] and r["rooms"]["precision"] == 1.0


def _iou_oracle(a, c):
    ix = max(0.0, min(a[2], c[2]) - max(a[0], c[0]))
    iy = max(0.0, min(a[3], c[3]) - max(a[1], c[1]))
    inter = ix * iy
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (c[2] - c[0]) * (c[3] - c[1]) - inter)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 8), st.floats(0, 8), st.floats(0.8, 3), st.floats(0.8, 3)), min_size=1,
                max_size=4),
       st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_room_matches_agree_with_exact_rectangle_iou(rects, dx, dy):
    """Disjoint-or-not rectangles and their shifted copies: every match the
    scorer makes has the exact IoU (within the raster's error), and a pair is
    matched exactly when its exact IoU is >= 0.5 (away from the threshold)."""
    truth = [(x, y, x + w, y + h) for x, y, w, h in rects]
    # Keep the truth disjoint (one owner per cell): drop any rectangle that overlaps an earlier one.
    kept = []
    for t in truth:
        if all(_iou_oracle(t, k) == 0 for k in kept):
            kept.append(t)
    pred = [(t[0] + dx, t[1] + dy, t[2] + dx, t[3] + dy) for t in kept]
    # 1 cm cells: a cell-wide error on each edge of a >= 0.8 m rectangle stays under 0.02 IoU.
    r = _core.evaluate_rooms([_rect(*p) for p in pred], [_rect(*t) for t in kept], cell_m=0.01)
    for i, j, iou in r["room_matches"]:
        assert iou == pytest.approx(_iou_oracle(pred[i], kept[j]), abs=0.02)
    for i, p in enumerate(pred):
        exact = _iou_oracle(p, kept[i])
        if abs(exact - 0.5) > 0.03:
            assert any(m[0] == i and m[1] == i for m in r["room_matches"]) == (exact >= 0.5)


def test_label_polygons_outline_the_cells():
    lab = np.zeros((10, 12), np.int32)
    lab[2:6, 3:9] = 1  # 6 x 4 cells
    polys = _core.label_polygons(lab, (0.0, 0.0), 0.5)
    assert len(polys) == 1 and polys[0].shape[1] == 2
    x, y = polys[0][:, 0], polys[0][:, 1]
    assert 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) == pytest.approx(6 * 4 * 0.25)
    with pytest.raises(TypeError, match="integer"):
        _core.label_polygons(lab.astype(float), (0.0, 0.0), 0.5)
    with pytest.raises(ValueError, match="2-D"):
        _core.label_polygons(lab[0], (0.0, 0.0), 0.5)
    with pytest.raises(ValueError, match="cell"):
        _core.label_polygons(lab, (0.0, 0.0), 0.0)


def test_bad_room_input_names_the_problem():
    with pytest.raises(ValueError, match=r"pred_rooms\[0\].*3 vertices"):
        _core.evaluate_rooms([np.zeros((2, 2))], [])
    with pytest.raises(ValueError, match="shape"):
        _core.evaluate_rooms([np.zeros((4, 3))], [])
    with pytest.raises(TypeError, match="float"):
        _core.evaluate_rooms([np.zeros((4, 2), np.int64)], [])
    with pytest.raises(ValueError, match="not finite"):
        _core.evaluate_rooms([_rect(0, 0, np.nan, 1)], [])
    with pytest.raises(ValueError, match="iou_threshold"):
        _core.evaluate_rooms([], [], iou_threshold=0.0)
    with pytest.raises(ValueError, match="rooms"):
        evaluate_rooms({"walls": []}, {"rooms": []})
    with pytest.raises(TypeError, match="StructuralMap"):
        evaluate_rooms(3, {"rooms": []})
    cfg = _core.FreeSpaceConfig()
    cfg.cell_m = -1
    with pytest.raises(ValueError, match="cell_m"):
        cfg.validate()
    with pytest.raises(ConfigError, match="door_max_m"):
        b.load_config(None, overrides={"post.rooms.segmentation.door_max_m": 0.1})
