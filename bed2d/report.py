"""forcelaw.json and summary.md from a force-law analysis, and the pipeline that makes them.

``reproduce``: beds -> drops (a sweep) -> analysis -> figures -> reports.
``analyze_folder``: the same from recorded runs (no simulation).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from .analysis import AnalysisOptions, ForceLawResult, analyze
from .record import RUN_FILE, Run, atomic_write, nan_to_none
from .spec import G, Config


def bed_summary(runs: list[Run]) -> dict:
    """Bed numbers the analysis reports: mean area fraction over realizations, densities, friction."""
    fractions = {r.config.bed.seed: r.bed_stats.get("area_fraction") for r in runs}
    vals = [v for v in fractions.values() if v is not None]
    cfg = runs[0].config
    return {"area_fraction": sum(vals) / len(vals) if vals else None,
            "area_fraction_per_seed": fractions, "n_grains": runs[0].bed_stats.get("n_grains"),
            "grain_density": cfg.bed.grain_density, "projectile_density": cfg.projectile.density,
            "friction": cfg.bed.friction, "grain_diameter": cfg.bed.grain_diameter,
            "projectile_diameter_in_grains": cfg.projectile.diameter / cfg.bed.grain_diameter}


def load_runs(folder: str | Path) -> list[Run]:
    """Every run below ``folder`` (any folder holding a run.json)."""
    paths = sorted(Path(folder).rglob(RUN_FILE))
    if not paths:
        raise FileNotFoundError(f"{folder}: no {RUN_FILE} found below it")
    return [Run.load(p.parent) for p in paths]


def analyze_runs(runs: list[Run], out: str | Path, options: AnalysisOptions | None = None) -> tuple[ForceLawResult, dict]:
    """Analysis, figures, forcelaw.json and summary.md in ``out``; returns the result and the output paths."""
    from .figures import all_figures
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    usable = [r for r in runs if r.ok]
    res = analyze(usable, options, bed=bed_summary(usable))
    data = res.to_json()
    data["excluded_runs"] = [{"height": r.config.drop.height, "seed": r.config.bed.seed, "status": r.status}
                             for r in runs if not r.ok]
    paths = {"forcelaw.json": out / "forcelaw.json", "summary.md": out / "summary.md"}
    with atomic_write(paths["forcelaw.json"]) as fh:
        json.dump(nan_to_none(data), fh, indent=2)
    with atomic_write(paths["summary.md"]) as fh:
        fh.write(summary_markdown(data))
    for p in all_figures(res, out):
        paths[p.name] = p
    return res, paths


def _ci(ci, scale=1.0, fmt="{:.3g}") -> str:
    if not ci or any(x is None or not math.isfinite(x) for x in ci):
        return "n/a"
    return f"[{fmt.format(ci[0] * scale)}, {fmt.format(ci[1] * scale)}]"


def _num(x, fmt="{:.3g}") -> str:
    return fmt.format(x) if x is not None and math.isfinite(x) else "n/a"


def summary_markdown(j: dict) -> str:
    """A readable table of forcelaw.json beside the paper's 3D values."""
    p3, drag, fr = j["paper_3d"], j["drag"], j["friction"]
    D = j["projectile_diameter"]
    st, jump, dh, dv = j["stop_time"], j["accel_jump_vs_depth"], j["depth_vs_total_drop"], j["depth_vs_speed"]
    bed = j.get("bed", {})
    lines = [
        "# Force-law decomposition (Katsuragi & Durian 2007) in 2D",
        "",
        f"{j['n_drops']} drops on {len(j['seeds'])} bed realization(s) (seeds {j['seeds']}); "
        f"projectile D_b = {D * 1e2:.2f} cm "
        f"({bed.get('projectile_diameter_in_grains', float('nan')):.1f} grain diameters); "
        f"bed area fraction {bed.get('area_fraction') or float('nan'):.3f}; "
        f"acceleration: {j['options']['acceleration']}. Intervals: 68 % bootstrap over drops "
        f"({j['bootstrap_resamples']} resamples). T_c = sqrt(D_b/g) = {j['T_c'] * 1e3:.1f} ms, "
        f"V_c = sqrt(g D_b) = {j['V_c']:.3f} m/s.",
        "",
        "| quantity | 2D (this run) | 68 % interval | dimensionless | paper (3D) |",
        "|---|---|---|---|---|",
        f"| drag length d1 | {drag['d1'] * 1e2:.3g} cm | {_ci(drag['d1_ci68'], 1e2)} cm | "
        f"d1/D_b = {drag['d1/D_b']:.3g} {_ci(drag['d1/D_b_ci68'])} | 8.7 ± 0.7 cm, d1/D_b = {p3['d1/D_b']:.2f} |",
        f"| friction k/m | {fr['k_over_m']:.4g} s^-2 | {_ci(fr['k_over_m_ci68'])} s^-2 | "
        f"(k/m)/(g/D_b) = {fr['(k/m)/(g/D_b)']:.3g} {_ci(fr['(k/m)/(g/D_b)_ci68'])} | "
        f"1040 ± 10 s^-2, {p3['(k/m)/(g/D_b)']:.2f} |",
        f"| joint fit R^2 (a+g vs depth, v^2) | {drag['joint_fit_r2']:.3f} | | "
        f"rms residual {drag['joint_fit_rms_residual'] / G:.3g} g | |",
        f"| t_stop, fast half (mean) | {st['fast_mean'] * 1e3:.1f} ms | spread {st['fast_rel_spread']:.1%} | "
        f"t_stop/T_c = {st['fast_mean/T_c']:.2f} | about constant, of order T_c |",
        f"| t_stop, slowest moving impact (v0 > 0) | {st['slowest'] * 1e3:.1f} ms | | "
        f"{st['slowest'] / j['T_c']:.2f} T_c | longer than for fast impacts |",
        f"| jump at stop vs d: slope | {jump['slope']:.4g} s^-2 | | k/m = {fr['k_over_m']:.4g} expected | k/m |",
        f"| jump at stop vs d: intercept | {jump['intercept']:.3g} m/s^2 | R^2 {jump['r2']:.3f} | "
        f"{jump['intercept'] / G:.2f} g | -g |",
        f"| d = (d0^2 H)^(1/3) | d0 = {dh['d0'] * 1e2:.3g} cm | R^2 {dh['r2']:.3f} | d0/D_b = {dh['d0/D_b']:.3g} | fair approximation |",
        f"| d = d0 + alpha v0 | d0 = {dv['intercept'] * 1e2:.3g} cm, alpha = {dv['slope'] * 1e3:.3g} ms | "
        f"R^2 {dv['r2']:.3f} | d0/D_b = {dv['d0/D_b']:.3g}, alpha/T_c = {dv['alpha/T_c']:.3g} | fair approximation |",
        f"| final depth predicted by fitted law | rms rel. error {j['predicted_depth_rel_error_rms']:.1%} | | | |",
        f"| friction form d0 (Fig. 3b dotted) | {fr['form_d0'] * 1e2:.3g} cm | | d0/D_b = {fr['form_d0/D_b']:.3g} | |",
        f"| collapse rms residual: k\\|z\\| / form | {fr['rms_residual_linear']:.3g} / {fr['rms_residual_form']:.3g} m/s^2 | "
        f"| {fr['rms_residual_linear'] / G:.2f} g / {fr['rms_residual_form'] / G:.2f} g | linear fits better |",
        f"| scatter of F(z)/m between drops | {fr['scatter_between_drops']:.1%} of the mean | | | |",
    ]
    coeff = j.get("two_d_coefficients") or {}
    if coeff:
        lines.append(f"| 2D drag coefficient C (m v^2/d1 = C rho_A D_b v^2) | {coeff['C']:.3g} | | | "
                     f"0.8 (3D: m/d1 = 0.8 rho_g D_b^2) |")
        lines.append(f"| 2D friction coefficient kappa (k = kappa mu rho_A g D_b) | {coeff['kappa']:.3g} | | | "
                     f"20 (3D: k = 20 mu rho_g g D_b^2) |")
    lines += ["", "## Fixed depths: is d1 the same at every depth?", "",
              "| z [cm] | z/D_b | drops | F_i/m [m/s^2] | F_i/(m g) | d1 from this depth alone [cm] "
              "| c = 1/d1 alone [1/m] (68 % over drops) | its error over realizations [1/m] |",
              "|---|---|---|---|---|---|---|---|"]
    for p in j["fixed_depths"]:
        d1a = p["d1_alone"]
        lines.append(f"| {p['depth'] * 1e2:.2f} | {p['depth/D_b']:.2f} | {p['n_drops']} | {p['F_over_m']:.3g} | "
                     f"{p['F_over_mg']:.3g} | {d1a * 1e2 if d1a is not None and math.isfinite(d1a) else float('nan'):.3g} | "
                     f"{p['c_alone']:.3g} {_ci(p['c_alone_ci68'])} | {_num(p.get('c_alone_std_realizations'))} |")
    n_real = drag.get("n_realizations", 0)
    se_c, se_k = drag.get("c_se_realizations"), fr.get("k_over_m_se_realizations")
    if se_c is not None and math.isfinite(se_c) and drag["c"] > 0:
        between = (f"Between the {n_real} bed realizations, each fitted alone: standard error of c "
                   f"{se_c:.3g} 1/m ({se_c / drag['c']:.0%}), of k/m {se_k:.3g} s^-2 ({se_k / fr['k_over_m']:.0%}). "
                   "Drops on one bed are correlated, so these, not the bootstrap over drops, are the errors "
                   "to compare settings by (docs/validation.md, section 4).")
    else:
        between = (f"Only {n_real} bed realization(s): the bootstrap over drops cannot see the spread "
                   "between beds (about 37 % in d1 and 11 % in k/m for one bed of the default; "
                   "docs/validation.md, section 1d).")
    lines += ["", f"Joint fit: c = 1/d1 = {drag['c']:.3g} 1/m, 68 % interval {_ci(drag['c_ci68'])}. "
              f"Depth drift: c of the deeper half of the depths over c of the shallower half = "
              f"{drag.get('depth_drift', float('nan')):.2f}, 95 % interval {_ci(drag.get('depth_drift_ci95'), fmt='{:.2f}')} "
              "from the per-depth errors (1 if d1 is the same at every depth)." + _scatter_sentence(drag),
              "", between, ""]
    if j.get("excluded_runs"):
        lines.append(f"Excluded runs (not at rest or failed): {len(j['excluded_runs'])}.")
    return "\n".join(lines) + "\n"


def _scatter_sentence(drag: dict) -> str:
    sc = drag.get("depth_scatter")
    if not sc or not math.isfinite(sc["tau"]) or drag["c"] <= 0:
        return ""
    lo, hi = (x / drag["c"] for x in sc["tau_ci95"])
    return (f" Per-depth c about one value: chi^2 {sc['chi2']:.1f} for {sc['dof']} degrees of freedom "
            f"(p = {sc['p']:.2g}); their spread beyond the errors is {sc['tau'] / drag['c']:.0%} of c "
            f"(95 % interval {lo:.0%}-{hi:.0%}; 0 if the errors explain the scatter).")


def reproduce(base: Config, out: str | Path, seeds=(1, 2), n_heights: int = 10, max_speed_over_vc: float = 7.0,
              workers: int | None = None, scheduler: str | None = None, cache_dir=None, progress=None,
              options: AnalysisOptions | None = None, gif: bool = True, use_cache: bool = True):
    """Beds, drops over impact speeds 0..max_speed_over_vc sqrt(g D_b), analysis, figures, reports and a GIF in ``out``."""
    from .sweep import SweepSpec, run_sweep
    spec = SweepSpec(seeds=tuple(seeds), speeds=n_heights, max_speed=max_speed_over_vc)
    sweep = run_sweep(base, spec, out, workers=workers, scheduler=scheduler, cache_dir=cache_dir, progress=progress,
                      use_cache=use_cache)
    res, paths = analyze_runs(sweep.runs, out, options)
    paths["runs.csv"] = Path(out) / "runs.csv"
    if gif:
        mid = spec.configs(base)[n_heights // 2]
        paths["impact.gif"] = impact_gif(mid, Path(out) / "impact.gif", cache_dir, progress)
    return sweep, res, paths


def sweep_groups(spec, sweep, out: str | Path, options: AnalysisOptions | None = None) -> Path:
    """groups.csv: d1 and k/m (68 % intervals) for each combination of the sweep's axes."""
    import csv
    import io
    from .sweep import group_key
    groups: dict[tuple, list[Run]] = {}
    for run in sweep.runs:
        groups.setdefault(group_key(run.config, spec), []).append(run)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([*spec.axes, "n_drops", "n_ok", "d1_m", "d1_lo_m", "d1_hi_m", "d1/D_b", "k_over_m_per_s2",
                "k_over_m_lo", "k_over_m_hi", "(k/m)/(g/D_b)", "note"])
    for key, runs in groups.items():
        ok = [r for r in runs if r.ok]
        try:
            j = analyze(ok, options).to_json()
        except ValueError as exc:  # too few drops at rest for a fit: say so in the row
            w.writerow([*key, len(runs), len(ok), *[""] * 8, str(exc)])
            continue
        dr, fr = j["drag"], j["friction"]
        w.writerow([*key, len(runs), len(ok), dr["d1"], *dr["d1_ci68"], dr["d1/D_b"], fr["k_over_m"],
                    *fr["k_over_m_ci68"], fr["(k/m)/(g/D_b)"], ""])
    path = Path(out) / "groups.csv"
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return path


def impact_gif(cfg: Config, path: Path, cache_dir=None, progress=None) -> Path:
    """An animated GIF of one (mid-range) impact of the set."""
    from .animation import animate_drop
    from .cache import get_bed
    bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir)
    animate_drop(bed, cfg, path, progress=progress)
    return path
