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

Exit codes, one rule for every command: 0 ok; 2 the input was rejected (an
argument, a file, a model or a config key that the message names: missing,
malformed, corrupt or out of range); 1 a run that failed on accepted input
(e.g. the output folder cannot be written); 3 a feature this build lacks (the extension, or an optional package: the message names the extra).
Errors are one line on stderr, never a traceback, except for a bug (an
exception that no input check raised), whose traceback is printed with exit 1.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

from .errors import MissingDependency
from .odometry import POSE_SOURCES

EXIT_OK, EXIT_FAIL, EXIT_INPUT, EXIT_UNAVAILABLE = 0, 1, 2, 3

#: Suffixes that wrap another format (aces-corrected.log.gz is a .log).
_COMPRESSED = (".gz", ".bz2", ".xz", ".zst")


class CliError(Exception):
    def __init__(self, msg: str, code: int = EXIT_INPUT):
        super().__init__(msg)
        self.code = code


# ----------------------------------------------------------------------------- helpers

class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's layout and appends each option's default to its
    help (not for flags, nor where the help already says what the absence means)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        h = action.help or ""
        d = action.default
        if "%(default)" in h or d is None or d is argparse.SUPPRESS or isinstance(d, bool) or not action.option_strings:
            return h
        return h + " (default: %(default)s)"


def _int_at_least(lo: int) -> Any:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{v} must be >= {lo}")
        return v

    parse.__name__ = f"integer >= {lo}"
    return parse


def input_stem(path: str) -> str:
    """The name of an input without its format suffixes: runs/garage -> garage,
    aces-corrected.log.gz -> aces-corrected, scan.pcd -> scan."""
    p = Path(path.rstrip("/"))
    name = p.name
    if p.suffix.lower() in _COMPRESSED:
        name = Path(name).stem
    return Path(name).stem if not p.is_dir() else name


def _plausibility_warning(points: Any, loader: Optional[str]) -> Optional[str]:
    """A warning when a frame's coordinates look like another column layout
    was read as x y z (e.g. a 6-column x y z r g b .bin read as x y z i)."""
    import numpy as np

    if len(points) == 0:
        return None
    xyz = np.asarray(points[:, :3], dtype=np.float64)
    finite = xyz[np.all(np.isfinite(xyz), axis=1)]
    if len(finite) == 0:
        return f"frame 0 has no finite point: is the {loader} layout right for this file?"
    r = np.linalg.norm(finite, axis=1)
    far = float(np.percentile(r, 99))
    if far > 300.0:  # no LiDAR ranges this far indoors; colour bytes read as metres reach 255 m+
        return (f"frame 0's points reach {far:.0f} m (99th percentile of the range): implausible for a LiDAR "
                f"frame read with the {loader} loader's column layout; if the file has other columns, "
                f"say so (e.g. --loader-opt columns=6)")
    return None


def _warn(command: str, msg: str) -> None:
    print(f"bevstruct {command}: warning: {msg}", file=sys.stderr)


def _parse_sets(items: Optional[List[str]]) -> Dict[str, Any]:
    import yaml

    out: Dict[str, Any] = {}
    for it in items or []:
        if "=" not in it:
            raise CliError(f"--set {it!r}: expected KEY=VALUE (e.g. --set flatten.z_max_m=1.5)")
        k, v = it.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def _cli_overrides(args: argparse.Namespace) -> Dict[str, Any]:
    """The dotted overrides that --set, --detector and --z-band give."""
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
    return overrides


def _resolve_config(args: argparse.Namespace, base: Any = None):
    from .config import load_config

    return load_config(getattr(args, "config", None), overrides=_cli_overrides(args), base=base)


def _open(path: str, loader: Optional[str] = None, options: Optional[List[str]] = None, topic: Optional[str] = None):
    import yaml

    from .datasets import guess_loader, open_dataset

    kw: Dict[str, Any] = {}
    for it in options or []:
        if "=" not in it:
            raise CliError(f"--loader-opt {it!r}: expected KEY=VALUE (e.g. --loader-opt columns=6)")
        k, v = it.split("=", 1)
        kw[k.strip()] = yaml.safe_load(v)
    if topic is not None:
        if (loader or guess_loader(path)) != "rosbag":
            raise CliError(f"--topic: {path} is not a ROS bag (the option picks a bag's scan topic)")
        kw["topic"] = topic
    try:
        return open_dataset(path, loader=loader, **kw)
    except TypeError as e:  # an option the loader does not take
        raise CliError(f"--loader-opt: {e}") from e


# ----------------------------------------------------------------------------- commands

def cmd_run(args: argparse.Namespace) -> int:
    from .runner import run_dataset

    ds = _open(args.input, args.loader, args.loader_opt, args.topic)
    out = Path(args.out) if args.out else Path("results") / input_stem(args.input)
    estimated = None
    if len(ds):
        from .odometry import EstimatedPoses, choose_pose_source, kiss_icp_poses, scan_matcher_poses

        choice = choose_pose_source(ds[0], args.pose_source)
        if not args.quiet:
            print(f"poses: {choice.reason}")
        for msg in choice.warnings:
            _warn("run", msg)
        if choice.source == "kiss-icp":
            estimated, note = kiss_icp_poses(ds, max_frames=args.max_frames, progress=not args.quiet)
            if not args.quiet:
                print(f"  {note}")
            ds = EstimatedPoses(ds, estimated, "kiss-icp")
        elif choice.source == "scan-matcher":
            estimated, note = scan_matcher_poses(ds, max_frames=args.max_frames, progress=not args.quiet)
            if not args.quiet:
                print(f"  {note}")
            ds = EstimatedPoses(ds, estimated, "scan-matcher")
        elif choice.source == "identity" and ds[0].pose is not None:
            import numpy as np

            n = len(ds) if args.max_frames is None else min(len(ds), args.max_frames)
            ds = EstimatedPoses(ds, np.tile(np.eye(4), (n, 1, 1)), "identity")
    header = ""
    base = None
    if not args.no_auto and len(ds):
        from .autoconfig import auto_config

        ac = auto_config(ds)
        base = ac.base_config()
        header = ac.yaml_comment()
        if not args.quiet:
            print("auto-config (--no-auto turns it off; --config and --set override it):")
            for line in ac.lines():
                print(f"  {line}")
        for msg in ac.warnings:
            _warn("run", msg)
    cfg = _resolve_config(args, base=base)
    from . import _core
    from .datasets import guess_loader

    if len(ds):
        w = _plausibility_warning(ds[0].points, args.loader or guess_loader(args.input))
        if w:
            _warn("run", w)

    refine = None
    if args.refine or args.refine_opt or args.complete:
        from .config import set_fields

        refine = {"min_scans": 2}
        for kv in args.refine_opt or []:
            if "=" not in kv:
                raise CliError(f"--refine-opt {kv!r}: expected KEY=VALUE (e.g. --refine-opt max_gap_m=1.0)")
            k, v = kv.split("=", 1)
            try:
                refine[k] = json.loads(v)
            except ValueError:
                raise CliError(f"--refine-opt {k}: {v!r} is not a number") from None
            try:
                set_fields(_core.WallRefineConfig(), {k: refine[k]}, "--refine-opt")
            except (ValueError, TypeError) as e:
                raise CliError(str(e)) from None
    res = run_dataset(ds, cfg, out, progress=not args.quiet, max_frames=args.max_frames,
                      include_candidates=True if args.candidates else None, refine=refine,
                      complete=bool(args.complete), config_header=header)
    for w in res.warnings:
        _warn("run", w)
    if estimated is not None:
        from .odometry import write_poses

        write_poses(out / "poses.txt", estimated)
    if args.quiet:
        return EXIT_OK
    if estimated is not None:
        print(f"estimated poses -> {out}/poses.txt (KITTI, T_map_sensor, map = the first scan's sensor frame)")
    summ = res.stage_summary()
    method = res.map.get("rooms_method") or "none"
    why = {"free_space": "from the free space the sensor saw and the walls, doorways closed",
           "wall_graph": "the closed faces of the wall graph (no free space was kept)"}.get(method, "rooms are off")
    print(f"{res.frames} frames -> {out}/ (map.json: {len(res.map.get('walls', []))} walls, "
          f"{len(res.map.get('columns', []))} columns, {len(res.map.get('rooms', []) or [])} rooms, "
          f"{len(res.map.get('doors', []) or [])} doors; rooms: {method}, {why})")
    if res.detector_backend:
        print(f"  detector {res.detector} on {res.detector_backend}")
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
    from .eval import eval_files, json_default
    from .runner import summary_metrics

    m = eval_files(args.map, args.gt)
    if args.json:
        Path(args.json).write_text(json.dumps(m, indent=1, default=json_default))
    if args.quiet:
        return EXIT_OK
    for k, v in summary_metrics(m).items():
        print(f"{k}: {v:.4f}")
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    from .sim import SCENARIOS, simulate

    kw: Dict[str, Any] = {}
    if args.frames is not None:
        kw["frames"] = args.frames
    if args.seed is not None:
        kw["seed"] = args.seed
    if args.sensor is not None:
        kw["sensor"] = args.sensor
    if args.scenario not in SCENARIOS:
        raise CliError(f"unknown scenario {args.scenario!r}; expected one of {', '.join(SCENARIOS)}")
    out = simulate(args.scenario, args.out, **kw)
    print(f"simulated {args.scenario} -> {out}")
    return EXIT_OK


def cmd_dataset(args: argparse.Namespace) -> int:
    from .yolo_data import write_yolo_dataset

    write_yolo_dataset(args.out, n_train=args.train, n_val=args.val, seed=args.seed, progress=not args.quiet)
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
    _resolve_config(args)  # a bad --config / --set fails here, before any worker starts
    if not args.no_auto:
        print("sweep: each sequence starts from the settings chosen from its own data (column 'auto'; "
              "--no-auto for the library defaults), then --config and --set, then the point", file=sys.stderr)
    df = sweep(spec, args.sequences, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
               out=args.out, config=args.config, overrides=_cli_overrides(args), auto=not args.no_auto)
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
    ds = _open(args.input, args.loader, args.loader_opt, args.topic)
    loader = args.loader or guess_loader(args.input)
    print(f"{args.input}: loader {loader}, {len(ds)} frames")
    if loader == "rosbag":
        from .datasets.rosbag import describe_bag

        for line in describe_bag(args.input):
            print(f"  {line}")
        print(f"  topic {ds.topic} ({ds.msgtype.split('/')[-1]}), poses: {ds.pose.source}")
    if len(ds):
        f = ds[0]
        w = _plausibility_warning(f.points, loader)
        if w:
            _warn("info", w)
        lo, hi = (f.points.min(0), f.points.max(0)) if len(f.points) else (np.zeros(3), np.zeros(3))
        print(f"  frame 0: {len(f.points)} points ({'2D' if f.is_2d else '3D'}), pose {'yes' if f.pose is not None else 'no'}, "
              f"bounds {np.round(lo, 2).tolist()} .. {np.round(hi, 2).tolist()} m")
    return EXIT_OK


# ----------------------------------------------------------------------------- parser

def build_parser(version: str) -> argparse.ArgumentParser:
    from .config import DETECTORS
    from .resources import preset_names

    fmt = _HelpFormatter
    p = argparse.ArgumentParser(prog="bevstruct", description="LiDAR scans -> BEV images -> a structural map.",
                                epilog="Exit codes" + (__doc__ or "Exit codes").split("Exit codes", 1)[1],
                                formatter_class=fmt)
    p.add_argument("--version", action="version", version=f"bevstruct {version}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    pos = _int_at_least(1)

    def config_args(sp: argparse.ArgumentParser, detector: bool = True) -> None:
        sp.add_argument("--config", metavar="NAME|FILE",
                        help=f"a shipped preset ({', '.join(preset_names())}) or a YAML/JSON file, "
                             "overlaid onto the defaults (default: the library defaults)")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override one config key, on top of --config (repeatable), e.g. flatten.z_max_m=1.5")
        if detector:
            sp.add_argument("--detector", choices=DETECTORS, help="wall detector (default: the config's, hough)")
        sp.add_argument("--z-band", nargs=2, type=float, metavar=("ZMIN", "ZMAX"),
                        help="kept z band in the sensor frame [m], overriding flatten.z_min_m/z_max_m "
                             "(default: the config's; for `run`, chosen relative to the floor found in the data)")

    def loader_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--loader", help="force a loader, by name (default: guessed from the path; "
                                         "`bevstruct info` lists them)")
        sp.add_argument("--loader-opt", action="append", metavar="KEY=VALUE",
                        help="a loader option (repeatable), e.g. metadata=sensor.json, poses=traj.txt, "
                             "max_range_m=50, columns=6")
        sp.add_argument("--topic", help="a ROS bag's PointCloud2 or LaserScan topic (default: the PointCloud2 topic "
                                        "with the most messages, else the LaserScan one)")

    sp = sub.add_parser("run", help="run the pipeline over a recording and write a results folder",
                        formatter_class=fmt)
    sp.add_argument("input", help="the recording: a KITTI folder, PCD/PLY file or folder, .npy/.npz, "
                                  "CARMEN log, Ouster pcap, 3DTK folder, ROS bag")
    sp.add_argument("--out", metavar="DIR", help="results folder (default: results/<input name without suffixes>)")
    loader_args(sp)
    sp.add_argument("--max-frames", type=pos, metavar="N", help="map only the first N frames (default: all)")
    sp.add_argument("--quiet", action="store_true",
                    help="print nothing but warnings and errors (no progress bar, no timing table)")
    sp.add_argument("--candidates", action="store_true",
                    help="also export unconfirmed walls (automatic when the input has fewer frames than "
                         "global_.confirm_hits)")
    sp.add_argument("--refine", action="store_true",
                    help="also write map_refined.json: the map refined against the run's points "
                         "(bevstruct.realdata.refine_map, support from >= 2 scans)")
    sp.add_argument("--complete", action="store_true",
                    help="also write map_completed.json: the refined map plus walls where the run's points show "
                         "straight structure no wall explains (bevstruct.realdata.complete_map; implies --refine)")
    sp.add_argument("--refine-opt", action="append", metavar="KEY=VALUE",
                    help="a WallRefineConfig field for --refine (repeatable), e.g. max_gap_m=1.0 or min_scans=1 "
                         "(implies --refine)")
    sp.add_argument("--no-auto", action="store_true",
                    help="do not choose settings from the data (the z band relative to the floor, the reach-top "
                         "filter with the sensor's ring step, a 2D scanner's field of view; bevstruct.autoconfig)")
    sp.add_argument("--pose-source", choices=POSE_SOURCES, default="auto",
                    help="auto: the input's poses, else KISS-ICP odometry for 3D frames (extra odometry) or the "
                         "2D scan matcher for 2D scans (both write poses.txt); input: require the input's; "
                         "kiss-icp / scan-matcher: estimate even when the input has poses; identity: every frame "
                         "at the identity pose")
    config_args(sp)
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("eval", help="score a map.json against a gt.json", formatter_class=fmt)
    sp.add_argument("map", help="the map to score (a map.json, whose walls carry ids)")
    sp.add_argument("gt", help="the ground truth (a gt.json)")
    sp.add_argument("--json", metavar="FILE", help="also write the full metrics to FILE (default: none)")
    sp.add_argument("--quiet", action="store_true", help="print nothing (with --json)")
    sp.set_defaults(func=cmd_eval)

    sp = sub.add_parser("simulate", help="simulate a recording (garage, corridor, laboratory, hallway)",
                        formatter_class=fmt)
    sp.add_argument("scenario", help="garage, corridor, laboratory or hallway")
    sp.add_argument("--out", required=True, metavar="DIR", help="the recording's folder (KITTI layout + gt.json)")
    sp.add_argument("--frames", type=pos, help="frames to simulate (default: the scenario's own)")
    sp.add_argument("--seed", type=_int_at_least(0), help="random seed (default: 0)")
    sp.add_argument("--sensor", help="sensor preset (e.g. os2-64, os2-128, vlp16, os1-64, laser-2d) or an Ouster metadata JSON "
                                     "(default: os2-64)")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("dataset", help="write YOLO-OBB training data", formatter_class=fmt)
    sp.add_argument("--out", required=True, metavar="DIR", help="the dataset's folder (images/, labels/)")
    sp.add_argument("--train", type=pos, default=2000, help="training images")
    sp.add_argument("--val", type=pos, default=200, help="validation images")
    sp.add_argument("--seed", type=_int_at_least(0), default=0, help="random seed")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(func=cmd_dataset)

    sp = sub.add_parser("bench", help="time the stages (on INPUT, or a synthetic room)", formatter_class=fmt)
    sp.add_argument("input", nargs="?", help="a recording to time (default: a synthetic room)")
    sp.add_argument("--frames", type=pos, default=5, help="frames per repeat")
    sp.add_argument("--repeat", type=pos, default=5, help="repeats (the medians are over them)")
    sp.add_argument("--loader", help="force a loader, by name (default: guessed from the path)")
    sp.add_argument("--csv", metavar="FILE", help="also write the rows to FILE (default: none)")
    config_args(sp)
    sp.set_defaults(func=cmd_bench)

    sp = sub.add_parser("sweep", help="parameter sweep over config values x recordings", formatter_class=fmt)
    sp.add_argument("sequences", nargs="+", help="recording folders, each with a gt.json")
    sp.add_argument("--grid", action="append", metavar="KEY=V1,V2,...",
                    help="a grid axis (repeatable): every combination runs")
    sp.add_argument("--random", action="append", metavar="KEY=LO:HI",
                    help="a random-search range (repeatable), sampled --samples times")
    sp.add_argument("--samples", type=pos, default=10, help="points of a --random search")
    sp.add_argument("--seed", type=_int_at_least(0), default=0, help="seed of a --random search")
    sp.add_argument("--workers", type=_int_at_least(0),
                    help="local processes, 0 = in this process (default: one per core)")
    sp.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="run on this Dask cluster (default: local processes)")
    sp.add_argument("--out", default="sweep.csv", metavar="FILE", help="the result table, .csv or .parquet")
    sp.add_argument("--plot", metavar="FILE", help="also plot F1 against each parameter, PNG/SVG (default: none)")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument("--no-auto", action="store_true",
                    help="start from the library defaults, not from the settings chosen from each sequence's data")
    config_args(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("config", help="print the resolved config", formatter_class=fmt)
    sp.add_argument("--dump", action="store_true", help="print it (what this command always does)")
    sp.add_argument("--format", choices=("yaml", "json"), default="yaml", help="output format")
    sp.add_argument("--out", metavar="FILE", help="write it to FILE (default: standard output)")
    config_args(sp)
    sp.set_defaults(func=cmd_config)

    sp = sub.add_parser("info", help="show the loader and frames of an input (or list the loaders)",
                        formatter_class=fmt)
    sp.add_argument("input", nargs="?", help="a recording (default: list the loaders)")
    loader_args(sp)
    sp.set_defaults(func=cmd_info)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    try:
        from . import __version__  # imports the extension
    except ImportError as e:
        print(f"bevstruct: error: cannot import the C++ extension bevstruct._core ({e})", file=sys.stderr)
        return EXIT_UNAVAILABLE
    parser = build_parser(__version__)
    args = parser.parse_args(argv)  # a bad argument exits 2 with argparse's message
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    try:
        return args.func(args)
    except CliError as e:
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return e.code
    except MissingDependency as e:  # an optional package (an extra) is not installed
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError) as e:
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except (ValueError, TypeError, LookupError, RuntimeError) as e:
        # every input check raises one of these (bevstruct::Error -> ValueError,
        # bevstruct::IoError -> RuntimeError, DatasetError, ConfigError, json errors)
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as e:  # writing the results
        print(f"bevstruct {args.command}: error: {e}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print(f"bevstruct {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
