"""The CLI end to end: results folders, config dumps, eval, bench, info, and
clear non-zero exits on bad input. `run` uses the C++ Pipeline."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

import bevstruct as bs
from bevstruct import cli

from _standin import room_sequence


def test_version_imports_the_extension(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    assert bs._core.__version__ in capsys.readouterr().out


def test_console_entry_point_runs():
    r = subprocess.run([sys.executable, "-m", "bevstruct", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("bevstruct ")


def test_run_writes_the_results_folder(tmp_path, capsys):
    seq = room_sequence(tmp_path / "room", frames=8)  # global fusion confirms a wall after a few hits
    out = tmp_path / "out"
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text("flatten:\n  max_range_m: 30.0\n")
    rc = cli.main(["run", str(seq), "--out", str(out), "--config", str(cfg_file), "--z-band", "-0.2", "1.5",
                   "--detector", "lsd"])  # not --quiet: the summary is printed
    assert rc == 0
    for name in ("map.json", "map.svg", "map.png", "timings.csv", "config.yaml", "metrics.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    m = json.loads((out / "map.json").read_text())
    assert m["frame"] == "map" and m["units"] == "m" and len(m["walls"]) > 0
    for w in m["walls"]:
        assert len(w["p1"]) == 2 and len(w["p2"]) == 2 and "id" in w
    c = yaml.safe_load((out / "config.yaml").read_text())
    assert c["flatten"]["z_min_m"] == -0.2 and c["flatten"]["z_max_m"] == 1.5
    assert c["flatten"]["max_range_m"] == 30.0 and c["detector"] == "lsd"
    rows = list(csv.DictReader(open(out / "timings.csv")))
    assert [int(r["frame"]) for r in rows] == list(range(8))
    assert "total_ms" in rows[0] and any(k.endswith("_ms") and k not in ("total_ms", "python_ms") for k in rows[0])
    assert all(float(r["total_ms"]) >= 0 for r in rows)
    metrics = json.loads((out / "metrics.json").read_text())
    assert 0.0 <= metrics["walls"]["f1"] <= 1.0
    # the four walls of the simple room; with the column-from-blob and height-filter
    # defaults one short extra piece can appear (F1 is still checked; measured 0.995).
    assert metrics["walls"]["f1"] > 0.9 and 4 <= len(m["walls"]) <= 5
    assert "frames" in capsys.readouterr().out


def test_run_on_a_2d_carmen_log(tmp_path):
    r = np.full(180, 4.0)
    line = "FLASER 180 " + " ".join(map(str, r)) + " 0 0 0 0 0 0 1 h 1\n"
    (tmp_path / "s.log").write_text(line * 3)
    assert cli.main(["run", str(tmp_path / "s.log"), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert (tmp_path / "o" / "map.json").is_file()


@pytest.mark.parametrize("argv, code, words", [
    (["run", "/no/such/input"], 2, "does not exist"),
    (["run", "{tmp}/junk.xyz"], 2, "cannot tell the format"),
    (["run", "{tmp}/junk.npy"], 2, "cannot read"),
    (["run", "{seq}", "--set", "flatten.z_mx_m=1"], 2, "did you mean flatten.z_max_m"),
    (["run", "{seq}", "--z-band", "1", "0"], 2, "ZMIN"),
    (["run", "{seq}", "--config", "/no/such.yaml"], 2, "config file does not exist"),
    (["eval", "/no/map.json", "{seq}/gt.json"], 2, "map file does not exist"),
    (["config", "--set", "bev.dilation_px=1.5"], 2, "expected an integer"),
    (["sweep", "{seq}"], 2, "either --grid"),
])
def test_bad_input_exits_nonzero_naming_the_problem(tmp_path, capsys, argv, code, words):
    seq = room_sequence(tmp_path / "room", frames=1)
    (tmp_path / "junk.xyz").write_text("hello")
    (tmp_path / "junk.npy").write_bytes(b"nope")
    argv = [a.format(tmp=tmp_path, seq=seq) for a in argv]
    assert cli.main(argv) == code
    assert words in capsys.readouterr().err


def test_config_dump_is_loadable(tmp_path, capsys):
    assert cli.main(["config", "--dump"]) == 0
    text = capsys.readouterr().out
    (tmp_path / "d.yaml").write_text(text)
    from bevstruct.config import default_config, load_config

    assert load_config(tmp_path / "d.yaml") == default_config()
    assert cli.main(["config", "--format", "json", "--set", "flatten.z_max_m=1.9"]) == 0
    assert json.loads(capsys.readouterr().out)["flatten"]["z_max_m"] == 1.9


def test_eval_scores_a_perfect_map(tmp_path, capsys):
    seq = room_sequence(tmp_path / "room", frames=1)
    gt = json.loads((seq / "gt.json").read_text())
    m = {"frame": "map", "units": "m", "walls": [dict(w, id=i) for i, w in enumerate(gt["walls"])], "columns": [], "rooms": []}
    (tmp_path / "map.json").write_text(json.dumps(m))
    assert cli.main(["eval", str(tmp_path / "map.json"), str(seq / "gt.json"), "--json", str(tmp_path / "m.json")]) == 0
    out = capsys.readouterr().out
    assert "f1: 1.0000" in out
    assert json.loads((tmp_path / "m.json").read_text())["walls"]["f1"] == pytest.approx(1.0)


def test_bench_and_info(tmp_path, capsys):
    assert cli.main(["bench", "--frames", "1", "--repeat", "1", "--csv", str(tmp_path / "b.csv")]) == 0
    out = capsys.readouterr().out
    assert "flatten (C++)" in out and "NumPy / C++ time" in out
    assert (tmp_path / "b.csv").is_file()
    seq = room_sequence(tmp_path / "room", frames=2)
    assert cli.main(["info", str(seq)]) == 0
    assert "loader kitti, 2 frames" in capsys.readouterr().out


def test_numpy_baseline_matches_the_cpp_rasteriser():
    """The bench's NumPy alternative computes the same image as the C++ stages (so the ratio is fair)."""
    from bevstruct.bench import numpy_flatten_rasterize, synthetic_room
    from bevstruct.config import default_config

    cfg = default_config()
    cfg.flatten.min_range_m = 0.0
    cfg.flatten.reach_top_filter = False  # the NumPy baseline has no per-cell height filter
    cloud = synthetic_room(2000)
    g = cfg.bev.grid
    img_np = numpy_flatten_rasterize(cloud, cfg.flatten.z_min_m, cfg.flatten.z_max_m, g.resolution_m_per_px,
                                     g.width_px, g.height_px, g.sensor_col_px, g.sensor_row_px)
    img_cpp = bs.Rasterizer(cfg.bev.to_core()).rasterize(bs.Flattener(cfg.flatten.to_core()).flatten_points(cloud))
    assert (img_np != img_cpp).mean() < 1e-4  # rounding ties at pixel edges only


def _room_ranges(n=361, half=(3.0, 2.0)):
    """Ranges of n FLASER beams (-90..90 deg) to the walls of an axis-aligned room around the sensor."""
    ang = -np.pi / 2 + np.arange(n) * np.pi / (n - 1)
    c, s = np.cos(ang), np.sin(ang)
    with np.errstate(divide="ignore"):
        tx = np.where(np.abs(c) > 1e-9, half[0] / np.abs(c), np.inf)
        ty = np.where(np.abs(s) > 1e-9, half[1] / np.abs(s), np.inf)
    return np.minimum(tx, ty)


def test_2d_scans_map_into_the_map_frame(tmp_path):
    """A 2D log with a pose: the map's walls are the room's walls moved by that pose."""
    x0, y0, yaw = 10.0, 5.0, 0.3
    r = _room_ranges()
    line = "FLASER 361 " + " ".join(f"{v:.3f}" for v in r) + f" {x0} {y0} {yaw} {x0} {y0} {yaw} 1 h 1\n"
    (tmp_path / "room.log").write_text(line * 8)
    assert cli.main(["run", str(tmp_path / "room.log"), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    m = json.loads((tmp_path / "o" / "map.json").read_text())
    assert m["walls"], "no wall mapped"
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    for w in m["walls"]:
        for p in (w["p1"], w["p2"]):
            q = R.T @ (np.asarray(p) - [x0, y0])  # back into the sensor frame
            d = min(abs(abs(q[0]) - 3.0), abs(abs(q[1]) - 2.0))
            assert d < 0.3, (w, q)


def test_a_single_scan_exports_its_candidate_walls(tmp_path):
    """One frame cannot confirm a wall in global fusion; the run exports the candidates then."""
    from bevstruct.datasets import open_dataset
    from bevstruct.datasets.pcd import write_pcd

    seq = room_sequence(tmp_path / "room", frames=1)
    write_pcd(tmp_path / "scan.pcd", open_dataset(seq)[0].points, "binary_compressed")
    assert cli.main(["run", str(tmp_path / "scan.pcd"), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    m = json.loads((tmp_path / "o" / "map.json").read_text())
    assert len(m["walls"]) >= 4


def test_loader_options(tmp_path, capsys):
    np.ones((10, 6), np.float32).tofile(tmp_path / "s.bin")
    assert cli.main(["info", str(tmp_path / "s.bin"), "--loader-opt", "columns=6"]) == 0
    assert "10 points" in capsys.readouterr().out
    assert cli.main(["info", str(tmp_path / "s.bin"), "--loader-opt", "colums=6"]) == 2
    assert "colums" in capsys.readouterr().err


def test_run_refine_writes_a_refined_map(tmp_path, capsys):
    """--refine writes map_refined.json (and metrics_refined.json with a ground
    truth) next to the pipeline's own map.json, which stays as it was."""
    seq = room_sequence(tmp_path / "room", frames=8)
    out = tmp_path / "out"
    assert cli.main(["run", str(seq), "--out", str(out), "--refine"]) == 0
    m = json.loads((out / "map.json").read_text())
    r = json.loads((out / "map_refined.json").read_text())
    assert "refine" not in m and r["refine"]["walls_in"] == len(m["walls"]) and r["refine"]["points"] > 0
    assert r["refine"]["config"]["min_scans"] == 2
    assert len(r["walls"]) >= 1 and all("refined_from" in w for w in r["walls"])
    metrics = json.loads((out / "metrics_refined.json").read_text())
    assert metrics["walls"]["f1"] > 0.9  # the four walls of the room, refitted onto its points
    assert "map_refined.json" in capsys.readouterr().out
    # A WallRefineConfig field goes through; a bad one is an input error that names it.
    assert cli.main(["run", str(seq), "--out", str(out), "--quiet", "--refine-opt", "max_gap_m=2.0"]) == 0
    assert json.loads((out / "map_refined.json").read_text())["refine"]["config"]["max_gap_m"] == 2.0
    assert cli.main(["run", str(seq), "--out", str(out), "--quiet", "--refine-opt", "max_gapp_m=2.0"]) == 2
    assert "max_gapp_m" in capsys.readouterr().err
    assert cli.main(["run", str(seq), "--out", str(out), "--quiet", "--refine-opt", "max_gap_m"]) == 2


def test_run_complete_writes_a_completed_map(tmp_path, capsys):
    """--complete (implies --refine) writes map_completed.json: the refined
    walls plus any added ones, each added wall marked added_by "complete"."""
    seq = room_sequence(tmp_path / "room", frames=8)
    out = tmp_path / "out"
    assert cli.main(["run", str(seq), "--out", str(out), "--complete"]) == 0
    r = json.loads((out / "map_refined.json").read_text())
    c = json.loads((out / "map_completed.json").read_text())
    assert c["walls"][:len(r["walls"])] == r["walls"]
    assert all(w.get("added_by") == "complete" for w in c["walls"][len(r["walls"]):])
    assert c["complete"]["added"] == len(c["walls"]) - len(r["walls"]) and c["complete"]["min_scans"] == 2
    assert json.loads((out / "metrics_completed.json").read_text())["walls"]["f1"] > 0.9
    assert "map_completed.json" in capsys.readouterr().out
    from bevstruct.runner import run_dataset

    with pytest.raises(ValueError, match="complete=True needs refine"):
        run_dataset(bs.open_dataset(seq), bs.load_config(None), tmp_path / "x", complete=True)
