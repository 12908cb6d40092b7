"""Parameter sweeps: grid and random specs, local processes vs a Dask
LocalCluster of 2 workers (same table), failures as rows, plots, CLI."""
import numpy as np
import pandas as pd
import pytest

from bevstruct import cli
from bevstruct.config import ConfigError
from bevstruct.sweep import Grid, RandomSearch, best, parse_grid_arg, parse_random_arg, points_of, sweep

from _standin import room_sequence, standin_run

GRID = Grid({"flatten.z_max_m": [0.4, 1.5], "flatten.max_range_m": [3.0, 40.0]})


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    d = tmp_path_factory.mktemp("seqs")
    return [str(room_sequence(d / "small", frames=2, seed=1, size=(6.0, 4.0))),
            str(room_sequence(d / "large", frames=2, seed=2, size=(10.0, 7.0)))]


def _table(df):
    return df.drop(columns=["seconds"]).reset_index(drop=True)


def test_grid_points_are_the_cartesian_product():
    pts = points_of({"a": [1, 2, 3], "b": ["x", "y"]})
    assert len(pts) == 6 and {"a": 3, "b": "y"} in pts
    with pytest.raises(ValueError, match="list of values"):
        points_of({"a": 3})


def test_random_search_is_seeded_and_in_bounds():
    space = {"f": (0.5, 2.0), "i": (10, 80), "l": ("log", 1e-3, 1.0), "c": ["edges", "none"]}
    a = RandomSearch(space, n=200, seed=7).points()
    assert a == RandomSearch(space, n=200, seed=7).points()
    assert a != RandomSearch(space, n=200, seed=8).points()
    f = np.array([p["f"] for p in a])
    i = np.array([p["i"] for p in a])
    lg = np.array([p["l"] for p in a])
    assert f.min() >= 0.5 and f.max() <= 2.0
    assert i.dtype.kind == "i" and i.min() >= 10 and i.max() <= 80 and len(set(i)) > 20
    assert lg.min() >= 1e-3 and lg.max() <= 1.0 and np.median(lg) < 0.1  # log-uniform: median near 0.03
    assert {p["c"] for p in a} == {"edges", "none"}


def test_local_processes_equal_in_process(sequences):
    serial = sweep(GRID, sequences, run_fn=standin_run, workers=0, progress=False)
    assert len(serial) == 8 and (serial["error"] == "").all()
    assert list(serial["task"]) == list(range(8))
    assert {"param.flatten.z_max_m", "param.flatten.max_range_m", "f1", "sequence"} <= set(serial.columns)
    # the parameters matter: a 3 m range limit loses walls of the large room
    large = serial[serial["sequence"] == "large"]
    assert large[large["param.flatten.max_range_m"] == 3.0]["f1"].max() < large[large["param.flatten.max_range_m"] == 40.0]["f1"].min()
    procs = sweep(GRID, sequences, run_fn=standin_run, workers=2, progress=False)
    pd.testing.assert_frame_equal(_table(serial), _table(procs))


def test_dask_local_cluster_equals_the_local_run(sequences):
    distributed = pytest.importorskip("distributed")
    local = sweep(GRID, sequences, run_fn=standin_run, workers=0, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            dask = sweep(GRID, sequences, run_fn=standin_run, scheduler=client, progress=False)
            # a scheduler address string works too
            dask2 = sweep(GRID, sequences[:1], run_fn=standin_run, scheduler=cluster.scheduler_address, progress=False)
    pd.testing.assert_frame_equal(_table(local), _table(dask))
    small = _table(local[local["sequence"] == "small"]).drop(columns=["task"])
    pd.testing.assert_frame_equal(small, _table(dask2).drop(columns=["task"]))


def test_failures_are_rows_and_bad_keys_fail_fast(sequences, tmp_path):
    nogt = room_sequence(tmp_path / "nogt", frames=1)
    (nogt / "gt.json").unlink()
    df = sweep({"flatten.z_max_m": [1.0]}, [sequences[0], str(nogt)], workers=0, progress=False,
               run_fn=standin_run_default_gt)
    assert df.loc[df["sequence"] == "nogt", "error"].str.contains("gt.json").all()
    assert (df.loc[df["sequence"] == "small", "error"] == "").all()
    with pytest.raises(ConfigError, match="flatten.z_mx_m"):
        sweep({"flatten.z_mx_m": [1.0]}, sequences, run_fn=standin_run, progress=False)
    with pytest.raises(FileNotFoundError):
        sweep(GRID, ["/no/such/seq"], run_fn=standin_run, progress=False)


def standin_run_default_gt(cfg, sequence):
    from bevstruct.datasets import open_dataset

    if open_dataset(sequence).gt_path is None:
        raise ValueError(f"{sequence}: no gt.json to score against")
    return standin_run(cfg, sequence)


def test_best_plot_and_save(sequences, tmp_path):
    df = sweep(GRID, sequences, run_fn=standin_run, workers=0, progress=False, out=tmp_path / "s.csv")
    back = pd.read_csv(tmp_path / "s.csv", keep_default_na=False)
    assert len(back) == len(df)
    b = best(df)
    assert b.iloc[0] == df.groupby(["param.flatten.z_max_m", "param.flatten.max_range_m"])["f1"].mean().max()
    from bevstruct.plot import plot_sweep

    plot_sweep(df, "f1", path=tmp_path / "f1.png")
    assert (tmp_path / "f1.png").stat().st_size > 1000


def test_cli_arg_parsing():
    assert parse_grid_arg(["a.b=1,2.5,x"]) == {"a.b": [1, 2.5, "x"]}
    assert parse_random_arg(["a=0.5:2", "b=1:9", "c=log:0.001:1", "d=p|q"]) == {
        "a": (0.5, 2), "b": (1, 9), "c": ("log", 0.001, 1.0), "d": ["p", "q"]}
    with pytest.raises(ValueError):
        parse_grid_arg(["nokey"])


def test_cli_sweep(sequences, tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    rc = cli.main(["sweep", *sequences, "--grid", "flatten.max_range_m=3,40", "--workers", "0", "--quiet",
                   "--out", str(out), "--plot", str(tmp_path / "p.png")])
    assert rc == 0, capsys.readouterr().err
    df = pd.read_csv(out, keep_default_na=False)
    assert len(df) == 4 and (df["error"] == "").all() and "f1" in df
    assert (tmp_path / "p.png").is_file()


def settings_run(cfg, sequence):
    """A sweep run_fn that reports the config it was given (module level: it pickles)."""
    return {"z_min": cfg.flatten.z_min_m, "z_max": cfg.flatten.z_max_m, "reach_top": cfg.flatten.reach_top_filter,
            "max_range": cfg.flatten.max_range_m, "hits": cfg.global_.confirm_hits}


def test_auto_settings_per_sequence_then_the_user_then_the_point(sequences, monkeypatch):
    from bevstruct import sweep as sweep_mod
    from bevstruct.autoconfig import auto_config
    from bevstruct.config import default_config
    from bevstruct.datasets import open_dataset

    chosen = [auto_config(open_dataset(s)).overrides() for s in sequences]
    assert all("flatten.z_min_m" in c and "flatten.z_max_m" in c for c in chosen)  # the rooms show a floor
    probed = []
    real = sweep_mod._chosen
    monkeypatch.setattr(sweep_mod, "_chosen", lambda s: probed.append(s) or real(s))
    grid = {"flatten.z_max_m": [1.3, 1.3]}  # two points: each sequence is still probed once
    df = sweep(grid, sequences, run_fn=settings_run, workers=0, progress=False, auto=True,
               overrides={"global_.confirm_hits": 2, "flatten.z_min_m": 0.05})
    assert sorted(probed) == sorted(sequences)
    assert (df["error"] == "").all(), df["error"].tolist()
    assert len(df) == 4
    for row, c in zip(df.to_dict("records"), chosen + chosen):
        assert row["auto"] == "; ".join(f"{k}={v}" for k, v in c.items())
        assert row["z_max"] == 1.3                    # the point wins over the chosen band top
        assert row["z_min"] == 0.05                   # the user's override wins over the chosen band bottom
        assert row["reach_top"] == c["flatten.reach_top_filter"]  # chosen, and neither the user nor the point set it
        assert row["hits"] == 2
    plain = sweep(grid, sequences, run_fn=settings_run, workers=0, progress=False)
    d = default_config()
    assert "auto" not in plain and (plain["z_min"] == d.flatten.z_min_m).all()
    assert (plain["reach_top"] == d.flatten.reach_top_filter).all()
    with pytest.raises(ValueError, match="auto"):
        sweep(grid, sequences, base_config=d, run_fn=settings_run, workers=0, progress=False, auto=True)


def test_cli_sweep_starts_from_each_sequences_settings(sequences, tmp_path, capsys):
    out = tmp_path / "auto.csv"
    assert cli.main(["sweep", sequences[0], "--grid", "flatten.max_range_m=40", "--workers", "0", "--quiet",
                     "--out", str(out)]) == 0
    assert "chosen from its own data" in capsys.readouterr().err
    df = pd.read_csv(out, keep_default_na=False)
    assert df["auto"].iloc[0].startswith("flatten.z_min_m=")
    assert cli.main(["sweep", sequences[0], "--grid", "flatten.max_range_m=40", "--workers", "0", "--quiet",
                     "--out", str(out), "--no-auto"]) == 0
    assert "auto" not in pd.read_csv(out, keep_default_na=False)
