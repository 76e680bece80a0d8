"""The ``bed2d`` command line. Every subcommand takes --config FILE.toml and --set section.field=value.

Bad input exits with status 2 and one line on stderr; a failed simulation with status 1.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

from .analysis import AnalysisOptions
from .execution.sweep import CHECK_SET, SweepSpec
from .output.console import format_bed, format_gif, format_run, headline, sweep_report
from .record.frames import DEFAULT_FRAME_INTERVAL, DEFAULT_PLAYBACK
from .spec import Config, ConfigError
from .spec_toml import load_config

EXIT_FAILED_RUN = 1
EXIT_BAD_INPUT = 2
DEFAULT_BOOTSTRAP = AnalysisOptions.n_bootstrap


class UsageError(Exception):
    """Bad command-line input that argparse cannot see (paths, combinations)."""


def _configuration(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    """The options that make the configuration: every command that takes one has these."""
    parser.add_argument("--config", metavar="FILE.toml", help="configuration file (see `bed2d config`)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="override one configuration field, e.g. --set projectile.diameter=0.02 (repeatable)")
    if seed:
        parser.add_argument("--seed", type=int, help="bed realization (sets bed.seed)")


def _common(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    """The configuration, and the options of every command that settles beds and drops."""
    _configuration(parser, seed)
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--cache-dir", type=Path, help="bed cache folder (default: $BED2D_CACHE_DIR or ~/.cache/bed2d)")
    parser.add_argument("--no-cache", action="store_true", help="always settle a new bed; do not store it")
    parser.add_argument("--force", action="store_true", help="run even a bed larger than the size limits")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bed2d", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("config", help="print the complete configuration as TOML (copy it and edit)")
    _configuration(p)
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("bed", help="prepare (or load from the cache) a settled bed and print its statistics")
    _common(p)
    p.set_defaults(func=cmd_bed)

    p = sub.add_parser("drop", help="drop the projectile once; write trajectory.csv and run.json")
    _common(p)
    p.add_argument("--height", type=float, help="free-fall height h [m] (sets drop.height)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--gif", type=Path, metavar="FILE.gif", help="also write an animated GIF of the impact")
    _gif_options(p)
    p.set_defaults(func=cmd_drop)

    p = sub.add_parser("intrude", help="drive the projectile down at a constant speed to a depth; write the "
                       "force it feels in trajectory.csv and run.json")
    _common(p)
    p.add_argument("--speed", type=float, required=True, help="its speed [m/s] (sets drop.drive_speed)")
    p.add_argument("--depth", type=float, required=True, help="the depth it stops at [m] (sets drop.drive_depth)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--gif", type=Path, metavar="FILE.gif", help="also write an animated GIF of the intrusion")
    _gif_options(p)
    p.set_defaults(func=cmd_drop)

    p = sub.add_parser("animate", help="drop once and write an animated GIF with force chains")
    _common(p)
    p.add_argument("--height", type=float, help="free-fall height h [m] (sets drop.height)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.gif", help="the GIF to write")
    _gif_options(p)
    p.set_defaults(func=cmd_animate)

    p = sub.add_parser("analyze", help="force-law analysis of recorded runs in DIR (no simulation)")
    p.add_argument("dir", type=Path, metavar="DIR", help="folder holding runs (any depth of */run.json)")
    p.add_argument("--out", type=Path, metavar="OUT", help="where to write the analysis (default: DIR)")
    _analysis_options(p)
    p.set_defaults(func=cmd_analyze)

    p = _series_parser(sub, "reproduce", "the main job: beds, drops over a range of heights, analysis, figures",
                       "out/reproduce", "output folder")
    p.add_argument("--no-gif", action="store_true", help="skip the animated GIF of a mid-range impact")
    p.set_defaults(func=cmd_reproduce)

    p = _series_parser(sub, "check", "run the physics trend checks on a configuration; exit 1 if one fails",
                       "out/check", "where the drops and check.json go; reruns reuse its drops",
                       defaults=CHECK_SET)
    p.add_argument("--scaling", action="store_true",
                   help="also check (g), that a denser projectile goes deeper: the same drops by a projectile "
                        "half as dense, kept in DIR-lighter (about 70 %% more time)")
    p.add_argument("--packing", action="store_true",
                   help="also check (h), that a denser bed stops the projectile shallower: the same seeds' beds "
                        "poured frictionless, the same heights, kept in DIR-denser")
    p.add_argument("--shapes", action="store_true",
                   help="also check (i), that a sharper nose goes deeper: a 30-degree nose of the disk's width and "
                        "mass on the same beds from the 2 highest heights, kept in DIR-nose (about a third more time)")
    p.add_argument("--intrusion", action="store_true",
                   help="also check (j), that the force at constant speed grows with speed: the disk driven at 0.4, "
                        "1.6 and 7 sqrt(g D_b) into the same beds to 1.5 D_b, kept in DIR-driven (minutes)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("sweep", help="the drops of a [sweep] table (heights x seeds x any field), resumable")
    _common(p, seed=False)
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder (runs/, runs.csv, groups.csv)")
    _execution(p)
    p.add_argument("--no-groups", action="store_true", help="skip the force-law fit per group (groups.csv)")
    _analysis_options(p)
    p.set_defaults(func=cmd_sweep)
    return parser


def _gif_options(p) -> None:
    p.add_argument("--color", choices=("size", "speed"), default="size", help="colour grains by size or speed")
    p.add_argument("--no-force-chains", action="store_true", help="do not draw contact forces")
    p.add_argument("--whole-bed", action="store_true", help="show the whole bed, not the region of the impact")
    p.add_argument("--frame-interval", type=float, default=DEFAULT_FRAME_INTERVAL,
                   help=f"simulated time between frames [s] (default: {DEFAULT_FRAME_INTERVAL})")
    p.add_argument("--playback", type=float, default=DEFAULT_PLAYBACK,
                   help=f"seconds the penetration takes to play (default: {DEFAULT_PLAYBACK})")


def _gif_args(args, cfg):
    from .output.animation import AnimationOptions
    if not (cfg.solver.dt <= args.frame_interval <= 0.05):
        raise UsageError(f"--frame-interval {args.frame_interval}: must be between solver.dt and 0.05 s")
    if not (0.5 <= args.playback <= 60):
        raise UsageError(f"--playback {args.playback}: must be between 0.5 and 60 s")
    return AnimationOptions(color_by=args.color, force_chains=not args.no_force_chains,
                            whole_bed=args.whole_bed, playback=args.playback)


def check_gif_path(path: Path) -> Path:
    if path.suffix.lower() != ".gif":
        raise UsageError(f"{path}: the animation file must end in .gif")
    if path.is_dir():
        raise UsageError(f"{path}: is a folder")
    if not path.parent.exists():
        path.parent.mkdir(parents=True)
    return path


def cmd_animate(args) -> int:
    cfg = config_from_args(args)
    path = check_gif_path(args.out)
    options = _gif_args(args, cfg)
    from .execution.pipelines import animate_drop
    bed, _, cfg = _bed(args, cfg)
    run, info = animate_drop(bed, cfg, path, args.frame_interval, options, progress=_progress(args))
    print(format_run(run))
    print(format_gif(path, info))
    return 0 if run.ok or run.status == "time_limit" else EXIT_FAILED_RUN


def _analysis_options(p) -> None:
    p.add_argument("--acceleration", choices=("kinematic", "contact"), default="kinematic",
                   help="acceleration from dv/dt (kinematic) or from the summed contact impulses (contact)")
    p.add_argument("--bootstrap", type=int, default=DEFAULT_BOOTSTRAP,
                   help=f"bootstrap resamples for the intervals (default: {DEFAULT_BOOTSTRAP})")
    p.add_argument("--depths", type=float, nargs="+", metavar="Z/D_b",
                   help="fixed depths of the fits in projectile diameters (default: 0.5 0.75 1 1.25)")


def _options(args) -> AnalysisOptions:
    if args.bootstrap < 10:
        raise UsageError(f"--bootstrap {args.bootstrap}: must be at least 10")
    depths = {}
    if args.depths is not None:
        if len(args.depths) < 2 or any(not (0 <= d <= 10) for d in args.depths):
            raise UsageError(f"--depths {args.depths}: need at least 2 values in [0, 10] (units of D_b)")
        depths = {"depths_in_diameters": tuple(args.depths)}
    return AnalysisOptions(acceleration=args.acceleration, n_bootstrap=args.bootstrap, **depths)


def _print_paths(paths: dict) -> None:
    for name, path in paths.items():
        print(f"  {name:<14} {path}")


def cmd_analyze(args) -> int:
    from .analysis import AnalysisError
    from .execution.pipelines import analyze_runs
    from .record import load_runs
    if not args.dir.is_dir():
        raise UsageError(f"DIR {args.dir}: not a folder")
    out = check_out_dir(args.out or args.dir)
    options = _options(args)
    try:
        runs = load_runs(args.dir)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    try:
        res, paths = analyze_runs(runs, out, options)
    except AnalysisError as exc:
        raise UsageError(f"DIR {args.dir}: {exc} ({sum(r.ok for r in runs)} of {len(runs)} runs at rest)") from None
    print(headline(res))
    _print_paths(paths)
    return 0


def _series_parser(sub, name: str, help: str, out_default: str, out_help: str, defaults: SweepSpec = SweepSpec()):
    """A command that drops at impact speeds 0..max_speed on a few beds, then analyses them."""
    p = sub.add_parser(name, help=help)
    _common(p, seed=False)
    p.add_argument("--out", type=Path, default=Path(out_default), metavar="DIR",
                   help=f"{out_help} (default: {out_default})")
    p.add_argument("--seeds", type=int, nargs="+", default=list(defaults.seeds),
                   help=f"bed realizations (default: {' '.join(map(str, defaults.seeds))})")
    p.add_argument("--heights", type=int, default=defaults.speeds,
                   help=f"number of drop heights (default: {defaults.speeds})")
    p.add_argument("--max-speed", type=float, default=defaults.max_speed,
                   help=f"largest impact speed in units of sqrt(g D_b) (default: {defaults.max_speed:g})")
    _execution(p)
    _analysis_options(p)
    return p


def _execution(p) -> None:
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://host:8786 (needs bed2d[dask]; see README)")


def _series_spec(args) -> SweepSpec:
    if args.heights < 3:
        raise UsageError(f"--heights {args.heights}: must be at least 3")
    if any(s < 0 for s in args.seeds):
        raise UsageError(f"--seeds {args.seeds}: must be integers >= 0")
    if not (0 < args.max_speed <= 12):
        raise UsageError(f"--max-speed {args.max_speed}: must be in (0, 12] (units of sqrt(g D_b))")
    return SweepSpec(seeds=tuple(args.seeds), speeds=args.heights, max_speed=args.max_speed)


def _check_execution(args, configs) -> None:
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.workers is not None and args.scheduler:
        raise UsageError("--workers and --scheduler: give one (a Dask cluster has its own workers)")
    for cfg in {(c.bed, c.solver): c for c in configs}.values():
        check_engines(cfg)
        check_bed_size(cfg, args.force)


def cmd_reproduce(args) -> int:
    import time
    from .analysis import AnalysisError
    from .execution.pipelines import reproduce
    cfg = config_from_args(args)
    out = check_out_dir(args.out)
    spec = _series_spec(args)
    options = _options(args)
    _check_execution(args, spec.configs(cfg))
    start = time.perf_counter()
    try:
        sweep, res, paths = _run(reproduce, cfg, out, spec, options=options, gif=not args.no_gif,
                                 progress=_progress(args), **_run_options(args))
    except AnalysisError as exc:
        print(f"bed2d: error: the drops in {out} cannot carry the analysis: {exc}", file=sys.stderr)
        return EXIT_FAILED_RUN
    print(sweep_report(sweep, time.perf_counter() - start))
    print(headline(res))
    _print_paths(paths)
    return EXIT_FAILED_RUN if sweep.failed else 0


def _run_options(args) -> dict:
    """Where the drops run and where their beds come from, as the pipelines take them."""
    return {"workers": args.workers, "scheduler": args.scheduler, "cache_dir": args.cache_dir,
            "use_cache": not args.no_cache}


def _run(fn, *args, **kwargs):
    """A sweep's own errors (no scheduler, a dead worker) as one line, not a traceback."""
    from .execution.executors import BackendError
    try:
        return fn(*args, **kwargs)
    except BackendError as exc:
        raise UsageError(str(exc)) from None


def cmd_sweep(args) -> int:
    import time
    from .execution.pipelines import sweep_groups
    from .execution.sweep import load_sweep, run_sweep
    if args.config is None:
        raise UsageError("--config FILE.toml: required; its [sweep] table says what to vary (see README)")
    cfg, spec = load_sweep(args.config, args.overrides)
    out = check_out_dir(args.out)
    options = _options(args)
    _check_execution(args, spec.configs(cfg))
    start = time.perf_counter()
    sweep = _run(run_sweep, cfg, spec, out, progress=_progress(args), **_run_options(args))
    print(sweep_report(sweep, time.perf_counter() - start))
    print(f"  runs.csv       {out / 'runs.csv'}")
    if not args.no_groups:
        print(f"  groups.csv     {sweep_groups(spec, sweep, out, options)}")
    for key, reason in sweep.failed:
        print(f"  failed {key}: {reason}")
    return EXIT_FAILED_RUN if sweep.failed else 0


def cmd_check(args) -> int:
    from .analysis.trends import format_table
    from .execution.pipelines import ARMS, check
    cfg = config_from_args(args)
    out = check_out_dir(args.out)
    spec = _series_spec(args)
    options = _options(args)
    _check_execution(args, spec.configs(cfg))
    arms = tuple(name for name in ARMS if getattr(args, name))
    for name in arms:  # a configuration an arm cannot make (no denser pour, no disk) is refused before any drop
        if ARMS[name].config:
            ARMS[name].config(cfg)
    _, trends, res = _run(check, cfg, out, spec, options, arms, progress=_progress(args), **_run_options(args))
    print(format_table(trends))
    if res is not None and res.closure:
        from .output.report import closure_headline
        print(f"reported: {closure_headline(res)} ({out / 'summary.md'})")
    return 0 if all(t.passed for t in trends) else EXIT_FAILED_RUN


def config_from_args(args) -> Config:
    overrides = list(args.overrides)
    if getattr(args, "seed", None) is not None:
        overrides.append(f"bed.seed={args.seed}")
    if getattr(args, "height", None) is not None:
        overrides.append(f"drop.height={args.height!r}")
    if args.command == "intrude":
        overrides += ["drop.drive='constant_speed'", f"drop.drive_speed={args.speed!r}",
                      f"drop.drive_depth={args.depth!r}"]
    return load_config(args.config, overrides)


def check_out_dir(path: Path) -> Path:
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path}: exists and is not a folder")
    return path


def _progress(args):
    from .progress import Progress
    return Progress(quiet=args.quiet)


# Rough costs measured on the default bed (2,385 grains: 4.8 ms per step, spatial hash, 15 iterations).
SECONDS_PER_GRAIN_STEP = 2.0e-6
BYTES_PER_GRAIN = 4096
MAX_SETTLE_ESTIMATE_S = 900.0
MAX_MEMORY_ESTIMATE = 4 * 2**30


def check_bed_size(cfg: Config, force: bool) -> None:
    """Refuse, unless forced, a bed whose settling or memory would clearly exceed the limits."""
    from .sim.geometry import expected_grains
    n = expected_grains(cfg.bed)
    settle_s = n * SECONDS_PER_GRAIN_STEP * cfg.solver.settle_iterations / 15 * (0.3 / cfg.solver.dt)
    memory = n * BYTES_PER_GRAIN
    if settle_s > MAX_SETTLE_ESTIMATE_S or memory > MAX_MEMORY_ESTIMATE:
        msg = (f"bed: about {n} grains, settling would take about {settle_s / 60:.0f} min and "
               f"{memory / 2**30:.1f} GiB (limits {MAX_SETTLE_ESTIMATE_S / 60:.0f} min, "
               f"{MAX_MEMORY_ESTIMATE / 2**30:.0f} GiB)")
        if not force:
            raise UsageError(msg + "; use --force to run it anyway")
        warnings.warn(msg)


def check_engines(cfg: Config) -> None:
    """One line, before anything runs, when an engine the configuration needs is not installed."""
    import importlib.util
    if "box2d" in cfg.solver.engines and importlib.util.find_spec("pyb2d3") is None:
        raise UsageError("solver.engine = 'box2d': pyb2d3 is not installed (pip install 'bed2d[box2d]')")


def _bed(args, cfg: Config):
    """The bed of cfg, where it came from, and cfg with a packing target resolved (the pour that reaches it)."""
    from .sim.cache import get_bed
    from .sim.packing import resolve_packing
    check_engines(cfg)
    check_bed_size(cfg, args.force)
    cfg = resolve_packing(cfg, args.cache_dir, _progress(args))
    bed, source = get_bed(cfg.bed, cfg.solver, cache_dir=args.cache_dir, use_cache=not args.no_cache,
                          progress=_progress(args))
    return bed, source, cfg


def cmd_config(args) -> int:
    sys.stdout.write(config_from_args(args).to_toml())
    return 0


def cmd_bed(args) -> int:
    cfg = config_from_args(args)
    bed, source, cfg = _bed(args, cfg)
    from .sim.bed import packing_under
    from .sim.drop import impact_setup
    packing = packing_under(bed, impact_setup(bed, cfg)[0], cfg.projectile.diameter)
    print(format_bed({**bed.stats, **packing}, source, cfg))
    return 0


def cmd_drop(args) -> int:
    cfg = config_from_args(args)
    out = check_out_dir(args.out)
    bed, _, cfg = _bed(args, cfg)
    if args.gif:
        from .execution.pipelines import animate_drop
        options = _gif_args(args, cfg)
        run, info = animate_drop(bed, cfg, check_gif_path(args.gif), args.frame_interval, options,
                                 progress=_progress(args))
    else:
        from .sim.drop import drop
        run = drop(bed, cfg, progress=_progress(args))
    run.save(out)
    print(format_run(run))
    if args.gif:
        print(format_gif(args.gif, info))
    print(f"wrote {out / 'trajectory.csv'} and {out / 'run.json'}")
    return 0 if run.ok or run.status == "time_limit" else EXIT_FAILED_RUN


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.formatwarning = lambda msg, cat, *a, **k: f"bed2d: warning: {msg}\n"
    try:
        return args.func(args)
    except (ConfigError, UsageError) as exc:
        print(f"bed2d: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("bed2d: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a reader that closed early (| head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
