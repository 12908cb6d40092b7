"""Floor-plan-free measures (bevstruct.realdata): hand-checked
answers on tiny inputs, a brute-force oracle for the distance search, and a
short run on a real CARMEN log when ../shared/data is present."""
import numpy as np
import pytest
from bevstruct import realdata as rd


def brute_distance(points, walls):
    d = np.full(len(points), np.inf)
    for w in walls:
        d = np.minimum(d, rd.point_segment_distance(points, np.repeat(w[None], len(points), axis=0)))
    return d


def test_explained_by_hand():
    walls = [[0, 0, 1, 0]]
    pts = [[0.5, 0.05],   # 5 cm off the middle: in
           [0.5, 0.2],    # 20 cm: out
           [1.08, 0.0],   # 8 cm past the end: in (distance to the end point)
           [1.0, 0.11]]   # 11 cm above the end: out
    assert rd.explained_share(pts, walls, 0.10) == pytest.approx(0.5)
    assert rd.explained_share(pts, [], 0.10) == 0.0
    assert np.isnan(rd.explained_share(np.zeros((0, 2)), walls))


def test_distance_matches_brute_force():
    rng = np.random.default_rng(3)
    walls = rng.uniform(-3, 3, (25, 4))
    walls[0] = [1, 1, 1, 1]          # zero-length wall
    walls[1] = [-2, 0, 2, 0]         # through the origin, horizontal
    walls[2] = [0, -2, 0, 2]         # vertical
    pts = rng.uniform(-3.5, 3.5, (3000, 2))
    for tol in (0.05, 0.1, 0.3):
        got = rd.distance_to_walls(pts, walls, tol)
        ref = brute_distance(pts, walls)
        inside = ref <= tol
        np.testing.assert_allclose(got[inside], ref[inside], atol=1e-12)
        assert np.all(np.isinf(got[~inside]))


def test_supported_by_hand():
    wall = [[0, 0, 1, 0]]  # 20 bins of 5 cm
    xs = np.arange(0.005, 0.5, 0.01)
    near = np.column_stack([xs, np.full_like(xs, 0.03)])     # 3 cm off: supports bins 0..9
    far = np.column_stack([xs + 0.5, np.full_like(xs, 0.06)])  # 6 cm off: supports nothing
    assert rd.supported_share(np.vstack([near, far]), wall, 0.05, 0.05, along_m=0) == pytest.approx(0.5)
    bins = rd.supported_bins(near, wall, 0.05, 0.05, along_m=0)[0]
    assert bins[:10].all() and not bins[10:].any()
    # with the default 15 cm along the wall, 3 more samples past the last return
    bins = rd.supported_bins(near, wall)[0]
    assert bins[:13].all() and not bins[13:].any()
    # a point beyond the end does not support the last bin
    assert rd.supported_share([[1.02, 0.0]], wall) == 0.0


def test_supported_forgives_return_spacing_but_not_a_doorway():
    wall = [[0, 0, 6, 0]]
    # returns 17 cm apart (1 deg beams at 10 m), 2 cm off the line, with a 0.9 m doorway at 3.0-3.9 m
    xs = np.array([x for x in np.arange(0.0, 6.0 + 1e-9, 0.17) if not 3.0 < x < 3.9])
    pts = np.column_stack([xs, np.full_like(xs, 0.02)])
    bins = rd.supported_bins(pts, wall)[0]
    centres = (np.arange(len(bins)) + 0.5) * 0.05
    assert bins[(centres < 2.9) | (centres > 4.0)].all()
    gap = ~bins
    assert gap.sum() * 0.05 >= 0.3 and gap[(centres > 3.2) & (centres < 3.7)].all()
    # the old rule (along_m = 0) calls two thirds of the spaced wall unsupported
    assert rd.supported_share(pts, wall, along_m=0) < 0.4


def test_supported_bins_match_a_brute_force_oracle():
    rng = np.random.default_rng(3)
    walls = rng.uniform(-3, 3, (5, 4))
    pts = rng.uniform(-3, 3, (400, 2))
    for tol, along in ((0.05, 0.15), (0.2, 0.0), (0.1, 0.4)):
        got = rd.supported_bins(pts, walls, tol, 0.05, along)
        for (x1, y1, x2, y2), b in zip(walls, got):
            L = np.hypot(x2 - x1, y2 - y1)
            u = np.array([x2 - x1, y2 - y1]) / L
            q = pts - [x1, y1]
            s, d = q @ u, np.abs(q @ [-u[1], u[0]])
            ok = (d <= tol) & (s >= 0) & (s <= L)
            n = len(b)
            c = np.minimum((np.arange(n) + 0.5) * 0.05, L)
            if along == 0:
                ref = np.zeros(n, bool)
                ref[np.minimum((s[ok] / 0.05).astype(int), n - 1)] = True
            else:
                ref = np.array([np.any(np.abs(s[ok] - ck) <= along + 1e-12) for ck in c])
            np.testing.assert_array_equal(b, ref)


def test_supported_short_last_bin_and_direction():
    wall = [[0.12, 0, 0, 0]]  # drawn right to left: bins from p1 = (0.12, 0): 5, 5 and 2 cm
    assert rd.supported_share([[0.01, 0.0]], wall, 0.05, 0.05, along_m=0) == pytest.approx(0.02 / 0.12)
    assert rd.supported_share([[0.11, 0.0]], wall, 0.05, 0.05, along_m=0) == pytest.approx(0.05 / 0.12)
    # length-weighted over walls: a 1 m wall fully supported, a 3 m wall not at all
    walls = [[0, 0, 1, 0], [0, 5, 3, 5]]
    xs = np.arange(0.0, 1.0, 0.02)
    assert rd.supported_share(np.column_stack([xs, 0 * xs]), walls) == pytest.approx(0.25)
    assert np.isnan(rd.supported_share([[0, 0]], []))


def test_static_mask_rules():
    place = [2.0, 3.0]
    pts = np.array([place, place, place,            # wall: scans 0, 20, 40 -> static
                    [5.0, 5.0], [5.02, 5.01], [5.0, 4.99],  # person: scans 5, 6, 7 (span 2) -> not
                    [8.0, 8.0], [8.0, 8.0],            # seen by 2 scans only -> not
                    [2.09, 3.0]])                      # neighbour cell of the wall point -> static
    ids = np.array([0, 20, 40, 5, 6, 7, 3, 50, 60])
    m = rd.static_mask(pts, ids, cell_m=0.10, min_scans=3, min_span=10)
    assert m.tolist() == [True, True, True, False, False, False, False, False, True]
    # the same scan repeated does not count as several scans
    m2 = rd.static_mask([place] * 5, [4] * 5, min_scans=2, min_span=0)
    assert not m2.any()
    with pytest.raises(ValueError):
        rd.static_mask([[0, 0]], [1, 2])
    with pytest.raises(ValueError):
        rd.static_mask([[np.nan, 0]], [1])
    assert rd.static_mask(np.zeros((0, 2)), []).shape == (0,)


def test_score_map_perfect_square_room():
    # a 4 x 4 m room scanned from 12 places: every endpoint on a wall
    walls = np.array([[0, 0, 4, 0], [4, 0, 4, 4], [4, 4, 0, 4], [0, 4, 0, 0]], float)
    rng = np.random.default_rng(0)
    pts, ids = [], []
    for scan in range(12):
        t = rng.uniform(0, 1, 400)
        w = walls[rng.integers(0, 4, 400)]
        pts.append(w[:, :2] + t[:, None] * (w[:, 2:] - w[:, :2]) + rng.normal(0, 0.01, (400, 2)))
        ids.append(np.full(400, scan * 5))
    sc = rd.score_map({"walls": [{"p1": w[:2].tolist(), "p2": w[2:].tolist()} for w in walls]},
                      np.concatenate(pts), np.concatenate(ids))
    assert sc.explained > 0.999
    assert sc.supported > 0.98
    assert sc.wall_length_m == pytest.approx(16.0)
    # a phantom wall through the middle halves nothing explained but is unsupported
    phantom = np.vstack([walls, [[0.5, 2, 3.5, 2]]])
    sc2 = rd.score_map(phantom, np.concatenate(pts), np.concatenate(ids))
    assert sc2.supported == pytest.approx(sc.supported * 16 / 19, abs=0.01)


def test_real_carmen_short_run(shared_data, tmp_path):
    import bevstruct as b

    path = shared_data / "carmen" / "freiburg-101-corrected.log.gz"
    ds = b.open_dataset(path)

    class First:  # the first 40 scans keep it fast
        def __len__(self):
            return 40

        def __getitem__(self, i):
            return ds[i]

    cfg = b.load_config(None, overrides={"detector": "ransac"})
    d = rd.run_and_measure(First(), cfg, tmp_path, every=2, title="freiburg-101")
    assert (tmp_path / "map.json").is_file() and (tmp_path / "realdata.png").is_file()
    assert d["frames"] == 20 and d["static_points"] > 0
    assert 0.0 <= d["explained"] <= 1.0
    if d["walls"]:
        assert 0.0 <= d["supported"] <= 1.0


def _transform_walls(w, x, y, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    return np.hstack([w[:, :2] @ R.T + [x, y], w[:, 2:] @ R.T + [x, y]])


def test_wall_offset_recovers_known_motion():
    # an L-shaped flat (asymmetric, so the quarter-turn candidates differ)
    room = np.array([[0, 0, 6, 0], [6, 0, 6, 3], [6, 3, 2.5, 3], [2.5, 3, 2.5, 5], [2.5, 5, 0, 5], [0, 5, 0, 0],
                     [4, 0, 4, 1.5]], float)
    for x, y, yaw in ((1.2, -0.7, 0.3), (-2.0, 0.5, -1.1), (0.0, 0.0, 0.0)):
        # scan 2 sees the room from a pose (x, y, yaw): its walls are the room in that frame
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s], [s, c]])
        inv_t = -R.T @ np.array([x, y])
        w2 = _transform_walls(room, *inv_t, -yaw)
        ex, ey, eyaw, score = rd.wall_offset(room, w2)
        assert np.angle(np.exp(1j * (eyaw - yaw))) == pytest.approx(0.0, abs=1e-6)
        assert (ex, ey) == pytest.approx((x, y), abs=0.05)
        assert score == pytest.approx(1.0)
    with pytest.raises(ValueError):
        rd.wall_offset(room, [])


def _line(a, b, step=0.02):
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = int(round(np.linalg.norm(b - a) / step)) + 1
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def test_refine_map_refits_splits_and_keeps():
    """A map wall 4 cm off its points that bridges a 0.9 m door: refitted onto
    the points and split at the door (first piece keeps the id, the second gets
    a new one above every id); a wall with no points nearby is kept as it is."""
    pts = np.vstack([_line([0, 0], [3, 0]), _line([3.9, 0], [6, 0])])
    m = {"walls": [{"id": 4, "p1": [0.0, 0.04], "p2": [6.0, 0.04], "rho": 0.04, "alpha": 1.5708, "hits": 9},
                   {"id": 9, "p1": [0.0, 5.0], "p2": [4.0, 5.0], "rho": 5.0, "alpha": 1.5708, "hits": 3}],
         "columns": [{"id": 11, "center": [9.0, 9.0], "radius": 0.2}], "rooms": []}
    out = rd.refine_map(m, pts)
    ws = out["walls"]
    assert [w["id"] for w in ws] == [4, 12, 9]
    assert [w["refined_from"] for w in ws] == [4, 4, 9]
    assert ws[0]["refit"] and ws[1]["refit"] and not ws[2]["refit"]
    assert abs(ws[0]["p1"][1]) < 1e-6 and abs(ws[1]["p2"][1]) < 1e-6
    assert ws[0]["p2"][0] == pytest.approx(3.0, abs=0.06) and ws[1]["p1"][0] == pytest.approx(3.9, abs=0.06)
    assert ws[0]["rho"] == pytest.approx(0.0, abs=1e-6) and ws[0]["hits"] == 9
    assert ws[2]["p1"] == [0.0, 5.0] and ws[2]["p2"] == [4.0, 5.0]
    assert out["refine"]["walls_in"] == 2 and out["refine"]["walls_out"] == 3 and out["refine"]["dropped"] == 0
    assert m["walls"][0]["p1"] == [0.0, 0.04]  # the input map is not changed
    # A wider bridge keeps the door closed; the supported share of the refined map is 1.
    assert len(rd.refine_map(m, pts, max_gap_m=1.0)["walls"]) == 2
    assert rd.supported_share(pts, rd.walls_array({"walls": ws[:2]})) == pytest.approx(1.0)


def test_refine_map_bad_input():
    m = {"walls": [{"id": 1, "p1": [0.0, 0.0], "p2": [1.0, 0.0]}]}
    with pytest.raises(ValueError, match="no field"):
        rd.refine_map(m, np.zeros((3, 2)), max_gapp_m=1.0)
    with pytest.raises(ValueError, match="max_gap_m"):
        rd.refine_map(m, np.zeros((3, 2)), max_gap_m=-1.0)
    with pytest.raises(ValueError, match="non-finite"):
        rd.refine_map(m, np.array([[0.0, np.nan]]))
    with pytest.raises(ValueError, match="shape"):
        rd.refine_map(m, np.zeros(4))
    with pytest.raises(TypeError, match="map.json dict"):
        rd.refine_map([[0, 0, 1, 0]], np.zeros((3, 2)))
    assert rd.refine_map({"walls": []}, np.zeros((0, 2)))["walls"] == []


def test_refine_map_min_scans_needs_distinct_scans():
    """A stretch seen by one scan only does not hold the wall up with min_scans=2."""
    a = _line([0, 0], [3, 0])
    b = _line([3.02, 0], [6, 0])
    pts = np.vstack([a, a, b])
    ids = np.concatenate([np.zeros(len(a), int), np.ones(len(a), int), np.full(len(b), 5)])
    m = {"walls": [{"id": 1, "p1": [0.0, 0.0], "p2": [6.0, 0.0]}]}
    assert len(rd.refine_map(m, pts, scan_ids=ids)["walls"]) == 1
    out = rd.refine_map(m, pts, scan_ids=ids, min_scans=2)["walls"]
    assert len(out) == 1 and out[0]["p2"][0] == pytest.approx(3.0, abs=0.06)
    with pytest.raises(ValueError, match="scan ids"):
        rd.refine_map(m, pts, min_scans=2)
    with pytest.raises(ValueError, match="scan_ids: expected shape"):
        rd.refine_map(m, pts, scan_ids=ids[:-1], min_scans=2)


def _scans(segments, scans=4, step=0.02, jitter=0.005, seed=0):
    """Points of each segment as seen by `scans` scans (a little noise), with scan ids."""
    rng = np.random.default_rng(seed)
    pts, ids = [], []
    for s in range(scans):
        for a, b in segments:
            p = _line(a, b, step) + rng.normal(0.0, jitter, (1, 2))
            pts.append(p)
            ids.append(np.full(len(p), s))
    return np.vstack(pts), np.concatenate(ids)


def test_complete_map_adds_an_unmapped_wall_only():
    """The map has wall A; the points show A and an unmapped wall B (vertical,
    4 m) and a single-scan stretch C (a person passing). complete_map adds B
    (a new id above every id, cut to its points) and nothing for A or C."""
    A, B = ([0.0, 0.0], [6.0, 0.0]), ([8.0, 1.0], [8.0, 5.0])
    pts, ids = _scans([A, B])
    c = _line([2.0, 3.0], [4.0, 3.0])
    pts, ids = np.vstack([pts, c]), np.concatenate([ids, np.full(len(c), 9)])
    m = {"walls": [{"id": 3, "p1": [0.0, 0.0], "p2": [6.0, 0.0], "hits": 7}],
         "columns": [{"id": 5, "center": [20.0, 20.0], "radius": 0.2}], "rooms": []}
    out = rd.complete_map(m, pts, ids)
    ws = out["walls"]
    assert ws[0] == m["walls"][0] and len(m["walls"]) == 1  # the map's walls as they were, input not changed
    added = [w for w in ws if w.get("added_by") == "complete"]
    assert len(added) == 1 and added[0]["id"] == 6 and added[0]["status"] == "confirmed"
    p1, p2 = sorted([added[0]["p1"], added[0]["p2"]], key=lambda p: p[1])
    assert p1[0] == pytest.approx(8.0, abs=0.03) and p2[0] == pytest.approx(8.0, abs=0.03)
    assert p1[1] == pytest.approx(1.0, abs=0.1) and p2[1] == pytest.approx(5.0, abs=0.1)
    assert out["complete"]["added"] == 1 and out["complete"]["added_length_m"] == pytest.approx(4.0, abs=0.2)
    # Every static endpoint is now explained; before, B's were not.
    st = rd.static_mask(pts, ids)
    assert rd.explained_share(pts[st], rd.walls_array(m)) < 0.7
    assert rd.explained_share(pts[st], rd.walls_array(out)) == pytest.approx(1.0)
    # A map that explains everything gets nothing; the same input gives the same map.
    assert rd.complete_map(out, pts, ids)["complete"]["added"] == 0
    assert rd.complete_map(m, pts, ids) == out


def test_complete_map_degenerate_and_bad_input():
    m = {"walls": []}
    assert rd.complete_map(m, np.zeros((0, 2)), np.zeros(0, int))["walls"] == []
    # a map with no walls at all: the wall is found through the origin, at any angle
    pts, ids = _scans([([-2.0, -2.0], [2.0, 2.0])])
    out = rd.complete_map(m, pts, ids)
    assert len(out["walls"]) == 1 and out["walls"][0]["rho"] == pytest.approx(0.0, abs=0.03)
    with pytest.raises(ValueError, match="scan_ids are required"):
        rd.complete_map(m, pts, None)
    with pytest.raises(ValueError, match="scan_ids shape"):
        rd.complete_map(m, pts, ids[:-1])
    with pytest.raises(ValueError, match="non-finite"):
        rd.complete_map(m, np.array([[0.0, np.inf]]), np.zeros(1, int))
    with pytest.raises(ValueError, match="resolution_m"):
        rd.complete_map(m, pts, ids, resolution_m=0.0)
    with pytest.raises(ValueError, match="too coarse"):
        rd.complete_map(m, pts, ids, resolution_m=2.0)
    with pytest.raises(ValueError, match="min_length_m"):
        rd.complete_map(m, pts, ids, min_length_m=float("nan"))
    with pytest.raises(ValueError, match="votes_m"):
        rd.complete_map(m, pts, ids, votes_m=-1.0)
    assert out["complete"]["hough_threshold"] == 16  # 0.8 m of votes at 5 cm/px
    with pytest.raises(ValueError, match="16384 px"):
        rd.complete_map(m, np.array([[0.0, 0.0], [5000.0, 0.0]] * 3), np.arange(6), resolution_m=0.05)
    with pytest.raises(TypeError, match="map.json dict"):
        rd.complete_map([[0, 0, 1, 0]], pts, ids)


def _carmen_trace():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "carmen_trace.py"
    spec = importlib.util.spec_from_file_location("carmen_trace", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_carmen_trace_nearest_wall_matches_brute_force():
    nearest_wall = _carmen_trace().nearest_wall
    rng = np.random.default_rng(3)
    W = rng.uniform(-5, 5, (17, 4))
    W[3, 2:] = W[3, :2]  # a zero-length wall is its point
    P = rng.uniform(-6, 6, (4100, 2))  # more than one chunk
    d, inside = nearest_wall(P, W, chunk=1000)
    brute = np.stack([rd.point_segment_distance(P, np.repeat(w[None], len(P), 0)) for w in W], 1)
    np.testing.assert_allclose(d, brute.min(1), atol=1e-12)
    # beside a wall or past its end
    d2, in2 = nearest_wall(np.array([[1.0, 0.3], [2.5, 0.0], [-0.2, -0.1]]), np.array([[0.0, 0, 2, 0]]))
    np.testing.assert_allclose(d2, [0.3, 0.5, np.hypot(0.2, 0.1)])
    assert in2.tolist() == [True, False, False]


def test_the_runner_does_not_depend_on_the_measures():
    """bevstruct.runner and every bevstruct module it imports, directly or
    not, never import bevstruct.realdata (realdata imports the runner)."""
    import ast
    from pathlib import Path

    pkg = Path(rd.__file__).parent

    def imports(name):
        tree = ast.parse((pkg / f"{name}.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    yield node.module.split(".")[0]
                else:
                    yield from (a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bevstruct."):
                yield node.module.split(".")[1]

    seen, todo = set(), ["runner"]
    while todo:
        name = todo.pop()
        if name in seen or not (pkg / f"{name}.py").is_file():
            continue
        seen.add(name)
        todo.extend(imports(name))
    assert {"runner", "refine", "eval", "config"} <= seen
    assert "realdata" not in seen
    assert "runner" in set(imports("realdata"))
