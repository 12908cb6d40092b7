"""Map metrics through the Python API: hand-computed cases, file and dict
inputs, the picture, bad input, and a NumPy brute-force oracle of the
sampled coverage."""
import json
import math

import numpy as np
import pytest

import bevstruct as bs
from bevstruct import eval as ev

STEP = 0.01

ROOM = np.array([[0, 0, 10, 0], [10, 0, 10, 6], [10, 6, 0, 6], [0, 6, 0, 0]], dtype=float)
COLS = np.array([[3, 3, 0.2], [7, 3, 0.25]])


def shifted(walls, dx, dy=0.0):
    return walls + np.array([dx, dy, dx, dy])


def test_perfect_map():
    rep = ev.evaluate((ROOM, COLS), (ROOM, COLS))
    for name in ("strict", "loose"):
        w, c = rep[name].walls, rep[name].columns
        assert w.f1 == pytest.approx(1.0) and w.precision == pytest.approx(1.0) and w.recall == pytest.approx(1.0)
        assert w.distance_error_m == pytest.approx(0.0, abs=1e-12)
        assert c.precision == 1.0 and c.recall == 1.0
    assert rep.strict.tolerance == ev.STRICT and rep.loose.tolerance == ev.LOOSE


def test_shifted_map_by_hand():
    # 5 cm in x: the 10 m walls slide (9.95 m overlap, distance 0), the 6 m walls move sideways.
    rep = ev.evaluate(shifted(ROOM, 0.05), ROOM)
    covered = 2 * 9.95 + 2 * 6.0
    for r in (rep.strict, rep.loose):
        assert r.walls.recall == pytest.approx(covered / 32, abs=4 * STEP / 32)
        assert r.walls.distance_error_m == pytest.approx(12 * 0.05 / covered, abs=1e-3)
    # 20 cm: the 6 m walls fall outside the strict gate only.
    rep = ev.evaluate(shifted(ROOM, 0.20), ROOM)
    assert rep.strict.walls.recall == pytest.approx(19.6 / 32, abs=4 * STEP / 32)
    assert rep.loose.walls.recall == pytest.approx(31.6 / 32, abs=4 * STEP / 32)
    assert rep.loose.walls.distance_error_m == pytest.approx(12 * 0.2 / 31.6, abs=1e-3)


def test_half_length_and_overhanging_wall():
    gt = np.array([[0, 0, 4, 0.0]])
    r = ev.evaluate(np.array([[0, 0, 2, 0.0]]), gt).strict.walls
    assert (r.recall, r.precision) == (pytest.approx(0.5, abs=STEP), pytest.approx(1.0))
    r = ev.evaluate(np.array([[2, 0, 10, 0.0]]), gt).strict.walls
    assert r.recall == pytest.approx(0.5, abs=STEP)
    assert r.precision == pytest.approx(0.25, abs=STEP)


def test_duplicated_wall_counts_once():
    gt = np.array([[0, 0, 4, 0.0]])
    r = ev.evaluate(np.array([[0, 0, 4, 0.0], [4, 0.02, 0, 0.02]]), gt).loose.walls
    assert r.recall == pytest.approx(1.0)
    assert r.precision == pytest.approx(0.5)
    assert r.f1 == pytest.approx(2 / 3)
    assert r.duplicate_pred_length_m == pytest.approx(4.0)


def test_rotated_wall():
    gt = np.array([[0, 0, 4, 0.0]])
    a = math.radians(3)
    pred = np.array([[2 - 2 * math.cos(a), -2 * math.sin(a), 2 + 2 * math.cos(a), 2 * math.sin(a)]])
    rep = ev.evaluate(pred, gt)
    assert rep.strict.walls.f1 == 0.0
    assert math.isnan(rep.strict.walls.angle_error_rad)
    assert rep.loose.walls.f1 == pytest.approx(1.0)
    assert rep.loose.walls.angle_error_rad == pytest.approx(a)
    assert rep.to_dict()["strict"]["walls"]["angle_error_rad"] is None  # NaN → None in JSON


def test_empty_prediction_and_empty_ground_truth():
    r = ev.evaluate(np.zeros((0, 4)), (ROOM, COLS)).loose
    assert (r.walls.recall, r.walls.precision, r.walls.f1) == (0.0, 1.0, 0.0)
    assert r.columns.recall == 0.0
    r = ev.evaluate((ROOM, COLS), []).loose
    assert (r.walls.recall, r.walls.precision, r.walls.f1) == (1.0, 0.0, 0.0)
    r = ev.evaluate([], None).loose
    assert r.walls.f1 == 1.0


def test_files_dicts_and_eval_files(tmp_path):
    gt = {
        "units": "m",
        "frame": "map",
        "walls": [{"p1": list(w[:2]), "p2": list(w[2:])} for w in ROOM.tolist()],
        "columns": [{"center": c[:2], "radius": c[2]} for c in COLS.tolist()],
    }
    mp = {
        "frame": "map",
        "units": "m",
        "walls": [
            {"id": i, "p1": list(w[:2]), "p2": list(w[2:]), "rho": 0.0, "alpha": 0.0, "hits": 3, "cov": [[0, 0], [0, 0]]}
            for i, w in enumerate(shifted(ROOM, 0.0, 0.03).tolist())
        ],
        "columns": [{"id": 9, "center": [3.02, 3.0], "radius": 0.2}],
        "rooms": [],
    }
    (tmp_path / "gt.json").write_text(json.dumps(gt))
    (tmp_path / "map.json").write_text(json.dumps(mp))
    out = ev.eval_files(tmp_path / "map.json", tmp_path / "gt.json")
    json.dumps(out)  # JSON-ready
    assert out["loose"]["walls"]["recall"] == pytest.approx(1 - 2 * 0.03 / 32, abs=4 * STEP / 32)
    assert out["strict"]["columns"]["recall"] == 0.5
    assert out["strict"]["columns"]["precision"] == 1.0
    assert out["walls"] == out["loose"]["walls"]  # top level = the method's tolerance
    same = ev.evaluate(mp, gt)  # dicts give the same as files
    assert same.loose.walls.f1 == pytest.approx(out["loose"]["walls"]["f1"])
    with pytest.raises(ValueError, match="frames differ"):
        ev.evaluate({**mp, "frame": "sensor"}, gt)


def test_bad_input_names_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="map file does not exist"):
        ev.eval_files(tmp_path / "missing.json", tmp_path / "gt.json")
    (tmp_path / "bad.json").write_text('{"walls": [{"p1": [0, 0], "p2": [1]}]}')
    with pytest.raises(RuntimeError, match=r"walls\[0\].p2"):
        ev.evaluate(tmp_path / "bad.json", ROOM)
    with pytest.raises(ValueError, match="walls"):
        ev.evaluate(np.zeros((3, 3)), ROOM)
    with pytest.raises(ValueError, match="non-finite"):
        ev.evaluate(np.array([[0, 0, np.nan, 1.0]]), ROOM)
    with pytest.raises(ValueError, match="angle_tol_rad"):
        ev.evaluate(ROOM, ROOM, tolerances=[ev.Tolerance("x", 0.1, 3.0, 0.1)])
    with pytest.raises(TypeError):
        ev.load_structure(42)


def test_thick_wall_is_credited_on_either_face(tmp_path):
    # A 0.25 m wall's two faces, and one centre line between them: at 0.10 m a
    # plain line matches neither face; with its "thickness" it stands for both.
    faces = np.array([[0, 0, 5, 0], [0, 0.25, 5, 0.25]], dtype=float)
    centre = {"walls": [{"id": 1, "p1": [0, 0.125], "p2": [5, 0.125], "thickness": 0.25}]}
    plain = {"walls": [{"id": 1, "p1": [0, 0.125], "p2": [5, 0.125], "thickness": None}]}
    assert ev.evaluate(plain, faces).strict.walls.f1 == 0.0
    rep = ev.evaluate(centre, faces)
    assert rep.strict.walls.precision == pytest.approx(1.0)
    assert rep.strict.walls.recall == pytest.approx(1.0)
    assert rep.strict.walls.distance_error_m == pytest.approx(0.0, abs=1e-9)
    # Through a file, as bevstruct eval reads it.
    (tmp_path / "map.json").write_text(json.dumps(centre))
    (tmp_path / "gt.json").write_text(json.dumps({"walls": [{"p1": [0, 0], "p2": [5, 0]}, {"p1": [0, 0.25], "p2": [5, 0.25]}]}))
    assert ev.eval_files(tmp_path / "map.json", tmp_path / "gt.json")["strict"]["walls"]["f1"] == pytest.approx(1.0)
    # A Structure takes the thicknesses as an array, NaN for a plain line.
    centre_walls = np.array([[0, 0.125, 5, 0.125]])
    s = ev.Structure(centre_walls, np.zeros((0, 3)), wall_thickness_m=[0.25])
    assert ev.evaluate(s, faces).strict.walls.f1 == pytest.approx(1.0)
    assert ev.evaluate(centre_walls, faces).strict.walls.f1 == 0.0
    with pytest.raises(ValueError, match="one per wall"):
        ev.Structure(centre_walls, np.zeros((0, 3)), wall_thickness_m=[0.25, 0.1])
    with pytest.raises(ValueError, match=r"wall_thickness_m\[0\]"):
        ev.Structure(centre_walls, np.zeros((0, 3)), wall_thickness_m=[-1.0])
    with pytest.raises(RuntimeError, match=r"walls\[0\].thickness"):
        ev.evaluate({"walls": [{"p1": [0, 0], "p2": [1, 0], "thickness": "thick"}]}, faces)
    with pytest.raises(ValueError, match="pred_thickness_m: 2 values for 1 walls"):
        bs._core.evaluate_structure(centre_walls, faces, pred_thickness_m=np.array([0.1, 0.2]))


def _oracle_covered(pred, gt, dist, ang):
    """Every GT piece against every prediction, vectorised in NumPy."""
    out = np.zeros(len(gt))
    pd = pred[:, 2:] - pred[:, :2]
    plen = np.linalg.norm(pd, axis=1)
    pt = pd / plen[:, None]
    pth = np.arctan2(pd[:, 1], pd[:, 0])
    for g, (x1, y1, x2, y2) in enumerate(gt):
        L = math.hypot(x2 - x1, y2 - y1)
        n = max(1, math.ceil(L / STEP - 1e-9))
        h = L / n
        t = np.array([x2 - x1, y2 - y1]) / L
        q = np.array([x1, y1]) + ((np.arange(n) + 0.5) * h)[:, None] * t  # (n, 2)
        dth = np.abs(np.mod(pth - math.atan2(y2 - y1, x2 - x1), math.pi))
        ok_angle = np.minimum(dth, math.pi - dth) <= ang  # (m,)
        w = q[:, None, :] - pred[None, :, :2]  # (n, m, 2)
        u = (w * pt[None]).sum(-1)
        perp = np.abs(pt[None, :, 0] * w[..., 1] - pt[None, :, 1] * w[..., 0])
        cov = ((u >= 0) & (u <= plen[None]) & (perp <= dist) & ok_angle[None]).any(axis=1)
        out[g] = cov.sum() * h
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sampled_coverage_matches_numpy_oracle(seed):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-10, 10, (25, 2))
    th = rng.uniform(-math.pi, math.pi, 25)
    gt = np.hstack([a, a + rng.uniform(1, 6, 25)[:, None] * np.c_[np.cos(th), np.sin(th)]])
    pred = np.repeat(gt, 2, axis=0) + rng.normal(0, 0.08, (50, 4))
    pred = np.vstack([pred, rng.uniform(-10, 10, (20, 4))])
    rep = ev.evaluate(pred, gt)
    for tol in (ev.STRICT, ev.LOOSE):
        got = rep[tol.name].detail["gt_covered_m"]
        want = _oracle_covered(pred, gt, tol.distance_m, tol.angle_rad)
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_picture(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pred = np.vstack([shifted(ROOM[:3], 0.02), [[2, 2, 5, 2.0]], ROOM[:1]])
    rep = ev.evaluate((pred, COLS[:1]), (ROOM, COLS))
    ax = ev.plot_evaluation(rep, "loose")
    ax.figure.savefig(tmp_path / "eval.png")
    plt.close(ax.figure)
    assert (tmp_path / "eval.png").stat().st_size > 1000
    # every part drawn: covered, missed, matched, duplicate, unmatched
    assert len(ax.collections) == 5


def test_reexported_at_top_level():
    assert bs.evaluate is ev.evaluate
    assert bs.eval_files is ev.eval_files
