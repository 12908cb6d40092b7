"""Parameter sweeps: config values × sequences → a pandas table of metrics.

    >>> from bevstruct.sweep import Grid, RandomSearch, sweep
    >>> df = sweep(Grid({"hough.threshold": [20, 40, 60]}), ["runs/garage", "runs/corridor"])
    >>> df = sweep(RandomSearch({"flatten.z_max_m": (0.8, 2.0)}, n=20, seed=1), seqs, scheduler="tcp://head:8786")

Each task is one (parameter point, sequence): the config is the base config
overlaid with the point (dotted keys, as in ``bevstruct run --set``), the
sequence runs through the pipeline, and the map is scored against the
sequence's gt.json. Tasks run in local worker processes by default
(``workers`` of them), in this process with ``workers=0``, or on a Dask
cluster with ``scheduler="tcp://HOST:PORT"`` (or a ``distributed.Client``).
Rows come back sorted by task, so every backend gives the same table.

With ``auto=True`` (``bevstruct sweep``'s default) each sequence starts from
the settings chosen from its own data (``bevstruct.autoconfig``, as
``bevstruct run`` does), then the user's ``config`` file and ``overrides``,
then the point: a swept key always wins, and the ``auto`` column lists what
was chosen for that sequence.

Columns: ``task``, ``sequence``, ``param.<key>`` for each swept key, the
metrics (``f1``, ``precision``, ``recall``, ...), ``frames``, ``seconds``,
``auto`` (with ``auto=True``), ``error`` (empty unless the task failed;
failures do not stop the sweep).
"""
from __future__ import annotations

import itertools
import math
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

PathLike = Union[str, Path]
RunFn = Callable[[Any, str], Dict[str, Any]]


# ----------------------------------------------------------------------------- specs

@dataclass
class Grid:
    """Cartesian product of the listed values (dotted config keys)."""

    values: Mapping[str, Sequence[Any]]

    def points(self) -> List[Dict[str, Any]]:
        for k, v in self.values.items():
            if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
                raise ValueError(f"Grid: {k} needs a list of values, got {v!r}")
        keys = list(self.values)
        return [dict(zip(keys, combo)) for combo in itertools.product(*(list(self.values[k]) for k in keys))]


@dataclass
class RandomSearch:
    """`n` random points. Each key maps to (lo, hi) floats → uniform,
    (lo, hi) ints → integer in [lo, hi], ("log", lo, hi) → log-uniform,
    or a list → uniform choice. Seeded: the same seed gives the same points."""

    space: Mapping[str, Any]
    n: int = 10
    seed: int = 0

    def points(self) -> List[Dict[str, Any]]:
        if self.n < 1:
            raise ValueError(f"RandomSearch.n must be >= 1, got {self.n}")
        rng = np.random.default_rng(self.seed)
        out = []
        for _ in range(self.n):
            p = {}
            for k, s in self.space.items():
                p[k] = _sample(rng, k, s)
            out.append(p)
        return out


def _sample(rng: np.random.Generator, key: str, s: Any) -> Any:
    if isinstance(s, list):
        if not s:
            raise ValueError(f"RandomSearch: {key} has an empty choice list")
        return s[int(rng.integers(len(s)))]
    if isinstance(s, tuple) and len(s) == 3 and s[0] == "log":
        lo, hi = float(s[1]), float(s[2])
        if not 0 < lo <= hi:
            raise ValueError(f"RandomSearch: {key} log range needs 0 < lo <= hi, got {s}")
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    if isinstance(s, tuple) and len(s) == 2:
        lo, hi = s
        if isinstance(lo, int) and isinstance(hi, int) and not isinstance(lo, bool):
            return int(rng.integers(lo, hi + 1))
        return float(rng.uniform(float(lo), float(hi)))
    raise ValueError(f"RandomSearch: {key}: expected (lo, hi), ('log', lo, hi) or a list of choices, got {s!r}")


def points_of(spec: Any) -> List[Dict[str, Any]]:
    """Parameter points of a Grid, a RandomSearch, a dict (a grid) or a list of dicts."""
    if isinstance(spec, (Grid, RandomSearch)):
        return spec.points()
    if isinstance(spec, Mapping):
        return Grid(spec).points()
    if isinstance(spec, (list, tuple)) and all(isinstance(p, Mapping) for p in spec):
        return [dict(p) for p in spec]
    raise TypeError(f"sweep spec: expected Grid, RandomSearch, a dict of lists or a list of dicts, got {type(spec).__name__}")


# ----------------------------------------------------------------------------- one task

def default_run_fn(cfg: Any, sequence: str) -> Dict[str, Any]:
    """Runs the pipeline over `sequence` and scores the map against its gt.json."""
    import tempfile

    from .datasets import open_dataset
    from .runner import run_dataset, summary_metrics

    ds = open_dataset(sequence)
    if getattr(ds, "gt_path", None) is None:
        raise ValueError(f"{sequence}: no gt.json to score against")
    with tempfile.TemporaryDirectory(prefix="bevstruct-sweep-") as tmp:
        res = run_dataset(ds, cfg, tmp, progress=False)
    out = summary_metrics(res.metrics or {})
    out["frames"] = res.frames
    summ = res.stage_summary()
    if "total" in summ:
        out["total_ms_median"] = summ["total"]["median"]
    return out


@dataclass(frozen=True)
class Recipe:
    """How a task's config is made (picklable): the defaults, or with `auto`
    the settings chosen from the sequence's data (probed once per sequence,
    by :func:`sweep`), then `base` (a nested dict), the `config` file or
    preset, the dotted `overrides`, and the point."""

    base: Tuple[Tuple[str, Any], ...] = ()
    config: Optional[str] = None
    overrides: Tuple[Tuple[str, Any], ...] = ()
    auto: bool = False

    def build(self, params: Mapping[str, Any], chosen: Optional[Mapping[str, Any]] = None) -> Any:
        """The config of one task; `chosen` = the sequence's automatic choices (dotted)."""
        from .config import load_config, overlay

        start = load_config(None, overrides=dict(chosen)) if chosen else _default()
        return load_config(self.config, overrides={**dict(self.overrides), **params},
                           base=overlay(start, dict(self.base)))


def _chosen(sequence: str) -> Dict[str, Any]:
    """The automatic choices for `sequence` (dotted key -> value)."""
    from .autoconfig import auto_config
    from .datasets import open_dataset

    return auto_config(open_dataset(sequence)).overrides()


#: A task: (index, point, sequence, recipe, the sequence's choices or the error that probing it raised, run_fn).
Task = Tuple[int, Dict[str, Any], str, Recipe, Union[Dict[str, Any], str], Optional[RunFn]]


def _task(args: Task) -> Dict[str, Any]:
    """Worker entry point: picklable arguments only (plain dicts and paths)."""
    index, params, sequence, recipe, chosen, run_fn = args

    row: Dict[str, Any] = {"task": index, "sequence": Path(sequence).name}
    for k, v in params.items():
        row[f"param.{k}"] = v
    t0 = time.perf_counter()
    try:
        if isinstance(chosen, str):  # probing the sequence failed: every task of it is a failed row
            raise ValueError(chosen)
        if recipe.auto:
            row["auto"] = "; ".join(f"{k}={v}" for k, v in chosen.items())
        cfg = recipe.build(params, chosen)
        metrics = (run_fn or default_run_fn)(cfg, sequence)
        row.update(metrics)
        row["error"] = ""
    except Exception as e:  # a failed point is a row, not the end of the sweep
        row["error"] = f"{type(e).__name__}: {e}"
        if os.environ.get("BEVSTRUCT_SWEEP_TRACEBACK"):
            row["error"] += "\n" + traceback.format_exc()
    row["seconds"] = time.perf_counter() - t0
    return row


def _default():
    from .config import default_config

    return default_config()


# ----------------------------------------------------------------------------- the sweep

def sweep(spec: Any, sequences: Sequence[PathLike], base_config: Any = None, run_fn: Optional[RunFn] = None,
          workers: Optional[int] = None, scheduler: Any = None, progress: bool = True, out: Optional[PathLike] = None,
          config: Optional[PathLike] = None, overrides: Optional[Mapping[str, Any]] = None, auto: bool = False):
    """Runs every parameter point on every sequence; returns a pandas DataFrame.

    Args:
        spec: Grid, RandomSearch, a dict of value lists (a grid) or a list of dicts.
        sequences: dataset paths (anything ``open_dataset`` reads, with gt.json).
        base_config: a Config (or a nested dict) the points overlay; default: the defaults.
            A whole Config fixes every field, so it cannot go with ``auto``.
        config, overrides: a config file or shipped preset, and dotted overrides, over the base.
        auto: start each sequence from the settings chosen from its data (see the module doc).
        run_fn: ``run_fn(cfg, sequence_path) -> dict of metrics``; picklable
            (a module-level function) for process and Dask backends.
        workers: local processes (default: CPU count, at most the task count);
            0 runs in this process.
        scheduler: ``"tcp://HOST:PORT"`` or a ``distributed.Client``: run on Dask.
        out: also write the table here (.csv, or .parquet when an engine is installed).
    """
    import pandas as pd

    from .config import Section, to_dict

    pts = points_of(spec)
    if not sequences:
        raise ValueError("sweep: no sequences given")
    seqs = [str(s) for s in sequences]
    for s in seqs:
        if not Path(s).exists():
            raise FileNotFoundError(f"sweep: sequence does not exist: {s}")
    if auto and isinstance(base_config, Section):
        raise ValueError("sweep: auto=True starts from each sequence's own settings; a whole Config as base_config "
                         "would override every one of them (pass only your own keys, as a dict or overrides)")
    base = to_dict(base_config) if isinstance(base_config, Section) else dict(base_config or {})
    recipe = Recipe(base=tuple(base.items()), config=None if config is None else str(config),
                    overrides=tuple((overrides or {}).items()), auto=bool(auto))
    _check_keys(pts, recipe)
    chosen: Dict[str, Union[Dict[str, Any], str]] = {}
    for s in seqs if auto else ():  # once per sequence, not once per task
        try:
            chosen[s] = _chosen(s)
        except Exception as e:  # reported in that sequence's rows, as any failed task
            chosen[s] = f"{s}: automatic settings: {type(e).__name__}: {e}"
    tasks: List[Task] = [(i, p, s, recipe, chosen.get(s, {}), run_fn)
                         for i, (p, s) in enumerate(itertools.product(pts, seqs))]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc="sweep", unit="task")
    rows: List[Dict[str, Any]] = []
    try:
        if scheduler is not None:
            rows = _run_dask(tasks, scheduler, bar)
        elif workers == 0 or len(tasks) == 1:
            for t in tasks:
                rows.append(_task(t))
                if bar:
                    bar.update()
        else:
            rows = _run_processes(tasks, workers, bar)
    finally:
        if bar:
            bar.close()
    df = pd.DataFrame(sorted(rows, key=lambda r: r["task"]))
    if out is not None:
        save_table(df, out)
    return df


def _check_keys(points: List[Dict[str, Any]], recipe: Recipe) -> None:
    """Fail fast (before any worker starts) on unknown keys or bad values (over
    the defaults: the automatic settings only set known keys)."""
    for p in {tuple(sorted((k, repr(v)) for k, v in pt.items())): pt for pt in points}.values():
        recipe.build(p)


def _run_processes(tasks, workers, bar) -> List[Dict[str, Any]]:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    n = workers or os.cpu_count() or 1
    n = max(1, min(n, len(tasks)))
    rows = []
    # fork is fast and keeps the imported extension; spawn where fork is unavailable
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
        futs = [ex.submit(_task, t) for t in tasks]
        for f in as_completed(futs):
            rows.append(f.result())
            if bar:
                bar.update()
    return rows


def _run_dask(tasks, scheduler, bar) -> List[Dict[str, Any]]:
    from distributed import Client, as_completed

    own = isinstance(scheduler, str)
    client = Client(scheduler) if own else scheduler
    try:
        futs = client.map(_task, tasks, pure=False)
        rows = []
        for f in as_completed(futs):
            rows.append(f.result())
            if bar:
                bar.update()
        return rows
    finally:
        if own:
            client.close()


def save_table(df, path: PathLike) -> Path:
    """CSV by default; .parquet needs pyarrow or fastparquet."""
    p = Path(path)
    if p.suffix.lower() == ".parquet":
        try:
            df.to_parquet(p)
        except ImportError as e:
            raise RuntimeError(f"{p}: writing parquet needs pyarrow or fastparquet ({e}); use .csv") from e
    else:
        df.to_csv(p, index=False)
    return p


def best(df, metric: str = "f1"):
    """The parameter point with the best mean `metric` over sequences (a Series)."""
    params = [c for c in df.columns if c.startswith("param.")]
    ok = df[df["error"] == ""] if "error" in df else df
    if ok.empty or metric not in ok:
        raise ValueError(f"no successful rows with a {metric!r} column")
    g = ok.groupby(params, dropna=False)[metric].mean() if params else ok[metric]
    return g.sort_values(ascending=False).head(1)


def parse_grid_arg(items: Sequence[str]) -> Dict[str, List[Any]]:
    """CLI: ["hough.threshold=20,40", "flatten.z_max_m=1.0,1.5"] → a grid dict (values YAML-parsed)."""
    import yaml

    grid: Dict[str, List[Any]] = {}
    for it in items:
        if "=" not in it:
            raise ValueError(f"--grid {it!r}: expected KEY=V1,V2,...")
        k, v = it.split("=", 1)
        grid[k.strip()] = [yaml.safe_load(x) for x in v.split(",") if x.strip() != ""]
        if not grid[k.strip()]:
            raise ValueError(f"--grid {it!r}: no values")
    return grid


def parse_random_arg(items: Sequence[str]) -> Dict[str, Any]:
    """CLI: ["flatten.z_max_m=0.8:2.0", "hough.threshold=10:80", "x=log:1e-3:1", "d=a|b"] → a space."""
    import yaml

    space: Dict[str, Any] = {}
    for it in items:
        if "=" not in it:
            raise ValueError(f"--random {it!r}: expected KEY=LO:HI, KEY=log:LO:HI or KEY=A|B|C")
        k, v = it.split("=", 1)
        if "|" in v:
            space[k] = [yaml.safe_load(x) for x in v.split("|")]
        else:
            parts = v.split(":")
            if parts[0] == "log" and len(parts) == 3:
                space[k] = ("log", float(parts[1]), float(parts[2]))
            elif len(parts) == 2:
                lo, hi = (yaml.safe_load(x) for x in parts)
                space[k] = (lo, hi)
            else:
                raise ValueError(f"--random {it!r}: expected KEY=LO:HI, KEY=log:LO:HI or KEY=A|B|C")
    return space
