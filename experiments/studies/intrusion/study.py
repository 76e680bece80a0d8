"""The driven-intrusion study's settings, sweep and fits: F(z, v) on a grid of beds x speeds x depth bins."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bed2d import Config
from bed2d.analysis.intrusion import ForceMap, drag_coefficients, force_map, intrusion_records, quasi_static_slope
from bed2d.execution.sweep import SweepSpec, run_sweep
from bed2d.sim.cache import share_beds

SPEEDS = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 7.0)
"""Drive speeds [sqrt(g D_b)]: two decades, log-spaced, to the drops' top impact speed."""
QUICK_SPEEDS = (0.2, 1.0, 3.0)
QUASI_STATIC_MAX = 0.2
"""The slowest speed [sqrt(g D_b)] is the quasi-static branch, for the crossover, at or below this: the map's
force at 0.05-0.2 V_c is one curve within its errors (docs/intrusion.md)."""
SLOW_STEP_SECONDS, STEP_SECONDS, SLOW_BELOW = 0.040, 0.020, 0.15
"""Wall time [s] of a driven step of the default bed (4,804 grains), 2 processes on 2 cores: measured on
the study's own runs, 0.040 below SLOW_BELOW sqrt(g D_b) (a slow drive keeps more of the bed awake) and
0.020 above."""


@dataclass(frozen=True)
class Plan:
    base: Config            # driven, at the study's depth
    spec: SweepSpec         # seeds x drive speeds
    speeds_vc: tuple[float, ...]

    def core_minutes(self) -> float:
        """The plan's cost [core-minutes] at the measured wall time of a step at each speed."""
        return sum(n * (SLOW_STEP_SECONDS if v < SLOW_BELOW else STEP_SECONDS)
                   for v, n in zip(self.speeds_vc, self.steps())) * len(self.spec.seeds) / 60

    def steps(self) -> list[int]:
        """Steps of one run at each speed: the gap and the depth at its speed."""
        cfg, d = self.base, self.base.bed.min_grain_diameter
        return [math.ceil((cfg.drop.drive_depth + 0.05 * d) / (v * vc(cfg)) / cfg.solver.dt) for v in self.speeds_vc]


def vc(cfg: Config) -> float:
    """sqrt(g D_b) [m/s]."""
    return math.sqrt(cfg.bed.gravity * cfg.projectile.diameter)


def plan(base: Config, seeds, speeds_vc, depth_db: float) -> Plan:
    """``base`` driven to ``depth_db`` D_b at each of ``speeds_vc`` sqrt(g D_b), on ``seeds``."""
    cfg = base.replace(drop={"drive": "constant_speed", "drive_speed": speeds_vc[0] * vc(base),
                             "drive_depth": round(depth_db * base.projectile.diameter, 9)})
    speeds = tuple(round(v * vc(cfg), 9) for v in speeds_vc)
    return Plan(cfg, SweepSpec(seeds=tuple(seeds), axes={"drop.drive_speed": speeds}), tuple(speeds_vc))


def run(p: Plan, out: Path, drop_set: Config | None = None, **sweep) -> list:
    """The sweep (resumable: the same call computes only the runs that are missing); its runs. With
    ``drop_set`` (the plan's configuration with solver fields of the drive changed), the runs start from the
    very beds the plan's own solver settles (bed2d.sim.cache.share_beds), kept in ``out``/beds."""
    if drop_set is None:
        return run_sweep(p.base, p.spec, out, **sweep).runs
    share_beds(p.spec.configs(drop_set), p.base.solver, out / "beds")
    return run_sweep(drop_set, p.spec, out, cache_dir=out / "beds", **sweep).runs


def fits(runs, bin_db: float, surface_db: float) -> tuple[ForceMap, dict, object]:
    """The force map in bins of ``bin_db`` D_b, the slow branch's slope and the joint C' past ``surface_db``
    D_b (their errors: the fits' own and the jackknife over beds), C'(z)."""
    d_b = runs[0].config.projectile.diameter
    fmap = force_map(intrusion_records(runs), bin_width=bin_db * d_b)
    slope = quasi_static_slope(fmap, surface=surface_db * d_b)
    drag = drag_coefficients(fmap, surface=surface_db * d_b)
    g = runs[0].config.bed.gravity
    k, k_se = slope.k_over_m(fmap.mass)
    from bed2d.analysis.resampling import jackknife
    recs = intrusion_records(runs)
    if len({r.seed for r in recs}) >= 3:
        def beds_map(beds):
            return force_map([r for r in recs if r.seed in beds], bin_width=bin_db * d_b)
        seeds = {r.seed for r in recs}
        k_jack = jackknife(lambda b: quasi_static_slope(beds_map(b), surface=surface_db * d_b).slope, seeds)[1]
        c_jack = jackknife(lambda b: drag_coefficients(beds_map(b), surface=surface_db * d_b).joint, seeds)[1]
    else:
        k_jack = c_jack = math.nan
    d1_rel = drag.drag_length / d_b / drag.joint if drag.joint > 0 else math.nan   # d(d1/D_b) / dC'
    numbers = {"k [N/m]": slope.slope, "k_se": slope.slope_se, "k_se over beds": k_jack, "k/m [1/s^2]": k,
               "k/m_se": k_se, "(k/m)/(g/D_b)": k * d_b / g, "(k/m)/(g/D_b)_se": k_se * d_b / g,
               "(k/m)/(g/D_b)_se over beds": k_jack / fmap.mass * d_b / g,
               "F_qs intercept [N]": slope.intercept, "C' [N s^2/m^2]": drag.joint, "C'_se": drag.joint_se,
               "C'_se over beds": c_jack, "d1 [m]": drag.drag_length, "d1/D_b": drag.drag_length / d_b,
               "d1/D_b_se": d1_rel * drag.joint_se, "d1/D_b_se over beds": d1_rel * c_jack,
               "C": drag.C, "slope speed [m/s]": slope.speed, "surface [D_b]": surface_db, "bin [D_b]": bin_db}
    return fmap, numbers, drag


def force_measures(run, surface_db: float, entry_db: float = 0.5) -> tuple[float, float, float]:
    """A driven run's mean force [N] from ``surface_db`` D_b to its depth, its peak force [N] within the
    first ``entry_db`` D_b (the entry transient, set by the solver in a rigid model), and the slope [N/m] of a
    line fitted to its force from ``surface_db`` D_b down (k, at the slow end)."""
    traj, d_b = run.trajectory, run.config.projectile.diameter
    depth, force = -traj.z[traj.t >= 0], traj.f_contact[traj.t >= 0]
    below = depth >= surface_db * d_b
    return (float(force[below].mean()), float(force[depth <= entry_db * d_b].max()),
            float(np.polyfit(depth[below], force[below], 1)[0]))


def paired_force_changes(arm_runs, ref_runs, surface_db: float) -> list[dict]:
    """Each speed's relative change of the mean force, of the entry peak and of the slope, arm against
    reference on the same (bed, speed), mean over beds with its standard error."""
    from bed2d.analysis import standard_error
    ref = {(r.config.bed.seed, r.config.drop.drive_speed): force_measures(r, surface_db) for r in ref_runs if r.ok}
    by_speed: dict[float, list] = {}
    for r in arm_runs:
        old = ref.get((r.config.bed.seed, r.config.drop.drive_speed))
        if r.ok and old is not None:
            new = force_measures(r, surface_db)
            by_speed.setdefault(r.config.drop.drive_speed, []).append([n / o - 1 for n, o in zip(new, old)])
    rows = []
    for v, x in sorted(by_speed.items()):
        x = np.array(x)
        rows.append({"speed/V_c": v / vc(arm_runs[0].config), "mean force change": float(x[:, 0].mean()),
                     "mean force change_se": standard_error(x[:, 0]), "entry peak change": float(x[:, 1].mean()),
                     "entry peak change_se": standard_error(x[:, 1]), "slope change": float(x[:, 2].mean()),
                     "slope change_se": standard_error(x[:, 2]), "n_beds": len(x)})
    return rows


def free_fall_rows(fmap: ForceMap, drops, gravity: float, seeds) -> list[dict]:
    """The map's law integrated from the free-fall drops' impact speeds (bed2d.analysis.intrusion.predict_free_fall)
    beside their measured final depths and stop times on the map's beds ``seeds``, mean over beds with its
    standard error, speed by speed."""
    from bed2d.analysis import mean_over_realizations
    from bed2d.analysis.intrusion import predict_free_fall
    moving = [r for r in drops if r.ok and r.config.drop.drive == "free" and r.summary.impact_speed > 0
              and r.config.bed.seed in set(seeds)]
    speeds = sorted({round(r.summary.impact_speed, 9) for r in moving})
    pred = predict_free_fall(fmap, speeds, gravity)
    d_b, t_c = fmap.diameter, math.sqrt(fmap.diameter / gravity)
    rows = []
    for i, v in enumerate(speeds):
        at = [r for r in moving if round(r.summary.impact_speed, 9) == v]
        seeds = [r.config.bed.seed for r in at]
        depth, depth_se, n = mean_over_realizations([r.summary.final_depth for r in at], seeds)
        stop, stop_se, _ = mean_over_realizations([r.summary.stop_time for r in at], seeds)
        lo, hi = pred.final_depth_ci68[i]
        rows.append({"impact_speed/V_c": v / math.sqrt(gravity * d_b), "n_beds": n,
                     "final_depth/D_b": depth / d_b, "final_depth/D_b_se": depth_se / d_b,
                     "predicted/D_b": pred.final_depth[i] / d_b, "predicted/D_b_ci68_low": lo / d_b,
                     "predicted/D_b_ci68_high": hi / d_b, "predicted / measured": pred.final_depth[i] / depth,
                     "stop_time/T_c": stop / t_c, "stop_time/T_c_se": stop_se / t_c,
                     "predicted stop_time/T_c": pred.stop_time[i] / t_c})
    return rows


def entry_rows(runs, bin_db: float = 0.05, window_db: float = 0.5) -> list[dict]:
    """Each speed's entry transient (bed2d.analysis.intrusion.entry_transients on bins of ``bin_db`` D_b,
    the peak within ``window_db`` D_b) and its crossover (crossover_depths, each bed's own map on the study's
    bins): mean over beds with its standard error, in m g, D_b and T_c = sqrt(D_b/g)."""
    from bed2d.analysis import standard_error
    from bed2d.analysis.intrusion import crossover_depths, entry_transients
    recs = intrusion_records(runs)
    d_b, g = recs[0].diameter, runs[0].config.bed.gravity
    w, t_c, v_c = recs[0].mass * g, math.sqrt(d_b / g), math.sqrt(g * d_b)
    entries = entry_transients(recs, bin_db * d_b, window_db * d_b)
    cross: dict[float, list] = {}
    quasi_static = min(r.speed for r in recs) <= QUASI_STATIC_MAX * v_c   # else no branch to cross over to
    for s in sorted({r.seed for r in recs}) if quasi_static else ():
        fmap = force_map([r for r in recs if r.seed == s], bin_width=0.25 * d_b)
        for v, z in zip(fmap.speeds[1:], crossover_depths(fmap)[1:]):
            cross.setdefault(float(v), []).append(z)
    reach = (max(float(np.max(r.depth)) for r in recs) // (0.25 * d_b)) * 0.25 * d_b   # the bins' bottom

    def mean_se(x):
        x = np.asarray(x, dtype=float)
        x = x[np.isfinite(x)]
        return (float(x.mean()), standard_error(x), len(x)) if len(x) else (math.nan, math.nan, 0)
    rows = []
    for v in sorted({e.speed for e in entries}):
        at = [e for e in entries if e.speed == v]
        peak, peak_se, n = mean_se([e.peak_force / w for e in at])
        relax, relax_se, n_relax = mean_se([e.relax_depth / d_b for e in at])
        zc = np.array(cross.get(float(v), []), dtype=float)
        z, z_se, n_z = mean_se(zc / d_b)
        rows.append({"speed/V_c": v / v_c, "n_beds": n, "peak/(m g)": peak, "peak/(m g)_se": peak_se,
                     "peak depth/D_b": float(np.mean([e.peak_depth for e in at])) / d_b,
                     "half-peak depth/D_b": relax, "half-peak depth/D_b_se": relax_se, "n_relaxed": n_relax,
                     "crossover depth/D_b": z, "crossover depth/D_b_se": z_se,
                     "crossover time/T_c": z * d_b / v / t_c if n_z else math.nan,
                     "crossover time/T_c_se": z_se * d_b / v / t_c if n_z else math.nan,
                     "n_crossed": n_z, "n_beyond_map": int(np.sum(np.isnan(zc))) if quasi_static else 0,
                     "crossover time/T_c beyond": reach / v / t_c})
    return rows
