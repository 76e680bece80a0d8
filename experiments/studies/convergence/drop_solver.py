"""The drop phase's settings (solver, far-grain freezing, rest time) on the very same beds: what moves d1, k/m,
the depth drift, the final depth and the stop time.

    python experiments/studies/convergence/drop_solver.py [--out experiments/output/drop_solver] [--seeds 17 .. 32]
                                      [--heights 8 | --speeds 1 4 7]
                                      [--arms iterations_120 dt_5e-5 ...] [--depths 0.5 0.75 1 1.25]
                                      [--config FILE.toml] [--set section.field=value ...]

The convergence study and the ensembles change a solver setting for the whole
run, so each arm settles beds of its own and bed noise enters every
comparison. Here every arm drops onto the beds the default solver settled
(bed2d.sim.cache.share_beds): the arms differ in the drop phase alone, and each
realization is compared with itself. An arm changes the solver (iterations, dt)
or the drop (freeze_beyond, rest_time). The ratio of D_b/d1 and of k/m to the
reference arm is taken of the fits pooled over all realizations (what a user's
pooled analysis gets), with a 95 % interval from resampling whole realizations,
the same picks in both arms; and per realization, as the geometric mean of each
one's ratio with its standard error (noisier: one bed's d1 scatters by about
40 %). The depth drift (v^2 coefficient of the
deeper fixed depths over the shallower ones) and the per-depth coefficients
are fitted on all drops of an arm, with errors from resampling whole
realizations (the same ones in every arm), the drift's 95 % interval from those
errors (Fieller), and a chi^2 of the per-depth values about one value.

Writes ``drop_solver_depths_<depths>.csv`` and ``.md`` in --out, and every drop in
``drop_solver_drops.csv`` (arm, engine, seed, impact_speed, status, final_depth, stop_time,
wall_time; SI units); finished drops
are kept, so a second run only adds what is missing (and a run with other
--depths only analyses again). Cost per drop, measured at 15 iterations
(4.3 s): 1.8x at 30 iterations, 2.7x at 60 (the default), 5.2x at 120, 3.7x at
dt = 2.5e-5 s with 15; 128 drops at 60 iterations take about 13 minutes on 2
cores in an 8 D_b box and 3-4 times that in the default 16 D_b box, and the
dt_5e-5 arm (at the default 60 iterations) about twice that.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from scipy import stats

from bed2d.analysis import AnalysisOptions, analyze, depth_drift, depth_drift_interval, depth_scatter, pooled_ratios
from bed2d.analysis.resampling import standard_error
from bed2d.sim.cache import share_beds
from bed2d.progress import Progress
from bed2d.record import atomic_write
from bed2d.spec import G, MIN_OVERLAP_RELAXATION_TIME, Config, ConfigError
from bed2d.spec_toml import load_config
from bed2d.execution.sweep import SweepSpec, height_for_speed, run_sweep

ARMS = {
    "iterations_15": {"solver": {"iterations": 15}},
    "iterations_30": {"solver": {"iterations": 30}},
    "iterations_60": {"solver": {"iterations": 60}},
    "iterations_90": {"solver": {"iterations": 90}},
    "iterations_120": {"solver": {"iterations": 120}},
    "iterations_180": {"solver": {"iterations": 180}},
    "iterations_240": {"solver": {"iterations": 240}},
    "dt_5e-5": {"solver": {"dt": 5e-5}},
    "dt_2.5e-5": {"solver": {"dt": 2.5e-5}},
    "dt_2.5e-5_iterations_15": {"solver": {"dt": 2.5e-5, "iterations": 15}},
    # pymunk's overlap relaxation (its collision bias), the analogue of Box2D's push-out speed: the fastest it
    # allows (solver.overlap_relaxation_time's minimum, 1/700 s) and 4 and 16 times the default 2.5 ms
    "overlap_relaxation_min": {"solver": {"overlap_relaxation_time": MIN_OVERLAP_RELAXATION_TIME}},
    "overlap_relaxation_0.01": {"solver": {"overlap_relaxation_time": 0.01}},
    "overlap_relaxation_0.04": {"solver": {"overlap_relaxation_time": 0.04}},
    "freeze_beyond_5": {"drop": {"freeze_beyond": 5.0}},
    "freeze_beyond_0": {"drop": {"freeze_beyond": 0.0}},
    "rest_time_0.01": {"drop": {"rest_time": 0.01}},
    # Box2D dropping into pymunk's beds: its defaults (8 sub-steps; contacts at Box2D's cap, an eighth of the
    # sub-step rate: 10 kHz), then one knob at a time: stiffness, sub-steps at the same stiffness, both, dt
    "box2d": {"solver": {"engine": "box2d", "bed_engine": "pymunk"}},
    "box2d_hertz_5k": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "contact_hertz": 5000.0}},
    "box2d_substeps_16_hertz_10k": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "substeps": 16,
                                               "contact_hertz": 10000.0}},
    "box2d_substeps_16": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "substeps": 16}},
    "box2d_substeps_32": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "substeps": 32}},
    "box2d_dt_5e-5_hertz_10k": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "dt": 5e-5,
                                           "contact_hertz": 10000.0}},
    "box2d_dt_5e-5": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "dt": 5e-5}},
    "box2d_threads_2": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "threads": 2}},
    # why stiffer contacts go deeper: at 20 kHz, a contact damped critically, and overlaps pushed out 10x faster
    "box2d_substeps_16_damping_1": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "substeps": 16,
                                               "contact_damping_ratio": 1.0}},
    "box2d_substeps_16_push_0.06": {"solver": {"engine": "box2d", "bed_engine": "pymunk", "substeps": 16,
                                               "contact_push_speed": 0.06}},
}
"""Drop-phase settings (of the solver or of the drop) compared with the configuration as given
("reference"), on its beds."""

N_RESAMPLES = 400


def run_arm(base: Config, name: str, spec: SweepSpec, out: Path, workers: int | None, depths=None):
    cfg = base.replace(**ARMS[name]) if name != "reference" else base
    cache = None
    if name != "reference":
        cache = out / "beds" / name
        share_beds(spec.configs(cfg), base.solver, cache)
    sweep = run_sweep(cfg, spec, out / name, workers=workers, cache_dir=cache, progress=Progress())
    # the per-depth errors come from resampling whole realizations (the same picks in every arm)
    opts = AnalysisOptions(n_bootstrap=N_RESAMPLES, **({"depths_in_diameters": tuple(depths)} if depths else {}))
    ok = [r for r in sweep.runs if r.ok]
    return analyze(ok, opts), sum(r.wall_time for r in ok)


def paired_change(res, ref, field: str) -> tuple[float, float]:
    """Mean relative change of a drop's ``field`` against the same drop (seed, height) of the reference,
    and its standard error; drops where either is not a positive finite number are left out."""
    new = {(x.seed, x.height): getattr(x, field) for x in res.drops}
    old = {(x.seed, x.height): getattr(x, field) for x in ref.drops}
    rel = np.array([new[k] / old[k] - 1 for k in new if k in old and old[k] > 0 and np.isfinite(new[k])])
    return float(rel.mean()), standard_error(rel)


def paired_change_by_speed(res, ref, field: str = "final_depth") -> dict[float, tuple[float, float, int]]:
    """:func:`paired_change` at each impact speed [sqrt(g D_b)]: (mean, its standard error over the
    paired drops, their number)."""
    vc = np.sqrt(G * res.diameter)
    old = {(x.seed, x.height): getattr(x, field) for x in ref.drops}
    out: dict[float, list] = {}
    for x in res.drops:
        o = old.get((x.seed, x.height), np.nan)
        if o > 0 and np.isfinite(getattr(x, field)):
            out.setdefault(round(x.impact_speed / vc, 2), []).append(getattr(x, field) / o - 1)
    return {v: (float(np.mean(r)), standard_error(r), len(r)) for v, r in sorted(out.items())}


def summarize(name: str, res, ref, wall: float, wall_ref: float) -> dict:
    d = res.diameter
    real, real_ref = res.realizations, ref.realizations
    common = sorted(set(real["seed"]) & set(real_ref["seed"]))

    def by_seed(r, key):
        return np.array([r[key][r["seed"].index(s)] for s in common])

    row = {"arm": name, "change": ARMS.get(name, {}), "n_drops": len(res.drops), "n_realizations": len(common)}
    for key, label, scale in (("c", "D_b/d1", d), ("k_over_m", "(k/m)/(g/D_b)", d / G)):
        x, x0 = by_seed(real, key), by_seed(real_ref, key)
        ok = (x > 0) & (x0 > 0)
        log_ratio = np.log(x[ok] / x0[ok])
        row[label] = float(np.mean(x) * scale)
        row[f"{label}_se"] = standard_error(x) * scale
        row[f"{label}_ratio"] = float(np.exp(log_ratio.mean())) if ok.any() else float("nan")
        row[f"{label}_ratio_se"] = standard_error(log_ratio) if ok.sum() > 2 else float("nan")
    row.update(pooled_ratios(res, ref, paired=True, n_resamples=N_RESAMPLES))
    c = np.array([p["c"] for p in res.per_depth])
    std = np.array(res.realizations["per_depth_c_std"])
    row["per_depth_D_b/d1"] = (c * d).tolist()
    row["per_depth_D_b/d1_std"] = (std * d).tolist()
    scatter = depth_scatter(c, std)
    row["depth_chi2"], row["depth_chi2_dof"] = scatter.chi2, scatter.dof
    row["depth_scatter_tau/c"] = scatter.tau / res.joint["c"]
    row["depth_drift"] = float(depth_drift(c))
    row["depth_drift_ci95"] = depth_drift_interval(c, std)["ci"]
    for field in ("final_depth", "stop_time"):
        row[f"{field}_change"], row[f"{field}_change_se"] = paired_change(res, ref, field)
    row["final_depth_change_by_speed"] = paired_change_by_speed(res, ref)
    row["drop_wall_time_ratio"] = wall / wall_ref
    return row


def _ratio(row: dict, label: str) -> str:
    lo, hi = row[f"{label}_pooled_ratio_ci95"]
    return (f"{row[f'{label}_pooled_ratio']:.2f} [{lo:.2f}, {hi:.2f}]; "
            f"{row[f'{label}_ratio']:.2f} +- {row[f'{label}_ratio_se']:.0%}")


def to_markdown(rows: list[dict], depths, seeds) -> str:
    head = ", ".join(f"{z:g}" for z in depths)
    lines = ["# Drop-phase solver settings on the same beds", "",
             f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} realizations); every arm drops onto the beds the "
             "default solver settled. Ratios to the reference: of the fits pooled over all realizations, with a "
             "95 % interval from resampling whole realizations (the same picks in both arms); and the geometric "
             "mean over realizations of each one's ratio, +- its standard error (relative). The drift interval "
             "follows from the per-depth errors over realizations (Fieller). Final depth and stop time: mean relative "
             "change, paired drop by drop, +- its standard error. The drops' wall time, summed, against the "
             "reference's is coarse: the arms run minutes apart on a shared machine.", "",
             f"| arm | drops | D_b/d1 (mean +- SE) | ratio to reference: pooled [95 %]; per realization | "
             f"(k/m)/(g/D_b) | ratio: pooled [95 %]; per realization | D_b/d1 at {head} D_b "
             "(+- over realizations) | chi^2 / dof of one value at every depth (p) | deep/shallow [95 %] "
             "| final depth change | stop time change | drop wall time ratio |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["depth_drift_ci95"]
        lines.append(
            f"| {r['arm']} | {r['n_drops']} | {r['D_b/d1']:.2f} +- {r['D_b/d1_se']:.2f} | "
            f"{_ratio(r, 'D_b/d1')} | {r['(k/m)/(g/D_b)']:.2f} +- "
            f"{r['(k/m)/(g/D_b)_se']:.2f} | {_ratio(r, '(k/m)/(g/D_b)')} | "
            + ", ".join(f"{x:.2f} +- {e:.2f}" for x, e in zip(r["per_depth_D_b/d1"], r["per_depth_D_b/d1_std"]))
            + f" | {r['depth_chi2']:.1f} / {r['depth_chi2_dof']} ({stats.chi2.sf(r['depth_chi2'], r['depth_chi2_dof']):.3f})"
            + f" | {r['depth_drift']:.2f} [{lo:.2f}, {hi:.2f}] | {r['final_depth_change']:+.1%} +- "
            f"{r['final_depth_change_se']:.1%} | {r['stop_time_change']:+.1%} +- {r['stop_time_change_se']:.1%} "
            f"| {r['drop_wall_time_ratio']:.2f} |")
    speeds = sorted({v for r in rows for v in r["final_depth_change_by_speed"]})
    lines += ["", "Final depth change by impact speed (paired drop by drop, +- its standard error over the beds):",
              "", "| arm | " + " | ".join(f"{v:g} sqrt(g D_b)" for v in speeds) + " |",
              "|---|" + "---|" * len(speeds)]
    for r in rows[1:]:
        by = r["final_depth_change_by_speed"]
        lines.append(f"| {r['arm']} | " + " | ".join(f"{by[v][0]:+.1%} +- {by[v][1]:.1%} ({by[v][2]})" if v in by
                                                     else "" for v in speeds) + " |")
    return "\n".join(lines) + "\n"


DROP_COLUMNS = ("arm", "engine", "seed", "impact_speed", "status", "final_depth", "stop_time", "wall_time")


def write_drops(out: Path, arms: list[str], configs) -> Path:
    """drop_solver_drops.csv: every drop of every arm (SI units), the arms' drops of this call's
    configurations only (the sweep stores' listings)."""
    from bed2d.record import load_runs
    wanted = {(c.bed.seed, round(c.drop.height, 12)) for c in configs}
    rows = []
    for arm in arms:
        for run in load_runs(out / arm):
            if (run.config.bed.seed, round(run.config.drop.height, 12)) in wanted:
                s = run.summary
                rows.append({"arm": arm, "engine": run.config.solver.engine, "seed": run.config.bed.seed,
                             "impact_speed": s.impact_speed, "status": run.status, "final_depth": s.final_depth,
                             "stop_time": s.stop_time, "wall_time": run.wall_time})
    rows.sort(key=lambda r: (arms.index(r["arm"]), r["seed"], r["impact_speed"]))
    path = out / "drop_solver_drops.csv"
    with atomic_write(path) as fh:
        w = csv.DictWriter(fh, fieldnames=DROP_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/drop_solver"))
    ap.add_argument("--config", help="TOML configuration (default: the embedded one)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="override one field of the configuration, e.g. --set bed.friction=0.3 (repeatable)")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(17, 33)))
    ap.add_argument("--heights", type=int, default=8, help="impact speeds, evenly from 0 to 7 sqrt(g D_b)")
    ap.add_argument("--speeds", type=float, nargs="+", metavar="V/V_c",
                    help="these impact speeds [sqrt(g D_b)] instead of --heights")
    ap.add_argument("--arms", nargs="+", default=["iterations_15", "iterations_30", "iterations_120", "dt_5e-5"],
                    choices=list(ARMS))
    ap.add_argument("--depths", type=float, nargs="+", metavar="Z/D_b",
                    help="fixed depths of the fits in projectile diameters (default: the analysis default)")
    ap.add_argument("--workers", type=int)
    args = ap.parse_args()
    if len(args.seeds) < 3:
        ap.error(f"--seeds: need at least 3 realizations for standard errors, got {len(args.seeds)}")
    try:  # bad input: one line, before any drop is run
        base = load_config(args.config, args.overrides)
        if args.speeds and min(args.speeds) < 0:
            raise ConfigError(f"--speeds: each >= 0, not {min(args.speeds):g}")
        vc = np.sqrt(base.bed.gravity * base.projectile.diameter)
        spec = (SweepSpec(seeds=tuple(args.seeds), heights=tuple(height_for_speed(v * vc, base.bed.gravity)
                                                                 for v in args.speeds))
                if args.speeds else SweepSpec(seeds=tuple(args.seeds), speeds=args.heights))
        if args.depths:
            AnalysisOptions(depths_in_diameters=tuple(args.depths))
    except (ConfigError, ValueError) as exc:
        ap.error(str(exc))
    ref, wall_ref = run_arm(base, "reference", spec, args.out, args.workers, args.depths)
    rows = [summarize("reference", ref, ref, wall_ref, wall_ref)]
    for name in args.arms:
        if base.replace(**ARMS[name]) == base:
            print(f"arm {name}: the same settings as the reference, skipped")
            continue
        res, wall = run_arm(base, name, spec, args.out, args.workers, args.depths)
        rows.append(summarize(name, res, ref, wall, wall_ref))
    flat = [{k: (";".join(f"{x:.6g}" for x in v) if isinstance(v, list) else
                 ";".join(f"{s:g}:{m:.6g}:{e:.6g}" for s, (m, e, _) in v.items()) if isinstance(v, dict) else v)
             for k, v in r.items() if k != "change"}
            | {"change": ";".join(f"{sec}.{k}={v}" for sec, d in r["change"].items() for k, v in d.items())}
            for r in rows]
    tag = "_".join(f"{z:g}" for z in ref.options.depths_in_diameters)
    with atomic_write(args.out / f"drop_solver_depths_{tag}.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=list(flat[0]))
        w.writeheader()
        w.writerows(flat)
    write_drops(args.out, ["reference", *[r["arm"] for r in rows[1:]]], spec.configs(base))
    text = to_markdown(rows, ref.options.depths_in_diameters, args.seeds)
    with atomic_write(args.out / f"drop_solver_depths_{tag}.md") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
