"""The pipelines behind the command line, each one function: stages joined, nothing parsed, nothing drawn here.

``reproduce``: beds -> drops (a sweep) -> analysis -> figures -> reports -> an impact GIF.
``analyze_runs``: the same from recorded runs (no simulation).
``check``: drops over impact speeds -> analysis -> the trend checks -> check.json.
``sweep_groups``: one analysis per combination of a sweep's axes -> groups.csv.
``animate_drop``: one drop with frames recorded -> the GIF.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, NamedTuple

from ..analysis import AnalysisError, AnalysisOptions, ForceLawResult, analyze
from ..analysis.trends import (DENSE_POUR_FRICTION, DENSITY_SCALING_FACTOR, INTRUSION_SPEEDS, INTRUSION_TREND,
                               INTRUSION_WINDOW, NOSE_HALF_ANGLE, NOSE_TREND, SHAPE_HEIGHTS, Trend, check_trends,
                               denser_bed_stops_shallower, depth_grows_with_density, force_grows_with_speed,
                               sharper_nose_goes_deeper)
from ..record import Run, atomic_write, nan_to_none
from ..spec import Config, ConfigError
from .sweep import SweepResult, SweepSpec, group_key, run_sweep


def analyze_runs(runs: list[Run], out: str | Path,
                 options: AnalysisOptions | None = None) -> tuple[ForceLawResult, dict[str, Path]]:
    """Analysis, figures, forcelaw.json and summary.md in ``out``; returns the result and the output paths.

    Raises AnalysisError when the runs at rest cannot carry the analysis.
    """
    from ..output.figures import all_figures
    from ..output.report import bed_summary, excluded_runs, write_reports
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    usable = [r for r in runs if r.ok]
    res = analyze(usable, options, bed=bed_summary(usable), close=True)
    paths = write_reports(res, out, excluded_runs(runs))
    for p in all_figures(res, out):
        paths[p.name] = p
    return res, paths


def reproduce(base: Config, out: str | Path, spec: SweepSpec | None = None, workers: int | None = None,
              scheduler: str | None = None, cache_dir=None, progress=None, options: AnalysisOptions | None = None,
              gif: bool = True, use_cache: bool = True) -> tuple[SweepResult, ForceLawResult, dict[str, Path]]:
    """Beds, drops over impact speeds (``spec``: 2 seeds x 8 speeds by default), analysis, figures,
    reports and a GIF of a mid-range impact in ``out``.

    use_cache=False settles every bed afresh and stores none, the GIF's included.
    """
    spec = spec or SweepSpec(seeds=(1, 2), speeds=8)
    sweep = run_sweep(base, spec, out, workers=workers, scheduler=scheduler, cache_dir=cache_dir, progress=progress,
                      use_cache=use_cache)
    res, paths = analyze_runs(sweep.runs, out, options)
    paths["runs.csv"] = Path(out) / "runs.csv"
    if gif:
        mid = spec.configs(base)[(len(spec.heights) or spec.speeds) // 2]  # the first bed's middle height
        paths["impact.gif"] = impact_gif(mid, Path(out) / "impact.gif", cache_dir, progress, use_cache)
    return sweep, res, paths


def check(base: Config, out: str | Path, spec: SweepSpec, options: AnalysisOptions | None = None,
          arms: tuple[str, ...] = (), **run_options) -> tuple[SweepResult, list[Trend], ForceLawResult | None]:
    """The drops of ``spec`` on ``base`` (reused where ``out`` has them), their analysis and the trend checks.

    check.json in ``out`` holds the table; forcelaw.json and summary.md the analysis, closed laws
    included. When the analysis is impossible the list holds one failed "analysis" trend that says
    why, and the result is None. ``arms``, names of :data:`ARMS`, each one more check on the same beds
    with its drops kept beside ``out`` (apart, so that no analysis of ``out`` mixes two projectiles):
    "scaling", (g) by a lighter projectile, in ``beside(out, "lighter")``; "packing", (h) on the same
    seeds' beds poured denser, in ``beside(out, "denser")``; "shapes", (i) by a nose from the highest
    heights, in ``beside(out, "nose")``; "intrusion", (j) the disk driven at constant speeds, in
    ``beside(out, "driven")``. run_options: those of :func:`bed2d.execution.sweep.run_drops`.
    """
    from ..output.report import bed_summary, excluded_runs, write_reports
    sweep = run_sweep(base, spec, out, **run_options)
    n_runs = sweep.computed + sweep.reused
    usable = [r for r in sweep.runs if r.ok]
    res = None
    try:
        res = analyze(usable, options, bed=bed_summary(usable), close=True)
        trends = check_trends(res, n_runs=n_runs, failed=len(sweep.failed))
        write_reports(res, out, excluded_runs(sweep.runs))
    except AnalysisError as exc:
        trends = [Trend("analysis", "the force-law analysis is possible on these drops", False, str(exc),
                        "at least 3 drops at rest reaching 2 fixed depths")]
    for name in arms:
        trends.append(ARMS[name].trend(base, usable, spec, beside(out, ARMS[name].folder), **run_options))
    with atomic_write(Path(out) / "check.json") as fh:
        json.dump(nan_to_none([t.__dict__ for t in trends]), fh, indent=2)
    return sweep, trends, res


def beside(out: str | Path, arm: str) -> Path:
    """Where ``check`` keeps an arm's drops (the lighter projectile's, the denser beds'): beside ``out``."""
    out = Path(out)
    return out.with_name(f"{out.name}-{arm}")


def failed_arm(sweep: SweepResult, label: str, name: str, whose: str, out: Path) -> Trend | None:
    """The failed row of a check whose arm ``sweep`` (``whose`` drops, kept in ``out``) has a drop not at
    rest, or None when every one is."""
    bad = len(sweep.failed) + sum(not r.ok for r in sweep.runs)
    return Trend(label, name, False, f"{bad} of {whose} drops failed (in {out})", "every drop at rest") if bad else None


def density_trend(base: Config, runs: list[Run], spec: SweepSpec, out: Path, **run_options) -> Trend:
    """Check (g): ``runs`` against the same drops by a projectile DENSITY_SCALING_FACTOR times as dense."""
    light = base.replace(projectile={"density": base.projectile.density * DENSITY_SCALING_FACTOR})
    sweep = run_sweep(light, spec, out, **run_options)
    if failed := failed_arm(sweep, "(g)", "a denser projectile goes deeper", "the lighter projectile's", out):
        return failed
    drops = [[(r.config.bed.seed, r.config.drop.height, r.summary.final_depth) for r in rs]
             for rs in (runs, sweep.runs)]
    return depth_grows_with_density(*drops, 1 / DENSITY_SCALING_FACTOR)


def denser_config(base: Config) -> Config:
    """``base`` on beds poured at DENSE_POUR_FRICTION (a packing target's search is left out)."""
    if base.bed.friction == DENSE_POUR_FRICTION:
        raise ConfigError(f"bed.friction = {base.bed.friction:g}: check --packing pours denser beds at friction "
                          f"{DENSE_POUR_FRICTION:g}, which these grains have already")
    return base.replace(bed={"pour_friction": DENSE_POUR_FRICTION, "pour_drag": 0.0, "packing_fraction": "none"})


def packing_trend(base: Config, runs: list[Run], spec: SweepSpec, out: Path, **run_options) -> Trend:
    """Check (h): ``runs`` against the same seeds and heights on beds poured at DENSE_POUR_FRICTION."""
    sweep = run_sweep(denser_config(base), spec, out, **run_options)
    if failed := failed_arm(sweep, "(h)", "a denser bed stops the projectile shallower", "the denser beds'", out):
        return failed
    drops = [[(r.config.bed.seed, r.config.drop.height, r.summary.final_depth, r.bed_stats["packing_fraction"])
              for r in rs] for rs in (runs, sweep.runs)]
    return denser_bed_stops_shallower(*drops)


def nose_config(base: Config) -> Config:
    """``base``'s disk as a nose of NOSE_HALF_ANGLE degrees of the same width and mass, rotation fixed."""
    if base.projectile.shape != "disk":
        raise ConfigError(f"projectile.shape = {base.projectile.shape!r}: check --shapes compares a nose with "
                          "the disk, so it must be 'disk'")
    return base.replace(projectile={"shape": "nose", "half_angle": NOSE_HALF_ANGLE, "rotation": "fixed",
                                    "mass": "disk"})


def shape_trend(base: Config, runs: list[Run], spec: SweepSpec, out: Path, **run_options) -> Trend:
    """Check (i): ``runs`` against a nose's drops on the same seeds from their SHAPE_HEIGHTS highest heights."""
    heights = sorted({r.config.drop.height for r in runs})[-SHAPE_HEIGHTS:]
    if not heights:   # an empty list of heights would be a sweep over the default speeds
        return Trend("(i)", NOSE_TREND, False, "no drop of the disk at rest to compare with", "every drop at rest")
    sweep = run_sweep(nose_config(base), SweepSpec(seeds=spec.seeds, heights=tuple(heights)), out, **run_options)
    if failed := failed_arm(sweep, "(i)", NOSE_TREND, "the nose's", out):
        return failed
    drops = [[(r.config.bed.seed, r.config.drop.height, r.summary.final_depth) for r in rs]
             for rs in (runs, sweep.runs)]
    return sharper_nose_goes_deeper(*drops)


def sweep_groups(spec: SweepSpec, sweep: SweepResult, out: str | Path,
                 options: AnalysisOptions | None = None) -> Path:
    """groups.csv in ``out``: d1 and k/m (68 % intervals) for each combination of the sweep's axes."""
    from ..output.report import write_groups
    groups: dict[tuple, list[Run]] = {}
    for run in sweep.runs:
        groups.setdefault(group_key(run.config, spec), []).append(run)
    rows = []
    for key, runs in groups.items():
        ok = [r for r in runs if r.ok]
        try:
            res = analyze(ok, options)
        except AnalysisError as exc:
            res = exc
        rows.append((key, len(runs), len(ok), res))
    return write_groups(Path(out) / "groups.csv", list(spec.axes), rows)


def animate_drop(bed, cfg: Config, path: str | Path, interval: float | None = None, options=None, progress=None):
    """Drop with frames recorded every ``interval`` seconds and render them; returns (run, gif info)."""
    from ..output.animation import DEFAULT_FRAME_INTERVAL, render_gif
    from ..sim.drop import record_frames
    run, frames = record_frames(bed, cfg, interval or DEFAULT_FRAME_INTERVAL, progress=progress)
    s = run.summary
    return run, render_gif(frames, path, s.stop_time, s.final_depth, options)


def impact_gif(cfg: Config, path: Path, cache_dir=None, progress=None, use_cache: bool = True) -> Path:
    """An animated GIF of the drop ``cfg`` (its bed from the cache unless use_cache is False)."""
    from ..sim.cache import get_bed
    from ..sim.packing import resolve_packing
    cfg = resolve_packing(cfg, cache_dir, progress)
    bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir, use_cache=use_cache, progress=progress)
    animate_drop(bed, cfg, path, progress=progress)
    return path


def driven_config(base: Config) -> Config:
    """``base``'s disk driven at constant speed to INTRUSION_WINDOW[1] D_b (at the first of INTRUSION_SPEEDS)."""
    if base.solver.engine != "pymunk" or base.projectile.shape != "disk":
        raise ConfigError(f"solver.engine = {base.solver.engine!r}, projectile.shape = {base.projectile.shape!r}: "
                          "check --intrusion drives a disk on pymunk (which reports its contact forces)")
    d_b = base.projectile.diameter
    return base.replace(drop={"drive": "constant_speed", "drive_speed": round(INTRUSION_SPEEDS[0] * _vc(base), 9),
                              "drive_depth": round(INTRUSION_WINDOW[1] * d_b, 9)})


def _vc(cfg: Config) -> float:
    return (cfg.bed.gravity * cfg.projectile.diameter) ** 0.5


def intrusion_trend(base: Config, runs: list[Run], spec: SweepSpec, out: Path, **run_options) -> Trend:
    """Check (j): the disk driven at each of INTRUSION_SPEEDS into the same beds as ``runs``."""
    from ..analysis.intrusion import intrusion_records, mean_force
    speeds = tuple(round(v * _vc(base), 9) for v in INTRUSION_SPEEDS)
    sweep = run_sweep(driven_config(base), SweepSpec(seeds=spec.seeds, axes={"drop.drive_speed": speeds}), out,
                      **run_options)
    if failed := failed_arm(sweep, "(j)", INTRUSION_TREND, "the driven disk's", out):
        return failed
    d_b = base.projectile.diameter
    forces = [(r.seed, r.speed, mean_force(r, INTRUSION_WINDOW[0] * d_b, INTRUSION_WINDOW[1] * d_b))
              for r in intrusion_records(sweep.runs)]
    return force_grows_with_speed(forces, _vc(base))


class Arm(NamedTuple):
    trend: Callable[..., Trend]              # (base, runs, spec, out, **run_options) -> the arm's row
    folder: str                              # the suffix of its drops' folder beside ``out``
    config: Callable[[Config], Config] | None  # the arm's configuration; raises ConfigError where it cannot be made


ARMS = {"scaling": Arm(density_trend, "lighter", None), "packing": Arm(packing_trend, "denser", denser_config),
        "shapes": Arm(shape_trend, "nose", nose_config), "intrusion": Arm(intrusion_trend, "driven", driven_config)}
"""``check``'s optional checks: the name (a ``bed2d check --NAME`` flag) -> its :class:`Arm`."""
