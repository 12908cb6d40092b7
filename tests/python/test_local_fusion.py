"""DBSCAN, the segment metric and local fusion from Python.

scikit-learn's DBSCAN is the oracle for the labels; a NumPy implementation of
the segment metric is the oracle for the C++ metric.
"""
import math

import numpy as np
import pytest

import bevstruct as bs
from bevstruct import cluster

sklearn_cluster = pytest.importorskip("sklearn.cluster")


def random_segments(rng, n, extent=10.0, max_len=1.5):
    c = rng.uniform(0, extent, size=(n, 2))
    a = rng.uniform(0, 2 * math.pi, size=n)
    l = rng.uniform(0.05, max_len, size=n)
    d = 0.5 * l[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
    return np.hstack([c - d, c + d])


def fragments(p1, p2, pieces, gap, offset=0.0):
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    t = (p2 - p1) / np.linalg.norm(p2 - p1)
    nrm = np.array([-t[1], t[0]])
    L = np.linalg.norm(p2 - p1)
    piece = (L - gap * (pieces - 1)) / pieces
    out = []
    for k in range(pieces):
        s0 = k * (piece + gap)
        a = p1 + s0 * t + offset * nrm
        b = a + piece * t
        out.append([a[0], a[1], b[0], b[1]])
    return np.array(out)


# ------------------------------------------------------------------ DBSCAN vs sklearn

@pytest.mark.parametrize("seed", range(6))
def test_dbscan_points_matches_sklearn(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 5, size=(400, 2))
    pts[rng.integers(0, 400, 80)] = pts[rng.integers(0, 400, 80)]  # duplicates
    for eps, ms in [(0.1, 1), (0.2, 4), (0.35, 7)]:
        want = sklearn_cluster.DBSCAN(eps=eps, min_samples=ms).fit(pts)
        for query in ("grid", "brute_force", "precomputed"):
            got = bs.dbscan(pts, eps=eps, min_samples=ms, query=query)
            np.testing.assert_array_equal(got.labels, want.labels_)
            core = np.zeros(len(pts), bool)
            core[want.core_sample_indices_] = True
            np.testing.assert_array_equal(got.core, core)


def test_dbscan_all_points_equal_and_empty():
    pts = np.full((30, 2), 2.5)
    r = bs.dbscan(pts, eps=0.01, min_samples=30)
    assert r.num_clusters == 1 and (r.labels == 0).all()
    r = bs.dbscan(pts, eps=0.01, min_samples=31)
    assert r.num_clusters == 0 and (r.labels == cluster.NOISE).all()
    r = bs.dbscan(np.zeros((0, 2)), eps=0.1)
    assert r.labels.shape == (0,) and r.num_clusters == 0


def test_dbscan_rejects_bad_input():
    with pytest.raises(ValueError, match="eps"):
        bs.dbscan(np.zeros((3, 2)), eps=-1.0)
    with pytest.raises(ValueError, match="min_samples"):
        bs.dbscan(np.zeros((3, 2)), eps=1.0, min_samples=0)
    with pytest.raises(ValueError, match=r"points\[1\]"):
        bs.dbscan(np.array([[0.0, 0.0], [np.nan, 1.0]]), eps=1.0)
    with pytest.raises(TypeError, match="points"):
        bs.dbscan(np.zeros((3, 2), dtype=np.int64), eps=1.0)
    with pytest.raises(ValueError, match="query"):
        bs.dbscan(np.zeros((3, 2)), eps=1.0, query="kdtree")
    with pytest.raises(ValueError, match=r"segments(_m)?\[0\]"):
        bs.dbscan(np.array([[1.0, 1.0, 1.0, 1.0]]), metric="segment")
    with pytest.raises(ValueError, match="finite and >= 0"):
        bs.dbscan(-np.ones((3, 3)), eps=1.0, metric="precomputed")


# ------------------------------------------------------------------ the segment metric

def test_segment_metric_matches_numpy_reference_and_is_symmetric():
    rng = np.random.default_rng(1)
    segs = random_segments(rng, 300)
    m = bs.SegmentMetric()
    D = m.pairwise(segs)
    ref = cluster.segment_distance_matrix_numpy(segs)
    np.testing.assert_allclose(D, ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(D, D.T)
    np.testing.assert_array_equal(np.diag(D), 0.0)
    assert m(segs[3], segs[7]) == D[3, 7]


def test_segment_metric_components():
    m = bs.SegmentMetric(tau_d_m=0.1, tau_theta_rad=math.radians(10), tau_o_m=0.3)
    dd, dth, do = m.components([0, 0, 4, 0], [1, 0.2, 5, 0.2])
    assert dd == pytest.approx(0.2) and dth == pytest.approx(0) and do == pytest.approx(0)
    dd, dth, do = m.components([0, 0, 3, 0], [8, 0, 5, 0])
    assert do == pytest.approx(2.0)
    e = 0.01
    _, dth, _ = m.components([0, 0, math.cos(e), math.sin(e)], [0, 1, math.cos(-e), 1 + math.sin(-e)])
    assert dth == pytest.approx(0.02, abs=1e-9)
    assert m([0, 0, 4, 0], [1, 0.2, 5, 0.2]) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="tau_o_m"):
        bs.SegmentMetric(tau_o_m=0.0)


def test_segment_dbscan_matches_sklearn_precomputed_and_every_policy():
    rng = np.random.default_rng(2)
    walls = np.vstack([fragments([0, 0], [6, 0.3], 12, 0.1), fragments([2, 3], [2.2, 9], 10, 0.2)])
    segs = np.vstack([walls, random_segments(rng, 400)])
    D = cluster.segment_distance_matrix_numpy(segs)
    for ms in (1, 2, 4):
        want = sklearn_cluster.DBSCAN(eps=1.0, min_samples=ms, metric="precomputed").fit(D).labels_
        for q in ("grid", "brute_force", "precomputed"):
            np.testing.assert_array_equal(bs.dbscan(segs, metric="segment", min_samples=ms, query=q).labels, want)
        np.testing.assert_array_equal(bs.dbscan(D, eps=1.0, min_samples=ms, metric="precomputed").labels, want)


# ------------------------------------------------------------------ local fusion

def test_local_fusion_fuses_fragments_and_keeps_walls_apart():
    walls = np.vstack([
        fragments([-2, 3], [6, 3], 10, 0.15),           # one wall in fragments: fuse
        fragments([-2, 3.2], [6, 3.2], 4, 0.1),         # parallel, 0.20 m away: separate
        fragments([0, -1], [4, -1], 3, 0.1),            # collinear walls with a 2 m door gap
        fragments([6, -1], [10, -1], 3, 0.1),
    ])
    lf = bs.LocalFusion()
    r = lf.run(walls)
    assert len(r) == 4
    assert r.walls.shape == (4, 4) and r.walls_polar.shape == (4, 4) and r.wall_cov.shape == (4, 2, 2)
    np.testing.assert_array_equal(r.wall_members, [10, 4, 3, 3])
    np.testing.assert_array_equal(r.labels, [0] * 10 + [1] * 4 + [2] * 3 + [3] * 3)
    np.testing.assert_allclose(r.walls_polar[:2, 0], [3.0, 3.2], atol=1e-9)
    w0 = r.walls[0]
    assert {round(w0[0], 6), round(w0[2], 6)} == {-2.0, 6.0}
    assert np.all(np.linalg.eigvalsh(r.wall_cov) > 0)
    t = lf.timings()
    assert set(t) == {"cluster_ms", "fuse_ms", "columns_ms", "corners_ms", "total_ms"}


def test_local_fusion_band_faces_and_origin_and_wrap():
    faces = np.vstack([fragments([1, -4], [1, 4], 5, 0.1, +0.04), fragments([1, -4], [1, 4], 4, 0.2, -0.04)])
    r = bs.LocalFusion().run(faces, thickness_m=np.full(len(faces), 0.08))
    assert len(r) == 1
    assert r.walls_polar[0, 0] == pytest.approx(1.0, abs=0.01)
    assert r.wall_thickness_m[0] == pytest.approx(0.08)
    # Through the origin: canonical alpha of the members flips; the fused line does not.
    a = 0.4
    through = fragments([-3 * math.cos(a), -3 * math.sin(a)], [3 * math.cos(a), 3 * math.sin(a)], 8, 0.1)
    r = bs.LocalFusion().run(through)
    assert len(r) == 1
    rho, alpha = r.walls_polar[0, :2]
    assert rho < 1e-9
    assert abs(math.sin(alpha - (a + math.pi / 2))) < 1e-9
    # Orientations straddling 0 / pi.
    segs = []
    for k, tilt in enumerate([0.004, -0.004] * 4):
        cx = -4 + k + 0.5
        d = 0.45 * np.array([math.cos(tilt), math.sin(tilt)])
        segs.append([cx - d[0], 2 - d[1], cx + d[0], 2 + d[1]] if k % 3 else [cx + d[0], 2 + d[1], cx - d[0], 2 - d[1]])
    r = bs.LocalFusion().run(np.array(segs))
    assert len(r) == 1
    assert r.walls_polar[0, 0] == pytest.approx(2.0, abs=1e-3)


def test_local_fusion_columns_corners_and_detector_output():
    walls = np.vstack([fragments([0, 0], [4, 0], 3, 0.1), fragments([4.1, 0.1], [4.1, 3], 2, 0.1)])
    cols = np.array([[2, 2, 0.3], [2.1, 2.0, 0.32], [5, 1, 0.2]])
    det = {"walls": walls, "wall_scores": np.full(len(walls), 0.5), "columns": cols,
           "column_scores": np.array([0.9, 0.7, 0.5])}
    r = bs.LocalFusion().run(det)
    assert len(r) == 2
    np.testing.assert_allclose(r.wall_scores, 0.5)
    assert r.columns.shape == (2, 3)
    np.testing.assert_array_equal(r.column_members, [2, 1])
    np.testing.assert_allclose(r.columns[0], [2.05, 2.0, 0.31])
    np.testing.assert_array_equal(r.corners, [[0, 1]])
    np.testing.assert_allclose(r.corner_points, [[4.1, 0.0]], atol=1e-9)
    # The same through the keyword form.
    r2 = bs.LocalFusion().run(walls, scores=np.full(len(walls), 0.5), columns=cols)
    np.testing.assert_array_equal(r2.labels, r.labels)


def test_local_fusion_config_and_errors():
    c = bs.LocalFusionConfig()
    assert c.tau_d_m == pytest.approx(0.10) and c.tau_o_m == pytest.approx(0.30)
    assert c.tau_theta_rad == pytest.approx(math.radians(10)) and c.min_samples == 1
    assert c.query == cluster.SegmentQuery.grid
    c.tau_d_m = 0.25
    walls = np.vstack([fragments([0, 2], [5, 2], 4, 0.1), fragments([0, 2.2], [5, 2.2], 4, 0.1)])
    assert len(bs.LocalFusion(c).run(walls)) == 1
    c.query = cluster.SegmentQuery.brute_force
    assert len(bs.LocalFusion(c).run(walls)) == 1
    bad = bs.LocalFusionConfig()
    bad.tau_o_m = -1
    with pytest.raises(ValueError, match="tau_o_m"):
        bs.LocalFusion(bad)
    lf = bs.LocalFusion()
    with pytest.raises(ValueError, match=r"walls\[1\]"):
        lf.run(np.array([[0, 0, 1, 0], [0, 0, np.inf, 0]], float))
    with pytest.raises(ValueError, match="walls"):
        lf.run(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="scores"):
        lf.run(np.array([[0, 0, 1, 0]], float), scores=np.ones(2))
    r = lf.run(np.zeros((0, 4)))
    assert len(r) == 0 and r.walls.shape == (0, 4) and r.labels.shape == (0,)


def test_local_fusion_grid_equals_brute_force_on_clutter():
    rng = np.random.default_rng(5)
    segs = np.vstack([random_segments(rng, 1500, extent=15), fragments([0, 0], [10, 1], 20, 0.05)])
    c = bs.LocalFusionConfig()
    rg = bs.LocalFusion(c).run(segs)
    c.query = cluster.SegmentQuery.brute_force
    rb = bs.LocalFusion(c).run(segs)
    np.testing.assert_array_equal(rg.labels, rb.labels)
    np.testing.assert_array_equal(rg.walls_polar, rb.walls_polar)


def test_local_fusion_takes_a_detector_output():
    walls = np.vstack([fragments([0, 0], [4, 0], 3, 0.1), fragments([4.1, 0.1], [4.1, 3], 2, 0.1)])
    det = bs.Detections.from_core({
        "walls": walls, "wall_scores": np.full(len(walls), 0.7), "wall_thickness_m": np.full(len(walls), 0.1),
        "wall_support": np.arange(len(walls), dtype=np.int32), "columns": np.array([[1.0, 1.0, 0.2]]),
        "column_scores": np.array([0.9]), "pixel_segments": np.zeros((0, 4)), "point_labels": np.zeros(0, np.int32),
        "crop": (0, 0, 0, 0)})
    r = bs.LocalFusion().run(det)
    assert len(r) == 2
    np.testing.assert_allclose(r.wall_scores, 0.7)
    np.testing.assert_allclose(r.wall_thickness_m, 0.1)
    np.testing.assert_array_equal(r.wall_support, [0 + 1 + 2, 3 + 4])
    np.testing.assert_array_equal(r.column_members, [1])
