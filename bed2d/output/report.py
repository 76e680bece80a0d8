"""forcelaw.json, summary.md and groups.csv: writing what an analysis found (no simulation, no analysis).

Every number comes from the :class:`bed2d.analysis.ForceLawResult` given; the
paper's values from :data:`bed2d.analysis.PAPER_3D`.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from ..analysis import PAPER_3D, AnalysisError, ForceLawResult, mean_over_realizations
from ..analysis.transient import DEFINITION as TRANSIENT_DEFINITION
from ..analysis.trends import scatter_text
from ..record import Run, atomic_write, nan_to_none
from ..spec import G


def bed_summary(runs: list[Run]) -> dict:
    """Bed numbers the analysis reports: mean bulk area fraction over realizations, the packing under the
    impact point, coordination and rattlers (mean, standard error, realizations), the preparation,
    densities, friction ({} if no runs)."""
    if not runs:
        return {}
    fractions = {r.config.bed.seed: r.bed_stats.get("area_fraction") for r in runs}
    vals = [v for v in fractions.values() if v is not None]
    cfg = runs[0].config
    return {"area_fraction": sum(vals) / len(vals) if vals else None,
            "area_fraction_per_seed": fractions, "n_grains": runs[0].bed_stats.get("n_grains"),
            **{key: over_realizations(runs, key) for key in ("packing_fraction", "coordination", "rattler_fraction")},
            "preparation": cfg.bed.preparation, "pour_friction": cfg.bed.pour_friction,
            "grain_density": cfg.bed.grain_density, "projectile_density": cfg.projectile.density,
            "friction": cfg.bed.friction, "grain_diameter": cfg.bed.grain_diameter,
            "projectile_diameter_in_grains": cfg.projectile.diameter / cfg.bed.grain_diameter}


def over_realizations(runs: list[Run], key: str) -> dict | None:
    """Mean of bed_stats[key] over bed realizations (a bed's drops averaged first), its standard error
    and the number of realizations; None where no run records it."""
    have = [r for r in runs if r.bed_stats.get(key) is not None]
    if not have:
        return None
    mean, se, n = mean_over_realizations([r.bed_stats[key] for r in have], [r.config.bed.seed for r in have])
    return {"mean": mean, "se": se, "n_realizations": n}


def packing_text(p: dict | None) -> str:
    if not p:
        return "not recorded"
    return f"{p['mean']:.3f}" + (f" ± {p['se']:.3f}" if math.isfinite(p["se"]) else "")


def excluded_runs(runs: list[Run]) -> list[dict]:
    """The runs the analysis leaves out (not at rest, or failed), by height, seed and status."""
    return [{"height": r.config.drop.height, "seed": r.config.bed.seed, "status": r.status} for r in runs if not r.ok]


def write_reports(res: ForceLawResult, out: str | Path, excluded: list[dict]) -> dict[str, Path]:
    """forcelaw.json and summary.md in ``out``, each written atomically; returns their paths."""
    out = Path(out)
    data = res.to_json()
    data["excluded_runs"] = excluded
    paths = {"forcelaw.json": out / "forcelaw.json", "summary.md": out / "summary.md"}
    with atomic_write(paths["forcelaw.json"]) as fh:
        json.dump(nan_to_none(data), fh, indent=2)
    with atomic_write(paths["summary.md"]) as fh:
        fh.write(summary_markdown(res, n_excluded=len(excluded)))
    return paths


def _ci(ci, scale=1.0, fmt="{:.3g}") -> str:
    if not ci or any(x is None or not math.isfinite(x) for x in ci):
        return "n/a"
    return f"[{fmt.format(ci[0] * scale)}, {fmt.format(ci[1] * scale)}]"


def _num(x, fmt="{:.3g}") -> str:
    return fmt.format(x) if x is not None and math.isfinite(x) else "n/a"


def summary_markdown(res: ForceLawResult, n_excluded: int = 0) -> str:
    """A readable table of the result beside the paper's 3D values."""
    D, tc, laws, bed, g = res.diameter, res.T_c, res.laws, res.bed, res.gravity
    st, jump, dh, dv = laws.stop_time, laws.accel_jump_vs_depth, laws.depth_vs_total_drop, laws.depth_vs_speed
    p_d1, p_k = PAPER_3D["d1"], PAPER_3D["k_over_m"]
    d1, k_m = res.drag_length, res.k_over_m
    lines = [
        "# Force-law decomposition (Katsuragi & Durian 2007) in 2D",
        "",
        f"{len(res.drops)} drops on {len(res.seeds)} bed realization(s) (seeds {res.seeds}); "
        f"projectile D_b = {D * 1e2:.2f} cm "
        f"({bed.get('projectile_diameter_in_grains', math.nan):.1f} grain diameters); "
        f"bed area fraction {bed.get('area_fraction') or math.nan:.3f} (bulk), "
        f"{packing_text(bed.get('packing_fraction'))} under the impact point ({bed.get('preparation', 'pour')}); "
        f"acceleration: {res.options.acceleration}. Intervals: 68 % bootstrap over drops "
        f"({res.bootstrap['n_resamples']} resamples). T_c = sqrt(D_b/g) = {tc * 1e3:.1f} ms, "
        f"V_c = sqrt(g D_b) = {res.V_c:.3f} m/s.",
        "",
        "| quantity | 2D (this run) | 68 % interval | dimensionless | paper (3D) |",
        "|---|---|---|---|---|",
        f"| drag length d1 | {d1 * 1e2:.3g} cm | {_ci(res.d1_ci68, 1e2)} cm | "
        f"d1/D_b = {d1 / D:.3g} {_ci(res.d1_ci68, 1 / D)} | {p_d1 * 1e2:.2g} ± {PAPER_3D['d1_err'] * 1e2:.1g} cm, "
        f"d1/D_b = {p_d1 / PAPER_3D['D_b']:.2f} |",
        f"| friction k/m | {k_m:.4g} s^-2 | {_ci(res.k_over_m_ci68)} s^-2 | "
        f"(k/m)/(g/D_b) = {k_m * D / g:.3g} {_ci(res.k_over_m_ci68, D / g)} | "
        f"{p_k:.4g} ± {PAPER_3D['k_over_m_err']:.2g} s^-2, {p_k * PAPER_3D['D_b'] / G:.2f} |",
        f"| joint fit R^2 (a+g vs depth, v^2) | {res.joint['r2']:.3f} | | "
        f"rms residual {res.joint['rms_residual'] / g:.3g} g | |",
        f"| t_stop, fast half (mean) | {st.fast_mean * 1e3:.1f} ms | spread {st.fast_rel_spread:.1%} | "
        f"t_stop/T_c = {st.fast_mean / tc:.2f} | about constant, of order T_c |",
        f"| t_stop, slowest moving impact (v0 > 0) | {st.slowest * 1e3:.1f} ms | | "
        f"{st.slowest / tc:.2f} T_c | longer than for fast impacts |",
        f"| jump at stop vs d: slope | {jump.slope:.4g} s^-2 | | k/m = {k_m:.4g} expected | k/m |",
        f"| jump at stop vs d: intercept | {jump.intercept:.3g} m/s^2 | R^2 {jump.r2:.3f} | "
        f"{jump.intercept / g:.2f} g | -g |",
        f"| d = (d0^2 H)^(1/3) | d0 = {dh.d0 * 1e2:.3g} cm | R^2 {dh.r2:.3f} | d0/D_b = {dh.d0 / D:.3g} | "
        "fair approximation |",
        f"| d = d0 + alpha v0 | d0 = {dv.intercept * 1e2:.3g} cm, alpha = {dv.slope * 1e3:.3g} ms | "
        f"R^2 {dv.r2:.3f} | d0/D_b = {dv.intercept / D:.3g}, alpha/T_c = {dv.slope / tc:.3g} | fair approximation |",
        f"| final depth predicted by fitted law | rms rel. error {laws.predicted_depth_rel_error_rms:.1%} | | | |",
        f"| friction form d0 (Fig. 3b dotted) | {res.collapse['d0'] * 1e2:.3g} cm | | "
        f"d0/D_b = {res.collapse['d0'] / D:.3g} | |",
        f"| collapse rms residual: k\\|z\\| / form | {res.collapse['rms_residual_linear']:.3g} / "
        f"{res.collapse['rms_residual_form']:.3g} m/s^2 | | {res.collapse['rms_residual_linear'] / g:.2f} g / "
        f"{res.collapse['rms_residual_form'] / g:.2f} g | linear fits better |",
        f"| scatter of F(z)/m between drops | {res.collapse['scatter_between_drops']:.1%} of the mean | | | |",
    ]
    coeff = res.two_d_coefficients
    if coeff:
        lines.append(f"| 2D drag coefficient C (m v^2/d1 = C rho_A D_b v^2) | {coeff['C']:.3g} | | | "
                     f"{PAPER_3D['drag_coefficient_C']:g} (3D: m/d1 = C rho_g D_b^2) |")
        lines.append(f"| 2D friction coefficient kappa (k = kappa mu rho_A g D_b) | {coeff['kappa']:.3g} | | | "
                     f"{PAPER_3D['friction_coefficient_kappa']:g} (3D: k = kappa mu rho_g g D_b^2) |")
    lines += ["", "## Fixed depths: is d1 the same at every depth?", "",
              "| z [cm] | z/D_b | drops | F_i/m [m/s^2] | F_i/(m g) | d1 from this depth alone [cm] "
              "| c = 1/d1 alone [1/m] (68 % over drops) | its error over realizations [1/m] |",
              "|---|---|---|---|---|---|---|---|"]
    for p in res.fixed_depths:
        d1_alone = 1 / p.c * 1e2 if p.c > 0 else math.nan
        lines.append(f"| {p.depth * 1e2:.2f} | {p.depth / D:.2f} | {p.n_drops} | {p.F_over_m:.3g} | "
                     f"{p.F_over_m / g:.3g} | {d1_alone:.3g} | {p.c:.3g} {_ci(p.c_ci68)} | "
                     f"{_num(p.c_std_realizations)} |")
    n_real, se_c, se_k = res.n_realizations, res.c_se_realizations, res.k_over_m_se_realizations
    if math.isfinite(se_c) and res.c > 0:
        between = (f"Between the {n_real} bed realizations, each fitted alone: standard error of c "
                   f"{se_c:.3g} 1/m ({se_c / res.c:.0%}), of k/m {se_k:.3g} s^-2 ({se_k / k_m:.0%}). "
                   "Drops on one bed are correlated, so these, not the bootstrap over drops, are the errors "
                   "to compare settings by (docs/statistics.md).")
    else:
        between = (f"Only {n_real} bed realization(s): the bootstrap over drops cannot see the spread "
                   "between beds, which is the larger error on d1 (run 3 or more realizations, "
                   "e.g. --seeds 1 2 3, for errors over realizations; docs/statistics.md).")
    drift_ci = _ci(res.depth_drift_ci95, fmt="{:.2f}")
    scatter = scatter_text(res.depth_scatter, res.c)
    lines += ["", f"Joint fit: c = 1/d1 = {res.c:.3g} 1/m, 68 % interval {_ci(res.c_ci68)}. "
              f"Depth drift: c of the deeper half of the depths over c of the shallower half = "
              f"{res.depth_drift:.2f}, 95 % interval {drift_ci} from the per-depth errors "
              "(1 if d1 is the same at every depth)." + (f" Per-depth c: {scatter} (reported, not judged)."
                                                          if scatter else ""),
              "", between, ""]
    lines += transient_lines(res)
    if res.closure:
        lines += closure_lines(res)
    if n_excluded:
        lines.append(f"Excluded runs (not at rest or failed): {n_excluded}.")
    return "\n".join(lines) + "\n"


def closure_headline(res: ForceLawResult) -> str:
    """One line: how well the best closed law gives back the final depths, out of sample first (the
    headline of reports; in sample a tabulated law fits the drops it is judged on)."""
    head = res.closure.headline()
    out, inside = head["final_depth_out_of_sample"], head["final_depth_in_sample"]
    paper = res.closure.closures["paper"].summary()
    name = res.closure.best.law.form.name
    if math.isfinite(out["median"]):
        text = (f"closure: leaving one bed out, the law '{name}' gives back the final depths to "
                f"{out['median']:.1%} median, {out['max']:.1%} worst (in sample {inside['median']:.1%}, "
                f"{inside['max']:.1%})")
        po = paper["final_depth_out_of_sample"]
        return text + f"; the paper's k|z| and one d1: {po['median']:.1%}, {po['max']:.1%}"
    pi = paper["final_depth_in_sample"]
    return (f"closure: in sample only (one bed realization; out of sample needs 2 or more), the law '{name}' "
            f"gives back the final depths to {inside['median']:.1%} median, {inside['max']:.1%} worst; "
            f"the paper's k|z| and one d1: {pi['median']:.1%}, {pi['max']:.1%}")


def closure_lines(res: ForceLawResult) -> list[str]:
    D, g = res.diameter, res.gravity
    best = res.closure.best
    lines = ["## The law that closes", "",
             "Each form fitted to every drop's kinetic energy against depth (from the surface; "
             "bed2d.analysis.closure), then integrated from each drop's impact speed: |relative error| of "
             "the final depth and the stop time, in sample and leaving out one bed realization at a time.", "",
             "| law | parameters | final depth: median, worst | out of sample | stop time: median | "
             "z(t) rms / D_b (median) |", "|---|---|---|---|---|---|"]
    for name, c in res.closure.closures.items():
        sm, p = c.summary(), c.law.parameters(D)
        params = ", ".join(f"{k} = {v:.3g}" for k, v in p.items() if k in (
            "(k/m)/(g/D_b)", "D_b/d1", "F0/(m g)", "entry_speed_ratio")) or f"r = {c.law.entry_speed_ratio:.3g}"
        i, o = sm["final_depth_in_sample"], sm["final_depth_out_of_sample"]
        lines.append(f"| {c.law.form.description}{' (best)' if c is best else ''} | {params} | "
                     f"{i['median']:.1%}, {i['max']:.1%} | {_pct(o['median'])}, {_pct(o['max'])} | "
                     f"{sm['stop_time_in_sample']['median']:.1%} | {sm['z_rms/D_b_median']:.3f} |")
    tab = res.closure.closures["tabulated"]
    band = tab.profile_ci68
    lines += ["", "Tabulated profile (68 % over realizations where there are 3 or more):", "",
              "| s/D_b | F/(m g) | c D_b |", "|---|---|---|"]
    for j, s_ in enumerate(tab.law.grid):
        F, c = tab.law.F_coef[j], tab.law.c_coef[j]
        Fb = f" [{band['F_over_m'][0][j] / g:.2f}, {band['F_over_m'][1][j] / g:.2f}]" if band else ""
        cb = f" [{band['c'][0][j] * D:.2f}, {band['c'][1][j] * D:.2f}]" if band else ""
        lines.append(f"| {s_ / D:.2f} | {F / g:.2f}{Fb} | {c * D:.2f}{cb} |")
    lines += ["", closure_headline(res) + ".", ""]
    return lines


def transient_lines(res: ForceLawResult) -> list[str]:
    V, D, g = res.V_c, res.diameter, res.gravity
    lines = ["## The entry transient", "", "Per impact speed, mean ± standard error over bed realizations "
             f"(bed2d.analysis.transient: {TRANSIENT_DEFINITION}). The speed ratio is what converges; the "
             "peak doubles when dt halves, and the duration and depth follow it (docs/validation.md, "
             "section 2).", "",
             "| v0/V_c | drops (beds) | speed ratio | duration [ms] | depth / D_b | peak a+g [g] |",
             "|---|---|---|---|---|---|"]
    for row in res.entry_transient:
        if not math.isfinite(row["speed_ratio"]):
            continue
        lines.append(f"| {row['impact_speed'] / V:.2f} | {row['n_drops']} ({row['n_realizations']}) | "
                     f"{row['speed_ratio']:.3f} ± "
                     f"{_num(row['speed_ratio_se'], '{:.3f}')} | {row['duration'] * 1e3:.2f} ± "
                     f"{_num(row['duration_se'] * 1e3, '{:.2f}')} | {row['depth'] / D:.3f} ± "
                     f"{_num(row['depth_se'] / D, '{:.3f}')} | {row['peak'] / g:.0f} ± {_num(row['peak_se'] / g, '{:.0f}')} |")
    return lines + [""]


def _blank(x):
    """A number for a CSV cell, empty where it is not finite."""
    return x if math.isfinite(x) else ""


def _pct(x) -> str:
    return f"{x:.1%}" if x is not None and math.isfinite(x) else "n/a"


def write_groups(path: str | Path, axes: list[str], groups: list[tuple]) -> Path:
    """groups.csv: d1 and k/m of each combination of a sweep's axes, with the 68 % bootstrap interval over
    drops and the standard error over bed realizations (each fitted alone; empty below
    MIN_REALIZATIONS): compare settings by the latter (docs/statistics.md).

    groups: (axis values, number of drops, number at rest, ForceLawResult or the AnalysisError that prevented it).
    """
    buf = io.StringIO()
    w = csv.writer(buf)
    columns = ["d1_m", "d1_lo_m", "d1_hi_m", "d1_se_realizations_m", "d1/D_b", "k_over_m_per_s2",
               "k_over_m_lo", "k_over_m_hi", "k_over_m_se_realizations", "(k/m)/(g/D_b)", "n_realizations"]
    w.writerow([*axes, "n_drops", "n_ok", *columns, "note"])
    for key, n, n_ok, res in groups:
        if isinstance(res, AnalysisError):  # too few drops at rest for a fit: say so in the row
            w.writerow([*key, n, n_ok, *[""] * len(columns), str(res)])
            continue
        D, g, c = res.diameter, res.gravity, res.c
        d1_se = res.c_se_realizations / c ** 2 if c > 0 else math.nan  # d1 = 1/c
        w.writerow([*key, n, n_ok, res.drag_length, *res.d1_ci68, _blank(d1_se), res.drag_length / D, res.k_over_m,
                    *res.k_over_m_ci68, _blank(res.k_over_m_se_realizations), res.k_over_m * D / g,
                    res.n_realizations, ""])
    path = Path(path)
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return path
