"""The ``bed2d`` command line. Every subcommand takes --config FILE.toml and --set section.field=value.

Bad input exits with status 2 and one line on stderr; a failed simulation with status 1.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

from .spec import G, Config, ConfigError, load_config

EXIT_FAILED_RUN = 1
EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad command-line input that argparse cannot see (paths, combinations)."""


def _common(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    parser.add_argument("--config", metavar="FILE.toml", help="configuration file (see `bed2d config`)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="override one configuration field, e.g. --set projectile.diameter=0.02 (repeatable)")
    if seed:
        parser.add_argument("--seed", type=int, help="bed realization (sets bed.seed)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--cache-dir", type=Path, help="bed cache folder (default: $BED2D_CACHE_DIR or ~/.cache/bed2d)")
    parser.add_argument("--no-cache", action="store_true", help="always settle a new bed; do not store it")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bed2d", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("config", help="print the complete configuration as TOML (copy it and edit)")
    _common(p)
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("bed", help="prepare (or load from the cache) a settled bed and print its statistics")
    _common(p)
    p.set_defaults(func=cmd_bed)

    p = sub.add_parser("drop", help="drop the projectile once; write trajectory.csv and run.json")
    _common(p)
    p.add_argument("--height", type=float, help="free-fall height h [m] (sets drop.height)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_drop)
    return parser


def config_from_args(args) -> Config:
    overrides = list(args.overrides)
    if getattr(args, "seed", None) is not None:
        overrides.append(f"bed.seed={args.seed}")
    if getattr(args, "height", None) is not None:
        overrides.append(f"drop.height={args.height!r}")
    return load_config(args.config, overrides)


def check_out_dir(path: Path) -> Path:
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path}: exists and is not a folder")
    return path


def _progress(args):
    from .progress import Progress
    return Progress(quiet=args.quiet)


def _bed(args, cfg: Config):
    from .cache import get_bed
    return get_bed(cfg.bed, cfg.solver, cache_dir=args.cache_dir, use_cache=not args.no_cache,
                   progress=_progress(args))


def cmd_config(args) -> int:
    sys.stdout.write(config_from_args(args).to_toml())
    return 0


def cmd_bed(args) -> int:
    cfg = config_from_args(args)
    bed, source = _bed(args, cfg)
    print(format_bed(bed.stats, source, cfg))
    return 0


def format_bed(stats: dict, source: str, cfg: Config) -> str:
    d = cfg.bed.grain_diameter
    lines = [f"bed ({source}):",
             f"  grains             {stats['n_grains']}",
             f"  area fraction      {stats['area_fraction']:.4f}  (bulk, away from walls and surface)",
             f"  surface height     {stats['surface_height']:.5f} m  ({stats['surface_height'] / d:.1f} grain diameters)",
             f"  surface roughness  {stats['surface_roughness']:.2e} m  ({stats['surface_roughness'] / d:.2f} grain diameters, std)",
             f"  settling           {stats['settle_time']:.3f} s simulated, {stats['settle_wall_time']:.1f} s wall"
             + ("" if stats["settled"] else "  (NOT settled: max_settle_time ran out)")]
    if "load_wall_time" in stats:
        lines.append(f"  loaded from cache  in {stats['load_wall_time']:.3f} s wall")
    return "\n".join(lines)


def format_run(run) -> str:
    s = run.summary
    dims = s.dimensionless()
    d = run.config.projectile.diameter
    return "\n".join([
        f"drop h = {run.config.drop.height:g} m: {run.status}",
        f"  impact speed      {s.impact_speed:.4f} m/s   (v0/sqrt(g D_b) = {dims['impact_speed/V_c']:.3f})",
        f"  final depth       {s.final_depth:.5f} m    (d/D_b = {dims['final_depth/D_b']:.3f})",
        f"  stop time         {s.stop_time:.4f} s     (t_stop/sqrt(D_b/g) = {dims['stop_time/T_c']:.3f})",
        f"  accel. jump       {s.accel_jump:.3f} m/s^2  ({dims['accel_jump/g']:.3f} g)",
        f"  peak deceleration {s.peak_decel:.2f} m/s^2  ({dims['peak_decel/g']:.2f} g)",
        f"  D_b = {d:g} m, T_c = {math.sqrt(d / G) * 1e3:.1f} ms; {run.steps} steps in {run.wall_time:.1f} s wall",
    ])


def cmd_drop(args) -> int:
    cfg = config_from_args(args)
    out = check_out_dir(args.out)
    from .drop import drop
    bed, _ = _bed(args, cfg)
    run = drop(bed, cfg, progress=_progress(args))
    run.save(out)
    print(format_run(run))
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


if __name__ == "__main__":
    sys.exit(main())
