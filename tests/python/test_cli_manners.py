"""The command line's manners: one exit-code rule, help with defaults, no
progress bar off a terminal, --quiet, output folders named by the input's
stem, and warnings for inputs that would silently give an empty map."""
import argparse
import json

import numpy as np
import pytest

from bevstruct import cli

from _standin import room_sequence


@pytest.mark.parametrize("path, stem", [
    ("runs/garage", "garage"),
    ("runs/garage/", "garage"),
    ("../shared/data/carmen/aces-corrected.log.gz", "aces-corrected"),
    ("intel.log", "intel"),
    ("scan.pcd", "scan"),
    ("os1.pcap", "os1"),
    ("frames.npz", "frames"),
])
def test_the_default_output_folder_takes_the_input_stem(path, stem):
    assert cli.input_stem(path) == stem


def test_a_folder_named_with_a_dot_keeps_its_whole_name(tmp_path):
    d = tmp_path / "run.2024"
    d.mkdir()
    assert cli.input_stem(str(d)) == "run.2024"


@pytest.mark.parametrize("argv", [
    ["run", "SEQ", "--max-frames", "-3"],
    ["run", "SEQ", "--max-frames", "0"],
    ["run", "SEQ", "--max-frames", "two"],
    ["simulate", "garage", "--out", "X", "--frames", "0"],
    ["simulate", "garage", "--out", "X", "--seed", "-1"],
    ["dataset", "--out", "X", "--train", "0"],
    ["bench", "--repeat", "0"],
    ["sweep", "SEQ", "--grid", "a=1", "--samples", "0"],
])
def test_out_of_range_numbers_are_rejected_with_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "must be >= " in err or "is not an integer" in err


def test_a_bad_sensor_name_is_bad_input(tmp_path, capsys):
    assert cli.main(["simulate", "garage", "--out", str(tmp_path / "s"), "--frames", "1",
                     "--sensor", "no-such-lidar"]) == 2
    assert "no-such-lidar" in capsys.readouterr().err


def test_eval_corrupt_json_is_bad_input(tmp_path, capsys):
    seq = room_sequence(tmp_path / "room", frames=1)
    bad = tmp_path / "map.json"
    bad.write_text("{not json")
    assert cli.main(["eval", str(bad), str(seq / "gt.json")]) == 2
    assert "map.json" in capsys.readouterr().err


def test_eval_with_its_files_swapped_says_so(tmp_path, capsys):
    seq = room_sequence(tmp_path / "room", frames=8)
    out = tmp_path / "out"
    assert cli.main(["run", str(seq), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert cli.main(["eval", str(out / "map.json"), str(seq / "gt.json")]) == 0
    capsys.readouterr()
    assert cli.main(["eval", str(seq / "gt.json"), str(out / "map.json")]) == 2
    err = capsys.readouterr().err
    assert "swapped" in err and "MAP GT" in err


def test_quiet_prints_nothing_and_no_progress_bar_off_a_terminal(tmp_path, capsys):
    seq = room_sequence(tmp_path / "room", frames=3)
    assert cli.main(["run", str(seq), "--out", str(tmp_path / "q"), "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    # without --quiet: the summary and the timing table, but no bar (stderr is not a terminal here)
    assert cli.main(["run", str(seq), "--out", str(tmp_path / "v")]) == 0
    cap = capsys.readouterr()
    assert "median" in cap.out and "\r" not in cap.err and "frames" not in cap.err


def test_a_z_band_below_the_floor_warns_that_the_map_is_empty(tmp_path, capsys):
    seq = room_sequence(tmp_path / "room", frames=2)
    assert cli.main(["run", str(seq), "--out", str(tmp_path / "o"), "--z-band", "-30", "-20", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "map is empty" in err and "[-30.0, -20.0]" in err
    assert json.loads((tmp_path / "o" / "map.json").read_text())["walls"] == []


def test_a_six_column_bin_read_as_xyzi_warns(tmp_path, capsys):
    seq = tmp_path / "rgb"
    (seq / "velodyne").mkdir(parents=True)
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-5, 5, (1000, 3))
    rgb = rng.integers(0, 256, (1000, 3)).astype(np.float64)
    np.hstack([xyz, rgb]).astype(np.float32).tofile(seq / "velodyne" / "000000.bin")  # x y z r g b
    assert cli.main(["info", str(seq)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "implausible" in err and "columns=6" in err
    # read with the right layout: no warning
    assert cli.main(["info", str(seq), "--loader-opt", "columns=6"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_an_empty_npy_says_it_is_empty(tmp_path, capsys):
    (tmp_path / "e.npy").write_bytes(b"")
    assert cli.main(["info", str(tmp_path / "e.npy")]) == 2
    err = capsys.readouterr().err
    assert "empty" in err and "pickle" not in err


def test_every_argument_and_option_has_help_and_options_show_their_default():
    import bevstruct

    parser = cli.build_parser(bevstruct.__version__)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        fmt = sp._get_formatter()
        for a in sp._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            assert a.help, f"{name} {a.dest}: no help"
            text = fmt._expand_help(a)
            if a.option_strings and a.default is not None and not isinstance(a.default, bool):
                assert "default" in text, f"{name} {a.option_strings}: the help does not show the default"
    assert "sweep.csv" in sub.choices["sweep"].format_help()


def test_presets_and_the_yolo_model_work_by_name_from_any_directory(tmp_path, monkeypatch, capsys):
    seq = room_sequence(tmp_path / "room", frames=2)
    monkeypatch.chdir(tmp_path)  # no configs/ or models/ here: both come from the installed package
    assert cli.main(["run", str(seq), "--config", "dense_lidar", "--detector", "yolo", "--out", "o", "--quiet"]) == 0
    import yaml

    from bevstruct import resources

    c = yaml.safe_load((tmp_path / "o" / "config.yaml").read_text())
    assert c["detector"] == "yolo" and c["yolo"]["model_path"] == str(resources.model_path())
    assert c["flatten"]["reach_top_filter"] is True  # what dense_lidar sets
    assert cli.main(["config", "--config", "yolo_320"]) == 0
    assert "yolo_obb_xs.onnx" in capsys.readouterr().out
    assert cli.main(["run", str(seq), "--config", "no_such_preset", "--quiet"]) == 2
    assert "presets: apartment, carmen, dense_lidar, yolo_320" in capsys.readouterr().err


def test_a_missing_optional_package_exits_3_naming_the_extra(tmp_path, monkeypatch, capsys):
    """Without rosbags a bag is named as needing the 'ros' extra (exit 3), not a traceback."""
    import sys

    from bevstruct import cli

    bag = tmp_path / "x.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    for name in ("rosbags", "rosbags.highlevel", "rosbags.typesys"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails as if not installed
    assert cli.main(["info", str(bag)]) == 3
    err = capsys.readouterr().err
    assert "bevstruct[ros]" in err and "Traceback" not in err
