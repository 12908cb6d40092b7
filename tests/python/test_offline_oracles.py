"""The offline steps in C++ (bevstruct._core: static_mask, distance_to_walls,
point_segment_distance, complete_walls, wall_offset) against numpy/scipy
oracles: the former pure-Python implementations, kept here only as oracles.
static_mask must agree exactly, the distances within 1e-9, complete_map must
add the same walls; wall_offset (whose dominant direction is now the
Manhattan optimiser's, not the circular mean of 4θ) must recover known SE(2)
motions. Randomness is seeded; hypothesis is derandomised."""
import numpy as np
import pytest
from bevstruct import _core
from bevstruct import realdata as rd

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SETTINGS = dict(derandomize=True, deadline=None, max_examples=200, suppress_health_check=[HealthCheck.too_slow])


# ---- oracles: the former numpy / scipy implementations -------------------------------------------

def np_point_segment_distance(points, segs):
    a, b = segs[:, :2], segs[:, 2:]
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", points - a, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
    return np.hypot(*(points - (a + t[:, None] * ab)).T)


def np_distance_to_walls(points, walls, max_m):
    from scipy.spatial import cKDTree

    p = np.asarray(points, float).reshape(-1, 2)
    w = np.asarray(walls, float).reshape(-1, 4)
    out = np.full(len(p), np.inf)
    if len(p) == 0 or len(w) == 0:
        return out
    h = max_m / 2.0
    pts, idx = [], []
    for k, (x1, y1, x2, y2) in enumerate(w):
        n = max(1, int(np.ceil(np.hypot(x2 - x1, y2 - y1) / h)))
        t = np.linspace(0.0, 1.0, n + 1)
        pts.append(np.column_stack([x1 + t * (x2 - x1), y1 + t * (y2 - y1)]))
        idx.append(np.full(n + 1, k))
    samples, owner = np.concatenate(pts), np.concatenate(idx)
    pairs = cKDTree(samples).query_ball_point(p, float(np.hypot(max_m, h / 2)) + 1e-9)
    lens = np.fromiter((len(x) for x in pairs), dtype=np.int64, count=len(p))
    if lens.sum() == 0:
        return out
    pi = np.repeat(np.arange(len(p)), lens)
    si = np.fromiter((s for x in pairs for s in x), dtype=np.int64, count=int(lens.sum()))
    key = np.unique(pi * len(w) + owner[si])
    pi, wi = key // len(w), key % len(w)
    np.minimum.at(out, pi, np_point_segment_distance(p[pi], w[wi]))
    out[out > max_m] = np.inf
    return out


def np_static_mask(points, scan_ids, cell_m=0.10, min_scans=3, min_span=2):
    p = np.asarray(points, float).reshape(-1, 2)
    sid = np.asarray(scan_ids, dtype=np.int64).reshape(-1)
    if len(p) == 0:
        return np.zeros(0, dtype=bool)
    c = np.floor(p / cell_m).astype(np.int64)
    c -= c.min(axis=0) - 1
    W = int(c[:, 0].max()) + 2
    cell = c[:, 1] * W + c[:, 0]
    pair = np.unique(np.column_stack([cell, sid]), axis=0)
    offs = np.array([dy * W + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    blk = (pair[:, 0][:, None] + offs[None, :]).reshape(-1)
    bsid = np.repeat(pair[:, 1], len(offs))
    bp = np.unique(np.column_stack([blk, bsid]), axis=0)
    bcell, binv = np.unique(bp[:, 0], return_inverse=True)
    bcnt = np.bincount(binv)
    blo = np.full(len(bcell), np.iinfo(np.int64).max)
    bhi = np.full(len(bcell), np.iinfo(np.int64).min)
    np.minimum.at(blo, binv, bp[:, 1])
    np.maximum.at(bhi, binv, bp[:, 1])
    good = (bcnt >= min_scans) & (bhi - blo >= min_span)
    return good[np.searchsorted(bcell, cell)]


def np_complete_walls(walls, p, sid, tol_m=0.10, resolution_m=0.05, min_length_m=0.6, min_scans=2, votes_m=0.8):
    """The added segments of the former complete_map, (K, 4), and its candidate count."""
    W = np.asarray(walls, float).reshape(-1, 4)
    st_ = np_static_mask(p, sid)
    P, S = p[st_], sid[st_]
    far = np_distance_to_walls(P, W, 2 * tol_m) > tol_m if len(W) else np.ones(len(P), bool)
    U = P[far]
    if len(U) < 2:
        return np.zeros((0, 4)), 0
    c = 0.5 * (U.min(axis=0) + U.max(axis=0))
    half = float(np.abs(U - c).max()) + 4 * resolution_m
    grid = _core.BevGrid.centered(resolution_m, half)
    px = np.floor(np.asarray(grid.metric_to_pixel(U - c)) + 0.5).astype(np.int64)  # the nearest pixel centre
    ok = (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] < grid.width_px) & (px[:, 1] < grid.height_px)
    img = np.zeros((grid.height_px, grid.width_px), np.uint8)
    img[px[ok, 1], px[ok, 0]] = 255
    hc = _core.HoughConfig()
    hc.threshold = max(2, int(round(votes_m / resolution_m)))
    lines = np.asarray(_core.HoughDetector(hc).run(image=img, grid=grid)["walls"], dtype=np.float64).reshape(-1, 4)
    lines = lines[np.hypot(lines[:, 2] - lines[:, 0], lines[:, 3] - lines[:, 1]) >= min_length_m] + np.r_[c, c]
    if len(lines) == 0:
        return np.zeros((0, 4)), 0
    cfg = _core.WallRefineConfig()
    cfg.min_scans = min_scans
    rows = _core.refine_walls(lines, P, cfg, S)
    return rows[rows[:, 6] == 1, :4], len(lines)


# ---- static_mask ----------------------------------------------------------------------------------

@settings(**SETTINGS)
@given(st.lists(st.tuples(st.integers(-12, 12), st.integers(-12, 12), st.integers(0, 9)), min_size=1, max_size=80),
       st.floats(0.01, 0.2), st.integers(1, 5), st.integers(0, 6))
def test_static_mask_equals_the_numpy_rule(cells, cell_m, min_scans, min_span):
    """Points on a coarse lattice (so cells and neighbour blocks collide) with few scan ids."""
    a = np.array(cells, float)
    pts = a[:, :2] * 0.047 + 0.003
    ids = a[:, 2].astype(np.int64) * 3 - 7
    got = rd.static_mask(pts, ids, cell_m=cell_m, min_scans=min_scans, min_span=min_span)
    assert got.dtype == bool
    np.testing.assert_array_equal(got, np_static_mask(pts, ids, cell_m, min_scans, min_span))


def test_static_mask_equals_the_numpy_rule_on_a_large_seeded_cloud():
    rng = np.random.default_rng(11)
    pts = np.vstack([rng.uniform(-30, 30, (20000, 2)), rng.normal([4.0, -2.0], 0.3, (5000, 2))])
    ids = rng.integers(0, 400, len(pts))
    for kw in ({}, {"cell_m": 0.25, "min_scans": 5, "min_span": 40}, {"cell_m": 0.03, "min_scans": 1, "min_span": 0}):
        m = rd.static_mask(pts, ids, **kw)
        np.testing.assert_array_equal(m, np_static_mask(pts, ids, **kw))
        assert 0 < m.sum() < len(m) or kw.get("min_scans") == 1


def test_static_mask_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="scan_ids"):
        rd.static_mask([[0, 0]], [1, 2])
    with pytest.raises(ValueError, match="cell_m"):
        rd.static_mask([[0, 0]], [1], cell_m=0.0)
    with pytest.raises(TypeError, match="scan_ids"):
        _core.static_mask(np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="points"):
        _core.static_mask(np.zeros((2, 3)), np.zeros(2, int))
    with pytest.raises(TypeError, match="points"):
        _core.static_mask(np.zeros((2, 2), int), np.zeros(2, int))
    cfg = _core.StaticPointsConfig()
    cfg.min_scans = 0
    with pytest.raises(ValueError, match="StaticPointsConfig.min_scans"):
        cfg.validate()
    with pytest.raises(ValueError, match="beyond 2\\^30 cells"):
        rd.static_mask([[1e12, 0.0]], [0])


# ---- distances ------------------------------------------------------------------------------------

def _random_walls(rng, n):
    w = rng.uniform(-4, 4, (n, 4))
    w[0] = [1, 1, 1, 1]      # zero-length
    w[1] = [-3, 0, 3, 0]     # horizontal through the origin
    w[2] = [0, -3, 0, 3]     # vertical
    w[3] = [-50, -50, 60, 40]  # long and oblique
    return w


@pytest.mark.parametrize("seed", range(5))
def test_distance_to_walls_equals_the_kd_tree_oracle(seed):
    rng = np.random.default_rng(seed)
    walls = _random_walls(rng, 30)
    pts = rng.uniform(-5, 5, (4000, 2))
    for max_m in (0.02, 0.1, 0.3, 2.0):
        got = rd.distance_to_walls(pts, walls, max_m)
        ref = np_distance_to_walls(pts, walls, max_m)
        np.testing.assert_array_equal(np.isinf(got), np.isinf(ref))
        fin = np.isfinite(ref)
        assert fin.any() and (~fin).any()
        np.testing.assert_allclose(got[fin], ref[fin], rtol=0, atol=1e-9)


def test_distance_to_walls_edge_cases():
    assert np.isinf(rd.distance_to_walls([[0.0, 0.0]], np.zeros((0, 4)), 0.1)).all()
    assert rd.distance_to_walls(np.zeros((0, 2)), [[0, 0, 1, 0]], 0.1).shape == (0,)
    # far from the origin: the grid's cells stay exact
    got = rd.distance_to_walls([[1e6 + 0.5, 2e6 + 0.05]], [[1e6, 2e6, 1e6 + 1, 2e6]], 0.1)
    assert got[0] == pytest.approx(0.05, abs=1e-6)
    with pytest.raises(ValueError, match="max_m"):
        rd.distance_to_walls([[0.0, 0.0]], [[0, 0, 1, 0]], 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        rd.distance_to_walls([[0.0, np.nan]], [[0, 0, 1, 0]], 0.1)
    with pytest.raises(ValueError, match="walls: expected shape"):
        _core.distance_to_walls(np.zeros((1, 2)), np.zeros((1, 3)), 0.1)


def test_point_segment_distance_equals_numpy():
    rng = np.random.default_rng(4)
    segs = rng.uniform(-2, 2, (500, 4))
    segs[:20, 2:] = segs[:20, :2]  # zero-length
    pts = rng.uniform(-3, 3, (500, 2))
    np.testing.assert_allclose(rd.point_segment_distance(pts, segs), np_point_segment_distance(pts, segs),
                               rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="row-wise"):
        rd.point_segment_distance(pts, segs[:-1])


# ---- complete_map ---------------------------------------------------------------------------------

def _scene(seed):
    """Walls seen by several scans (with noise), a few single-scan strokes, clutter."""
    rng = np.random.default_rng(seed)
    segs = [([0, 0], [8, 0]), ([8, 0], [8, 5]), ([8, 5], [3, 5]), ([3, 5], [3, 7.5]), ([0, 7.5], [0, 0]),
            ([5, 2], [6.5, 3.5]), ([-4, -3], [-4, 2])]
    pts, ids = [], []
    for s in range(6):
        for a, b in segs:
            a, b = np.array(a, float), np.array(b, float)
            n = int(np.linalg.norm(b - a) / 0.03)
            t = np.sort(rng.uniform(0, 1, n))
            keep = rng.uniform(0, 1, n) < 0.8
            q = a + t[keep, None] * (b - a) + rng.normal(0, 0.01, (keep.sum(), 2))
            pts.append(q)
            ids.append(np.full(len(q), 3 * s))
    for k in range(3):  # a person passing: one scan each
        q = np.array([1.0 + k, 3.0]) + np.linspace(0, 1, 40)[:, None] * [1.5, 0.2]
        pts.append(q)
        ids.append(np.full(len(q), 100 + k))
    q = rng.uniform(-5, 9, (300, 2))
    pts.append(q)
    ids.append(rng.integers(0, 20, len(q)))
    return np.vstack(pts), np.concatenate(ids)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("mapped", [0, 2, 5])
def test_complete_map_adds_the_walls_of_the_former_implementation(seed, mapped):
    pts, ids = _scene(seed)
    room = [[0, 0, 8, 0], [8, 0, 8, 5], [8, 5, 3, 5], [3, 5, 3, 7.5], [0, 7.5, 0, 0]][:mapped]
    m = {"walls": [{"id": i, "p1": w[:2], "p2": w[2:]} for i, w in enumerate(room)]}
    out = rd.complete_map(m, pts, ids)
    ref, ncand = np_complete_walls(np.array(room, float).reshape(-1, 4), pts, ids)
    added = [w for w in out["walls"] if w.get("added_by") == "complete"]
    assert len(ref) > 0 and out["complete"]["candidates"] == ncand
    assert out["complete"]["added"] == len(ref) == len(added)
    np.testing.assert_array_equal(np.array([[*w["p1"], *w["p2"]] for w in added]), ref)
    assert [w["id"] for w in added] == list(range(mapped, mapped + len(added)))


def test_complete_map_detector_config_and_refine_overrides_reach_the_core():
    pts, ids = _scene(1)
    m = {"walls": []}
    hc = _core.HoughConfig()
    hc.threshold = 100000  # no line has that many votes
    out = rd.complete_map(m, pts, ids, detector_config=hc)
    assert out["complete"]["hough_threshold"] == 100000 and out["complete"]["candidates"] == 0
    assert "added_length_m" not in out["complete"] and out["walls"] == []
    base = rd.complete_map(m, pts, ids)
    assert base["complete"]["hough_threshold"] == 16 and base["complete"]["added"] > 0
    # a refiner that needs more points than any line has adds nothing, but the candidates stay
    few = rd.complete_map(m, pts, ids, min_points=10**6)
    assert few["complete"]["candidates"] == base["complete"]["candidates"] and few["complete"]["added"] == 0
    assert few["complete"]["added_length_m"] == 0.0
    with pytest.raises(ValueError, match="no field"):
        rd.complete_map(m, pts, ids, min_pointz=3)


def test_complete_map_bad_input_from_the_core():
    cfg = _core.MapCompleteConfig()
    cfg.resolution_m = 0.8
    with pytest.raises(ValueError, match="MapCompleteConfig.resolution_m"):
        cfg.validate()
    cfg = _core.MapCompleteConfig()
    with pytest.raises(ValueError, match="scan_ids: expected shape"):
        _core.complete_walls(np.zeros((0, 4)), np.zeros((3, 2)), np.zeros(2, int), cfg)
    with pytest.raises(TypeError, match="scan_ids"):
        _core.complete_walls(np.zeros((0, 4)), np.zeros((3, 2)), np.zeros(3), cfg)
    with pytest.raises(ValueError, match="int32"):
        _core.complete_walls(np.zeros((0, 4)), np.zeros((1, 2)), np.array([2**40]), cfg)
    assert cfg.hough is None and cfg.hough_config().threshold == 16
    hc = _core.HoughConfig()
    hc.threshold = 7
    cfg.hough = hc
    assert cfg.hough_config().threshold == 7
    assert cfg.refine.min_scans == 2


# ---- wall_offset ----------------------------------------------------------------------------------

def _transform(w, x, y, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    return np.hstack([w[:, :2] @ R.T + [x, y], w[:, 2:] @ R.T + [x, y]])


def _as_seen_from(walls, x, y, yaw):
    """The walls in the frame of a sensor at pose (x, y, yaw) of the walls' frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    inv_t = -np.array([[c, s], [-s, c]]) @ [x, y]
    return _transform(walls, *inv_t, -yaw)


FLAT = np.array([[0, 0, 6, 0], [6, 0, 6, 3], [6, 3, 2.5, 3], [2.5, 3, 2.5, 5], [2.5, 5, 0, 5], [0, 5, 0, 0],
                 [4, 0, 4, 1.5]], float)


@settings(**SETTINGS)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-np.pi, np.pi), st.floats(-0.6, 0.6))
def test_wall_offset_recovers_a_known_motion(x, y, yaw, tilt):
    """An L-shaped flat, itself tilted by `tilt` (so its dominant direction is anywhere), seen from (x, y, yaw)."""
    room = _transform(FLAT, 0.3, -0.2, tilt)
    w2 = _as_seen_from(room, x, y, yaw)
    ex, ey, eyaw, score = rd.wall_offset(room, w2)
    assert np.angle(np.exp(1j * (eyaw - yaw))) == pytest.approx(0.0, abs=1e-6)
    assert (ex, ey) == pytest.approx((x, y), abs=0.05)
    assert score == pytest.approx(1.0)
    assert -np.pi < eyaw <= np.pi


@pytest.mark.parametrize("yaw", [np.pi / 4 - 1e-4, -np.pi / 4 + 1e-4, np.pi / 4 + 1e-4, 3 * np.pi / 4, np.pi / 2, -np.pi])
def test_wall_offset_at_the_quarter_turn_wraps(yaw):
    """Yaws where the map-2 dominant direction wraps around 0 / π/2 (and π/4, where the old (−π/4, π/4] range wrapped)."""
    for tilt in (0.0, np.pi / 4, -1e-4, np.pi / 2 - 1e-4):
        room = _transform(FLAT, 0, 0, tilt)
        ex, ey, eyaw, score = rd.wall_offset(room, _as_seen_from(room, 0.7, -1.1, yaw))
        assert np.angle(np.exp(1j * (eyaw - yaw))) == pytest.approx(0.0, abs=1e-6)
        assert (ex, ey) == pytest.approx((0.7, -1.1), abs=0.05) and score == pytest.approx(1.0)


def test_wall_offset_vertical_walls_only_and_one_direction():
    """Only vertical walls (one direction): yaw up to a half turn, the shift across them only."""
    corridor = np.array([[0, 0, 0, 9], [2.2, 1, 2.2, 7], [5.0, -1, 5.0, 3]], float)
    x, y, yaw = 0.6, 1.4, 0.25
    ex, ey, eyaw, score = rd.wall_offset(corridor, _as_seen_from(corridor, x, y, yaw))
    assert np.angle(np.exp(2j * (eyaw - yaw))) == pytest.approx(0.0, abs=1e-6)
    assert score == pytest.approx(1.0)
    # the walls are vertical in map 1: x is observable, y (along them) is not and stays 0
    assert ex == pytest.approx(x, abs=0.05) and ey == pytest.approx(0.0, abs=1e-9)


def test_wall_offset_degenerate_input():
    with pytest.raises(ValueError, match="both maps need walls"):
        rd.wall_offset(FLAT, [])
    with pytest.raises(ValueError, match="both maps need walls"):
        rd.wall_offset(np.zeros((0, 4)), FLAT)
    with pytest.raises(ValueError, match="zero length"):
        rd.wall_offset(FLAT, [[1, 1, 1, 1]])
    with pytest.raises(ValueError, match="non-finite"):
        rd.wall_offset(FLAT, [[0, 0, np.inf, 1]])
    with pytest.raises(ValueError, match="WallAlignConfig.tol_m"):
        rd.wall_offset(FLAT, FLAT, tol_m=-1.0)
    # a map of a single wall matches itself
    one = np.array([[1.0, 2.0, 4.0, 2.5]])
    ex, ey, eyaw, score = rd.wall_offset(one, one)
    assert score == pytest.approx(1.0) and np.angle(np.exp(2j * eyaw)) == pytest.approx(0.0, abs=1e-9)


def test_dominant_direction_mod_quarter_turn():
    w = np.array([[0, 0, 3, 0], [0, 0, 0, 2], [1, 1, 1, -1]], float)
    for a in (0.0, 0.2, -0.5, 1.3, 3.0, np.pi / 4, -np.pi / 4):
        r = _transform(w, 0, 0, a)
        d = r[:, 2:] - r[:, :2]
        got = _core.dominant_direction(np.arctan2(d[:, 1], d[:, 0]), np.hypot(d[:, 0], d[:, 1]))
        assert 0.0 <= got < np.pi / 2
        assert np.angle(np.exp(4j * (got - a))) == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(_core.dominant_direction(np.zeros(2), np.zeros(2)))
    with pytest.raises(ValueError, match="weights"):
        _core.dominant_direction(np.zeros(2), np.zeros(3))
    with pytest.raises(TypeError, match="alpha_rad"):
        _core.dominant_direction(np.zeros(2, int), np.zeros(2))
