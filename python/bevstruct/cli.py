"""The ``bevstruct`` command line.

    bevstruct run INPUT [--detector hough|lsd|ransac|yolo] [--config FILE] [--z-band ZMIN ZMAX] [--out DIR]
    bevstruct eval MAP GT
    bevstruct simulate SCENARIO --out DIR
    bevstruct dataset --out DIR
    bevstruct bench [INPUT]
    bevstruct sweep SEQ... (--grid KEY=V1,V2 | --random KEY=LO:HI --samples N) [--scheduler tcp://HOST:PORT]
    bevstruct config --dump
    bevstruct info INPUT
    bevstruct --version

Exit codes: 0 ok, 1 a failure while running, 2 bad input (paths, formats,
config keys; the message names the problem), 3 a feature this build lacks.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

EXIT_OK, EXIT_FAIL, EXIT_INPUT, EXIT_UNAVAILABLE = 0, 1, 2, 3


class CliError(Exception):
    def __init__(self, msg: str, code: int = EXIT_INPUT):
        super().__init__(msg)
        self.code = code


# ----------------------------------------------------------------------------- helpers

def _parse_sets(items: Optional[List[str]]) -> Dict[str, Any]:
    import yaml

    out: Dict[str, Any] = {}
    for it in items or []:
        if "=" not in it:
            raise CliError(f"--set {it!r}: expected KEY=VALUE (e.g. --set flatten.z_max_m=1.5)")
        k, v = it.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def _resolve_config(args: argparse.Namespace):
    from .config import load_config

    overrides = _parse_sets(getattr(args, "set", None))
    if getattr(args, "detector", None):
        overrides["detector"] = args.detector
    zb = getattr(args, "z_band", None)
    if zb is not None:
        zmin, zmax = zb
        if not zmin < zmax:
            raise CliError(f"--z-band: ZMIN ({zmin}) must be < ZMAX ({zmax})")
        overrides["flatten.z_min_m"] = zmin
        overrides["flatten.z_max_m"] = zmax
    return load_config(getattr(args, "config", None), overrides=overrides)


def _accepted(fn: Any, kw: Dict[str, Any]) -> Dict[str, Any]:
    """The keyword arguments `fn` takes (another stage's function may not take them all)."""
    import inspect

    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return kw
    if any(p.kind == p.VAR_KEYWORD for p in params.values()):
        return kw
    return {k: v for k, v in kw.items() if k in params}


def _open(path: str, loader: Optional[str] = None, options: Optional[List[str]] = None):
    import yaml

    from .datasets import open_dataset

    kw: Dict[str, Any] = {}
    for it in options or []:
        if "=" not in it:
            raise CliError(f"--loader-opt {it!r}: expected KEY=VALUE (e.g. --loader-opt columns=6)")
        k, v = it.split("=", 1)
        kw[k.strip()] = yaml.safe_load(v)
    try:
        return open_dataset(path, loader=loader, **kw)
    except TypeError as e:  # an option the loader does not take
        raise CliError(f"--loader-opt: {e}") from e


# ----------------------------------------------------------------------------- commands

def cmd_run(args: argparse.Namespace) -> int:
    from .runner import run_dataset

    ds = _open(args.input, args.loader, args.loader_opt)
    cfg = _resolve_config(args)
    out = Path(args.out) if args.out else Path("results") / Path(args.input).stem
    from . import _core

    refine = None
    if args.refine or args.refine_opt or args.complete:
        refine = {"min_scans": 2}
        for kv in args.refine_opt or []:
            if "=" not in kv:
                raise CliError(f"--refine-opt {kv!r}: expected KEY=VALUE (e.g. --refine-opt max_gap_m=1.0)")
            k, v = kv.split("=", 1)
            if not hasattr(_core.WallRefineConfig(), k):
                fields = [f for f in dir(_core.WallRefineConfig()) if not f.startswith("_") and f != "validate"]
                raise CliError(f"--refine-opt {k}: WallRefineConfig has no such field; fields: {', '.join(fields)}")
            try:
                refine[k] = json.loads(v)
            except ValueError:
                raise CliError(f"--refine-opt {k}: {v!r} is not a number") from None
    res = run_dataset(ds, cfg, out, progress=not args.quiet, max_frames=args.max_frames,
                      include_candidates=True if args.candidates else None, refine=refine,
                      complete=bool(args.complete))
    summ = res.stage_summary()
    print(f"{res.frames} frames -> {out}/ (map.json: {len(res.map.get('walls', []))} walls, "
          f"{len(res.map.get('columns', []))} columns, {len(res.map.get('rooms', []) or [])} rooms)")
    for stage, s in summ.items():
        print(f"  {stage:>16}: median {s['median']:.2f} ms  mean {s['mean']:.2f} ± {s['std']:.2f} ms")
    if res.metrics is not None:
        from .runner import summary_metrics

        print("  metrics: " + ", ".join(f"{k}={v:.3f}" for k, v in summary_metrics(res.metrics).items()))
    if res.refined_map is not None:
        r = res.refined_map["refine"]
        print(f"  refined against {r['points']} points -> {out}/map_refined.json: {r['walls_out']} walls "
              f"({r['walls_in']} in, {r['dropped']} dropped)")
        if res.refined_metrics is not None:
            from .runner import summary_metrics

            print("  refined metrics: " + ", ".join(f"{k}={v:.3f}" for k, v in summary_metrics(res.refined_metrics).items()))
    if res.completed_map is not None:
        c = res.completed_map["complete"]
        print(f"  completed -> {out}/map_completed.json: {c['added']} walls added ({c['candidates']} candidate lines)")
        if res.completed_metrics is not None:
            from .runner import summary_metrics

            print("  completed metrics: " + ", ".join(f"{k}={v:.3f}" for k, v in summary_metrics(res.completed_metrics).items()))
    return EXIT_OK


def cmd_eval(args: argparse.Namespace) -> int:
    from .runner import _json_default, eval_files, summary_metrics

    m = eval_files(args.map, args.gt)
    if args.json:
        Path(args.json).write_text(json.dumps(m, indent=1, default=_json_default))
    for k, v in summary_metrics(m).items():
        print(f"{k}: {v:.4f}")
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    try:
        from . import sim  # type: ignore[attr-defined]
    except (ImportError, AttributeError) as e:  # sim.py present but _core built without the simulator
        raise CliError(f"the simulator is not in this build (bevstruct.sim: {e})", EXIT_UNAVAILABLE) from e
    if not hasattr(sim, "simulate"):
        raise CliError("bevstruct.sim has no simulate() in this build", EXIT_UNAVAILABLE)
    kw: Dict[str, Any] = {}
    if args.frames is not None:
        kw["frames"] = args.frames
    if args.seed is not None:
        kw["seed"] = args.seed
    if args.sensor is not None:
        kw["sensor"] = args.sensor
    scenarios = getattr(sim, "SCENARIOS", None)
    if scenarios is not None and args.scenario not in scenarios:
        raise CliError(f"unknown scenario {args.scenario!r}; expected one of {', '.join(scenarios)}")
    out = sim.simulate(args.scenario, args.out, **_accepted(sim.simulate, kw))
    print(f"simulated {args.scenario} -> {out if out is not None else args.out}")
    return EXIT_OK


def cmd_dataset(args: argparse.Namespace) -> int:
    gen = None
    try:
        from . import sim  # type: ignore[attr-defined]

        gen = getattr(sim, "write_yolo_dataset", None)
    except (ImportError, AttributeError):
        pass
    if gen is not None:
        gen(args.out, **_accepted(gen, {"n_train": args.train, "n_val": args.val, "seed": args.seed,
                                        "progress": not args.quiet}))
    else:
        try:
            from .train import synth
        except ImportError as e:
            raise CliError(f"no YOLO training-data generator in this build ({e})", EXIT_UNAVAILABLE) from e
        synth.write_dataset(args.out, args.train, args.val, progress=not args.quiet)
    print(f"YOLO-OBB training data -> {args.out}")
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench

    rows = bench(args.input, frames=args.frames, repeat=args.repeat, cfg=_resolve_config(args), loader=args.loader)
    for r in rows:
        print(f"{r['stage']:>22}: median {r['median_ms']:8.3f} ms  mean {r['mean_ms']:8.3f} ± {r['std_ms']:.3f} ms"
              + (f"  ({r['note']})" if r.get("note") else ""))
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import Grid, RandomSearch, parse_grid_arg, parse_random_arg, sweep

    if bool(args.grid) == bool(args.random):
        raise CliError("sweep: give either --grid KEY=V1,V2,... or --random KEY=LO:HI (with --samples)")
    spec = Grid(parse_grid_arg(args.grid)) if args.grid else RandomSearch(parse_random_arg(args.random), n=args.samples, seed=args.seed)
    base = _resolve_config(args)
    df = sweep(spec, args.sequences, base_config=base, workers=args.workers, scheduler=args.scheduler,
               progress=not args.quiet, out=args.out)
    print(f"{len(df)} runs -> {args.out}")
    failed = df[df["error"] != ""] if "error" in df else df.iloc[:0]
    if len(failed):
        print(f"{len(failed)} runs failed, e.g.: {failed['error'].iloc[0]}", file=sys.stderr)
    if args.plot and "f1" in df:
        from .plot import plot_sweep

        plot_sweep(df, "f1", path=args.plot)
        print(f"plot -> {args.plot}")
    return EXIT_OK if len(failed) < len(df) else EXIT_FAIL


def cmd_config(args: argparse.Namespace) -> int:
    from .config import to_json, to_yaml

    cfg = _resolve_config(args)
    text = to_json(cfg) if args.format == "json" else to_yaml(cfg)
    if args.out:
        Path(args.out).write_text(text if text.endswith("\n") else text + "\n")
    else:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return EXIT_OK


def cmd_info(args: argparse.Namespace) -> int:
    import numpy as np

    from .datasets import guess_loader, loaders

    if args.input is None:
        for e in loaders():
            print(f"{e.name:>8}: {e.description}")
        return EXIT_OK
    ds = _open(args.input, args.loader, args.loader_opt)
    print(f"{args.input}: loader {args.loader or guess_loader(args.input)}, {len(ds)} frames")
    if len(ds):
        f = ds[0]
        lo, hi = (f.points.min(0), f.points.max(0)) if len(f.points) else (np.zeros(3), np.zeros(3))
        print(f"  frame 0: {len(f.points)} points ({'2D' if f.is_2d else '3D'}), pose {'yes' if f.pose is not None else 'no'}, "
              f"bounds {np.round(lo, 2).tolist()} .. {np.round(hi, 2).tolist()} m")
    return EXIT_OK


# ----------------------------------------------------------------------------- parser

def build_parser(version: str) -> argparse.ArgumentParser:
    from .config import DETECTORS

    p = argparse.ArgumentParser(prog="bevstruct", description="LiDAR scans -> BEV images -> a structural map.")
    p.add_argument("--version", action="version", version=f"bevstruct {version}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def config_args(sp: argparse.ArgumentParser, detector: bool = True) -> None:
        sp.add_argument("--config", metavar="FILE", help="YAML or JSON overlay onto the defaults")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one key (repeatable)")
        if detector:
            sp.add_argument("--detector", choices=DETECTORS, help="wall detector (overrides the config)")
        sp.add_argument("--z-band", nargs=2, type=float, metavar=("ZMIN", "ZMAX"),
                        help="kept z band in the sensor frame [m] (overrides flatten.z_min_m/z_max_m)")

    sp = sub.add_parser("run", help="run the pipeline over a dataset and write a results folder")
    sp.add_argument("input", help="KITTI folder, PCD/PLY file or folder, .npy/.npz, CARMEN log, Ouster pcap, 3DTK folder")
    sp.add_argument("--out", metavar="DIR", help="results folder (default results/<input name>)")
    sp.add_argument("--loader", help="force a loader (see `bevstruct info`)")
    sp.add_argument("--loader-opt", action="append", metavar="KEY=VALUE",
                    help="loader option, e.g. metadata=sensor.json, poses=traj.txt, max_range_m=50, columns=6")
    sp.add_argument("--max-frames", type=int, metavar="N")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument("--candidates", action="store_true",
                    help="also export unconfirmed walls (automatic when the input has fewer frames than global_.confirm_hits)")
    sp.add_argument("--refine", action="store_true",
                    help="also write map_refined.json: the map refined against the run's points "
                         "(bevstruct.realdata.refine_map, support from >= 2 scans)")
    sp.add_argument("--complete", action="store_true",
                    help="also write map_completed.json: the refined map plus walls where the run's points show "
                         "straight structure no wall explains (bevstruct.realdata.complete_map; implies --refine)")
    sp.add_argument("--refine-opt", action="append", metavar="KEY=VALUE",
                    help="a WallRefineConfig field for --refine, e.g. max_gap_m=1.0 or min_scans=1 (implies --refine)")
    config_args(sp)
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("eval", help="score a map.json against a gt.json")
    sp.add_argument("map")
    sp.add_argument("gt")
    sp.add_argument("--json", metavar="FILE", help="also write the full metrics")
    sp.set_defaults(func=cmd_eval)

    sp = sub.add_parser("simulate", help="simulate a sequence (garage, corridor, laboratory, hallway)")
    sp.add_argument("scenario")
    sp.add_argument("--out", required=True, metavar="DIR")
    sp.add_argument("--frames", type=int)
    sp.add_argument("--seed", type=int)
    sp.add_argument("--sensor", help="sensor preset (e.g. os2-64, os2-128, laser-2d) or an Ouster metadata JSON")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("dataset", help="write YOLO-OBB training data")
    sp.add_argument("--out", required=True, metavar="DIR")
    sp.add_argument("--train", type=int, default=2000)
    sp.add_argument("--val", type=int, default=200)
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--quiet", action="store_true")
    sp.set_defaults(func=cmd_dataset)

    sp = sub.add_parser("bench", help="time the stages (on INPUT, or a synthetic room)")
    sp.add_argument("input", nargs="?")
    sp.add_argument("--frames", type=int, default=5)
    sp.add_argument("--repeat", type=int, default=5)
    sp.add_argument("--loader")
    sp.add_argument("--csv", metavar="FILE")
    config_args(sp)
    sp.set_defaults(func=cmd_bench)

    sp = sub.add_parser("sweep", help="parameter sweep over config values x sequences")
    sp.add_argument("sequences", nargs="+", help="sequence folders with gt.json")
    sp.add_argument("--grid", action="append", metavar="KEY=V1,V2,...")
    sp.add_argument("--random", action="append", metavar="KEY=LO:HI")
    sp.add_argument("--samples", type=int, default=10)
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--workers", type=int, help="local processes (0 = in this process)")
    sp.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a Dask cluster")
    sp.add_argument("--out", default="sweep.csv", metavar="FILE", help=".csv or .parquet")
    sp.add_argument("--plot", metavar="FILE", help="F1 against each parameter (PNG/SVG)")
    sp.add_argument("--quiet", action="store_true")
    config_args(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("config", help="print the resolved config")
    sp.add_argument("--dump", action="store_true", help="print it (the default action)")
    sp.add_argument("--format", choices=("yaml", "json"), default="yaml")
    sp.add_argument("--out", metavar="FILE")
    config_args(sp)
    sp.set_defaults(func=cmd_config)

    sp = sub.add_parser("info", help="show the loader and frames of an input (or list the loaders)")
    sp.add_argument("input", nargs="?")
    sp.add_argument("--loader")
    sp.add_argument("--loader-opt", action="append", metavar="KEY=VALUE")
    sp.set_defaults(func=cmd_info)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    try:
        from . import __version__  # imports the extension
    except ImportError as e:
        print(f"bevstruct: error: cannot import the C++ extension bevstruct._core ({e})", file=sys.stderr)
        return EXIT_UNAVAILABLE
    parser = build_parser(__version__)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    from .config import ConfigError
    from .datasets import DatasetError
    from .runner import FeatureUnavailable

    try:
        return args.func(args)
    except CliError as e:
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return e.code
    except FeatureUnavailable as e:
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, DatasetError, ConfigError) as e:
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except (ValueError, RuntimeError, OSError) as e:
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print(f"bevstruct {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
