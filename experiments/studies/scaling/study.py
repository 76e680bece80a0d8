"""The 2D scaling study: one control varied at a time around a base configuration, a bed2d sweep for each
setting, the force law fitted on each, power laws fitted across the settings.

Controls (the 3D study: Katsuragi & Durian, PRE 87, 052208, 2013):

* ``size``: D_b/d, the projectile diameter in mean grain diameters;
* ``density``: rho_b/rho_g, projectile over grain material density (the areal ratio too: one thickness);
* ``friction``: mu of grain-grain and grain-wall contacts together (the projectile's stays);
* ``gravity``: g/g0, with g0 = 9.81 m/s^2 (``bed.gravity``: the bed settles and the projectile falls under it).

Every setting gets a box at least ``MIN_WIDTH_IN_DB`` projectile diameters wide and a pile deep enough
that the deepest impact is expected to stop ``FLOOR_CLEARANCE_IN_DB`` diameters above the floor; the
drops' actual clearance is reported, and a setting that misses it is flagged. Solver iterations follow
the pile's depth (``solver.iterations = "auto"``); the time step and the rest and settling criteria stay
in SI units whatever g is (at 2 g0 the step is sqrt(2) times coarser against sqrt(D_b/g)).
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy import stats

from bed2d.analysis import AnalysisError, AnalysisOptions, analyze
from bed2d.analysis.resampling import standard_error
from bed2d.execution.sweep import SweepSpec, run_sweep
from bed2d.output.report import bed_summary
from bed2d.record import atomic_write
from bed2d.spec import G, Config, ConfigError
from bed2d.solver_rules import grain_layers, rule_dt

MIN_WIDTH_IN_DB = 16
FLOOR_CLEARANCE_IN_DB = 2.0
DEPTH_AT_7_VC = 2.56
"""d/D_b of the base at 7 sqrt(g D_b) in an earlier run's 16 D_b x 4.8 D_b box (today's 4.9 D_b pile:
2.55, docs/scaling.md), from which each setting's depth is guessed; kept, as DEPTH_EXPONENTS are."""
DEPTH_EXPONENTS = {"density": 0.72, "friction": -0.09, "size": 0.32}
"""The guess's d/D_b ~ (rho_b/rho_g)^0.72 mu^-0.09 (D_b/d)^0.32: this study's fits in an earlier run
(today's: 0.72, -0.13, 0.30, docs/scaling.md). They set the boxes, so they stay: new ones would
change every box and so the stored drops' keys."""
DEEPEST_BELOW_MEAN = 0.25
"""How far [D_b] the deepest of a setting's beds goes below their mean at the top speed (the base: 0.22,
docs/scaling.md): the fill makes room for it."""
STOP_TIME_EXPONENTS = {"density": 0.43, "friction": -0.09, "size": 0.16}
"""t_stop/T_c ~ (rho_b/rho_g)^0.43 mu^-0.09 (D_b/d)^0.16 (docs/scaling.md): a drop's steps follow its stop
time, which the cost guess must count (without it rho_b/rho_g = 12 was planned at a third of its cost)."""
MAX_DEEPENINGS = 2
"""How many times a setting whose drops came too near the floor is run again in a deeper box."""


@dataclass(frozen=True)
class Control:
    """One control of the study: its name, symbol, values, and how a value changes the base configuration."""

    name: str
    symbol: str
    values: tuple[float, ...]
    quick_values: tuple[float, ...]  # on bed2d.spec.quick_config's small bed, whose box rules are off
    apply: Callable[[Config, float], Config]
    three_d: dict  # quantity -> (exponent, what it means), the 3D claim to set the 2D exponent beside


def _size(cfg: Config, x: float) -> Config:
    d_b = x * cfg.bed.grain_diameter  # the box grows first, so that the projectile fits at once
    return cfg.replace(bed={"width": max(cfg.bed.width, MIN_WIDTH_IN_DB * d_b),
                            "fill_depth": max(cfg.bed.fill_depth, 2 * d_b)}, projectile={"diameter": d_b})


def _density(cfg: Config, x: float) -> Config:
    return cfg.replace(projectile={"density": x * cfg.bed.grain_density})


def _friction(cfg: Config, x: float) -> Config:
    return cfg.replace(bed={"friction": x, "wall_friction": x})


def _gravity(cfg: Config, x: float) -> Config:
    return cfg.replace(bed={"gravity": x * G})


CONTROLS = {
    "size": Control("size", "D_b/d", (5.0, 8.0, 12.0), (2.5, 3.0), _size, {
        "final_depth/D_b": (0.0, "Uehara et al. 2003: d ~ D_b^(2/3) H^(1/3), so d/D_b at fixed v0/sqrt(g D_b) "
                            "does not depend on D_b"),
        "d1/D_b": (0.0, "fluid-like drag: m v^2/d1 ~ rho_g D_b v^2 (in 2D: C constant) at fixed densities")}),
    "density": Control("density", "rho_b/rho_g", (1.5, 3.0, 6.0, 12.0), (1.5, 3.0, 6.0), _density, {
        "d1/D_b": (1.0, "fluid-like drag: d1 ~ m/(rho_g A) ~ rho_b/rho_g"),
        "kappa": (0.5, "friction ~ sqrt(rho_g rho_b), not hydrostatic pressure x mu (exponent 0)"),
        "final_depth/D_b": (0.5, "Uehara et al. 2003: d ~ (rho_b/rho_g)^(1/2)")}),
    "friction": Control("friction", "mu", (0.1, 0.3, 0.5, 1.0), (0.3, 0.5, 1.0), _friction, {
        "final_depth/D_b": (-1.0, "Uehara et al. 2003: d ~ 1/mu"),
        "kappa": (0.0, "k = kappa mu rho_A g D_b with kappa constant")}),
    "gravity": Control("gravity", "g/g0", (0.5, 1.0, 2.0), (0.5, 2.0), _gravity, {
        "final_depth/D_b": (0.0, "no experiment; rigid grains have no time scale of their own, so at fixed "
                            "v0/sqrt(g D_b) nothing dimensionless should depend on g"),
        "(k/m)/(g/D_b)": (0.0, "the same: k proportional to g (hydrostatic friction)"),
        "d1/D_b": (0.0, "the same: an inertial drag does not feel g")}),
}
QUANTITIES = ("d1/D_b", "(k/m)/(g/D_b)", "C", "kappa", "final_depth/D_b", "stop_time/T_c")
# The closed law's numbers kept per setting (scaling.csv's "law ..." columns), one fit a setting, with their
# jackknife errors over realizations ("law ..._se") and its out-of-sample closure of the final depth.
LAW_PARAMETERS = ("F0/(m g)", "(k/m)/(g/D_b)", "D_b/d1", "entry_speed_ratio")


def expected_depth(cfg: Config, max_speed: float) -> float:
    """A guess of the deepest final depth [D_b]: the base's, scaled by the study's measured exponents of
    the density ratio, the friction and D_b/d, and linearly in the impact speed. A wrong guess costs a
    rerun (:func:`deepened`)."""
    return DEPTH_AT_7_VC * max_speed / 7 * power_law_factor(cfg, Config(), DEPTH_EXPONENTS)


def power_law_factor(cfg: Config, base: Config, exponents: dict[str, float]) -> float:
    """prod over the controls of (value in cfg / value in base)^exponent (values floored at 0.05)."""
    here, there = control_values(cfg), control_values(base)
    return math.prod((max(here[name], 0.05) / there[name]) ** b for name, b in exponents.items())


def setting_config(base: Config, control: Control, value: float, max_speed: float, box_rules: bool = True) -> Config:
    """The base with the control at ``value``, in a box wide and deep enough for it, at the drop's time-step
    rule (with ``box_rules``)."""
    if not box_rules:
        return control.apply(base, value)
    with warnings.catch_warnings():  # the time-step warning of the way there: the rule's dt follows
        warnings.filterwarnings("ignore", message=r"solver\.dt = .* grain diameters a step")
        cfg = control.apply(base, value)
        d_b, d = cfg.projectile.diameter, cfg.bed.grain_diameter
        depth = (expected_depth(cfg, max_speed) + DEEPEST_BELOW_MEAN + FLOOR_CLEARANCE_IN_DB) * d_b
        width = max(cfg.bed.width, MIN_WIDTH_IN_DB * d_b)
        fill = max(cfg.bed.fill_depth, math.ceil(depth / d) * d)
        cfg = cfg.replace(bed={"width": round(width, 9), "fill_depth": round(fill, 9)})
    return at_rule_dt(cfg)


def at_rule_dt(cfg: Config) -> Config:
    """``cfg`` with solver.dt shortened to the rule's where a pymunk projectile at TOP_SPEED would move more than
    MAX_STEP_TRAVEL grain diameters a step (:func:`bed2d.solver_rules.rule_dt`); a shorter dt is kept. The bed
    settles at it too (dt is in the bed's key)."""
    dt = rule_dt(cfg.bed, cfg.projectile)
    return cfg.replace(solver={"dt": dt}) if cfg.solver.engine == "pymunk" and cfg.solver.dt > dt else cfg


def box_line(cfg: Config) -> str:
    """--plan's words for a setting's box and solver."""
    return (f"box {cfg.bed.width * 100:.1f} x {cfg.bed.fill_depth * 100:.1f} cm, {cfg.drop_iterations} iterations, "
            f"dt {cfg.solver.dt:.4g} s")


def deepest_reach(cfg: Config, run) -> float:
    """How deep [m] a run's projectile went, failed or not: the pile's whole depth for one that went
    through the floor, else the deepest point of its record (a drop stuck on the floor stops there)."""
    if "floor" in run.status:
        return cfg.bed.fill_depth
    z = np.asarray(run.trajectory.z, dtype=float)
    z = z[np.isfinite(z)]
    return float(max(0.0, -z.min())) if len(z) else 0.0


def deepened(cfg: Config, runs) -> Config | None:
    """The configuration in a pile deep enough for the deepest reach of ``runs`` (every run, the failed
    ones too: those through the floor are the ones that need it) to lie FLOOR_CLEARANCE_IN_DB (plus half a
    D_b of margin) above the floor, or None when it already does."""
    d_b, d = cfg.projectile.diameter, cfg.bed.grain_diameter
    deepest = max((deepest_reach(cfg, r) for r in runs), default=0.0)
    if cfg.bed.fill_depth - deepest >= FLOOR_CLEARANCE_IN_DB * d_b:
        return None
    fill = math.ceil((deepest + (FLOOR_CLEARANCE_IN_DB + 0.5) * d_b) / d) * d
    return cfg.replace(bed={"fill_depth": round(fill, 9)})


def relative_cost(cfg: Config, base: Config) -> float:
    """A drop's cost against the base's: grains^1.31 (docs/performance.md) x the iterations' ratio x steps,
    the steps from the time scale sqrt(D_b/g), the stop time in it (STOP_TIME_EXPONENTS) and the time step."""
    grains = (cfg.bed.width * cfg.bed.fill_depth) / (base.bed.width * base.bed.fill_depth) * \
        (base.bed.grain_diameter / cfg.bed.grain_diameter) ** 2
    steps = power_law_factor(cfg, base, STOP_TIME_EXPONENTS) * math.sqrt(cfg.projectile.diameter / base.projectile.diameter  # times scale with sqrt(D_b/g)
                             * base.bed.gravity / cfg.bed.gravity) * base.solver.dt / cfg.solver.dt
    return grains ** 1.31 * cfg.drop_iterations / base.drop_iterations * steps


def setting_name(control: Control, value: float) -> str:
    return f"{control.name}-{value:g}"


def run_setting(cfg: Config, spec: SweepSpec, out: Path, options: AnalysisOptions | None, box_rules: bool = True,
                **sweep_kwargs) -> tuple[dict, list]:
    """The sweep of one setting (resumable), with ``box_rules`` deepened and run again while a drop (at rest
    or failed) comes too near the floor, at most MAX_DEEPENINGS times: its fitted numbers, SI and
    dimensionless, and its drops at rest. wall_time counts every run; ``deepening_limit`` says that the
    last pile was still too shallow."""
    wall_time, limit_hit = 0.0, False
    for deepenings in range(MAX_DEEPENINGS + 1 if box_rules else 1):
        sweep = run_sweep(cfg, spec, out, **sweep_kwargs)
        every = sweep.runs
        runs = [r for r in every if r.ok]
        wall_time += sum(r.wall_time for r in every if math.isfinite(r.wall_time))
        deeper = deepened(cfg, every) if box_rules else None
        if deeper is None:
            break
        if deepenings == MAX_DEEPENINGS:
            limit_hit = True
            print(f"{out.name}: still nearer than {FLOOR_CLEARANCE_IN_DB:g} D_b to the floor after {MAX_DEEPENINGS} "
                  "deepenings: reported as such")
            break
        print(f"{out.name}: a drop came nearer than {FLOOR_CLEARANCE_IN_DB:g} D_b to the floor; again in a pile "
              f"{deeper.bed.fill_depth * 100:.1f} cm deep")
        cfg = deeper
    d_b, g = cfg.projectile.diameter, cfg.bed.gravity
    row = {"n_drops": len(runs), "n_beds": len({r.config.bed.seed for r in runs}), "n_grains": None,
           "width/D_b": cfg.bed.width / d_b, "fill_depth/D_b": cfg.bed.fill_depth / d_b,
           "iterations": cfg.drop_iterations, "dt": cfg.solver.dt, "layers": grain_layers(cfg.bed),
           "wall_time": wall_time, "deepened": deepenings, "deepening_limit": limit_hit,
           "n_failed": len(every) - len(runs) + len(sweep.failed)}
    if runs:
        row["n_grains"] = runs[0].bed_stats.get("n_grains")
        top = max(r.summary.impact_speed for r in runs)
        at_top = [r.summary for r in runs if math.isclose(r.summary.impact_speed, top, rel_tol=1e-6)]
        depth = np.array([s.final_depth for s in at_top]) / d_b
        stop = np.array([s.stop_time for s in at_top]) / math.sqrt(d_b / g)
        beta = height_exponents(runs)
        row.update({"top_speed/V_c": top / math.sqrt(g * d_b),
                    "final_depth/D_b": float(depth.mean()), "final_depth/D_b_se": standard_error(depth),
                    "stop_time/T_c": float(np.nanmean(stop)), "stop_time/T_c_se": standard_error(stop),
                    "floor_clearance/D_b": float(cfg.bed.fill_depth - max(deepest_reach(cfg, r) for r in every)) / d_b,
                    "beta": float(beta.mean()) if len(beta) else math.nan, "beta_se": standard_error(beta)})
    try:
        res = analyze(runs, options, bed=bed_summary(runs), close=True)
    except AnalysisError as exc:
        row["analysis"] = str(exc)
        return row, runs
    scale = d_b / g
    c, c_se = res.c, res.c_se_realizations
    row.update({"d1/D_b": res.drag_length / d_b, "d1/D_b_se": (c_se / c ** 2 / d_b) if c > 0 else math.nan,
                "(k/m)/(g/D_b)": res.k_over_m * scale, "(k/m)/(g/D_b)_se": res.k_over_m_se_realizations * scale,
                **{key: res.two_d_coefficients.get(key, math.nan) for key in ("C", "kappa")}, "analysis": "ok"})
    for key, se_key in (("C", "d1/D_b_se"), ("kappa", "(k/m)/(g/D_b)_se")):  # same relative errors
        base_key = "d1/D_b" if key == "C" else "(k/m)/(g/D_b)"
        row[f"{key}_se"] = row[key] * row[se_key] / row[base_key] if row[base_key] else math.nan
    closed = res.closure.closures["paper_entry"] if res.closure else None
    law = closed.law.parameters(d_b) if closed else {}
    law_se = closed.parameters_se() if closed else {}
    row.update({f"law {k}": law.get(k, math.nan) for k in LAW_PARAMETERS})
    row.update({f"law {k}_se": law_se.get(k, math.nan) for k in LAW_PARAMETERS})
    out_of_sample = closed.summary()["final_depth_out_of_sample"] if closed else {}
    row.update({f"law closure_out_of_sample_{k}": out_of_sample.get(k, math.nan) for k in ("median", "max")})
    return row, runs


def height_exponents(runs) -> np.ndarray:
    """beta of d ~ H^beta on each bed (Uehara et al. 2003: 1/3 in 3D), H = h + d the total drop distance,
    fitted on log-log axes over the bed's drops from h > 0."""
    by_bed: dict[int, list] = {}
    for r in runs:
        if r.config.drop.height > 0:
            d = r.summary.final_depth
            by_bed.setdefault(r.config.bed.seed, []).append((r.config.drop.height + d, d))
    return np.array([np.polyfit(np.log(H), np.log(d), 1)[0]
                     for H, d in (np.array(p).T for p in by_bed.values() if len(p) >= 3)])


UEHARA = {"friction": -1.0, "density": 0.5, "beta": 1 / 3}
"""The 3D depth scaling d/D_b ~ (1/mu) (rho_b/rho_g)^(1/2) (H/D_b)^(1/3) (Uehara et al. 2003) as exponents."""


def control_values(cfg: Config) -> dict[str, float]:
    """Each control's value in a configuration."""
    return {"size": cfg.projectile.diameter / cfg.bed.grain_diameter,
            "density": cfg.projectile.density / cfg.bed.grain_density,
            "friction": cfg.bed.friction, "gravity": cfg.bed.gravity / G}


def collapse_points(runs, exps: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The drops from h > 0 as x = prod(control^exponent) (H/D_b)^beta and d/D_b, H = h + d."""
    runs = [r for r in runs if r.config.drop.height > 0]
    d_b = runs[0].config.projectile.diameter
    scale = math.prod(v ** exps.get(name, 0.0) for name, v in control_values(runs[0].config).items())
    d = np.array([r.summary.final_depth for r in runs])
    H = np.array([r.config.drop.height for r in runs]) + d
    return scale * (H / d_b) ** exps["beta"], d / d_b


def collapse_scatter(points: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """How far the settings' drops lie from one curve: the rms of log(d/D_b) about one straight line
    in log x, over every drop."""
    x, y = (np.log(np.concatenate(a)) for a in zip(*points))
    return float(np.sqrt(np.mean((y - np.polyval(np.polyfit(x, y, 1), x)) ** 2)))


def two_d_depth_exponents(rows: list[dict], fits: list[dict]) -> dict[str, float]:
    """The 2D counterpart of UEHARA: the fitted exponents of the final depth on each control and the
    median of the settings' beta."""
    symbols = {c.symbol: name for name, c in CONTROLS.items()}
    exps = {symbols[f["control"]]: f["exponent"] for f in fits
            if f["quantity"] == "final_depth/D_b" and math.isfinite(f["exponent"])}
    exps["beta"] = float(np.nanmedian([r.get("beta", math.nan) for r in rows]))
    return exps


@dataclass(frozen=True)
class PowerLaw:
    """y = A x^b fitted on log-log axes, weighted by each point's relative error."""

    exponent: float
    ci95: tuple[float, float]
    n_settings: int
    n_drops: int
    prefactor: float = math.nan  # A, in the units of y


def fit_power_law(x, y, y_se, n_drops: int, error_dof: int | None = None) -> PowerLaw | None:
    """Weighted least squares of log y on log x, None below 3 usable settings.

    The 95 % interval is Student's t: on ``error_dof`` degrees of freedom (beds - 1: what each setting's
    standard error rests on) while the settings lie about the line within their errors; where they
    scatter beyond them (reduced chi^2 > 1), or carry none, the errors are scaled to the scatter and t
    is on settings - 2. On 3 settings of 4 beds it holds the true exponent about 98 % of the time
    (tests/test_scaling.py)."""
    x, y, se = (np.asarray(a, dtype=float) for a in (x, y, y_se))
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 3:
        return None
    lx, ly = np.log(x[ok]), np.log(y[ok])
    sigma = se[ok] / y[ok]
    known = bool(np.isfinite(sigma).all() and (sigma > 0).all())
    w = 1 / sigma ** 2 if known else np.ones(ok.sum())
    design = np.column_stack([np.ones_like(lx), lx])
    cov = np.linalg.inv(design.T @ (design * w[:, None]))
    coef = cov @ design.T @ (w * ly)
    dof = int(ok.sum()) - 2
    reduced = float(np.sum(w * (ly - design @ coef) ** 2)) / dof
    if known and reduced <= 1:
        scale, t_dof = 1.0, error_dof or dof
    else:
        scale, t_dof = reduced, dof
    half = stats.t.ppf(0.975, t_dof) * math.sqrt(cov[1, 1] * scale)
    b = float(coef[1])
    return PowerLaw(b, (b - half, b + half), int(ok.sum()), n_drops, float(np.exp(coef[0])))


def exponents(rows: list[dict]) -> list[dict]:
    """Power laws of every quantity against each control, beside the 3D claim where there is one."""
    out = []
    for name, control in CONTROLS.items():
        mine = [r for r in rows if r["control"] == name]
        if not mine:
            continue
        for q in QUANTITIES:
            fit = fit_power_law([r["value"] for r in mine], [r.get(q, math.nan) for r in mine],
                                [r.get(f"{q}_se", math.nan) for r in mine], sum(r["n_drops"] for r in mine),
                                error_dof=min(r["n_beds"] for r in mine) - 1)
            claim = control.three_d.get(q)
            out.append({"control": control.symbol, "quantity": q,
                        "exponent": fit.exponent if fit else math.nan,
                        "prefactor": fit.prefactor if fit else math.nan,
                        "ci95_low": fit.ci95[0] if fit else math.nan, "ci95_high": fit.ci95[1] if fit else math.nan,
                        "settings": fit.n_settings if fit else len(mine), "drops": sum(r["n_drops"] for r in mine),
                        "3d_exponent": claim[0] if claim else math.nan, "3d_claim": claim[1] if claim else ""})
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_write(path) as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def read_rows(path: Path) -> list[dict]:
    """The rows of a CSV written by write_csv, numbers as numbers (empty cells left out)."""
    def value(text: str):
        for kind in (int, float):
            try:
                return kind(text)
            except ValueError:
                pass
        return {"True": True, "False": False}.get(text, text)
    with path.open() as fh:
        return [{k: value(v) for k, v in r.items() if v != ""} for r in csv.DictReader(fh)]


def check_controls(names) -> list[Control]:
    """The controls asked for, or a one-line error naming the unknown or unsupported one."""
    out = []
    for name in names:
        if name not in CONTROLS:
            raise ConfigError(f"--controls {name}: unknown (known: {', '.join(CONTROLS)})")
        out.append(CONTROLS[name])
    return out
