"""The resolution study's parts (experiments/studies/resolution/run.py): the settings, the solver arms on the finest
setting's own beds, and each quantity's limit as the grains get finer.

Two families, each in units of D_b and sqrt(D_b/g):

* ``grains``: D_b fixed (the default's 16 mm), the grains finer: d = D_b / (D_b/d);
* ``size``: the grains fixed (the default's 2 mm), the projectile larger (the scaling study's size control).

Rigid grains have no length of their own, so the two families differ only where the simulation has an
absolute scale: the time step, the overlap relaxation time, the settling and rest speeds, the box's
default size. Where they agree, the trend is one of D_b/d alone.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import optimize, stats

from scaling.study import CONTROLS, QUANTITIES, Control, box_line, fit_power_law, read_rows, relative_cost

from bed2d import Config
from bed2d.analysis import paired_depth_changes
from bed2d.execution.sweep import RUNS_DIR, SweepSpec, heights_for_speeds, run_key, run_sweep
from bed2d.sim.cache import share_beds
from bed2d.spec import ConfigError


def _grains(cfg: Config, x: float) -> Config:
    return cfg.replace(bed={"grain_diameter": round(cfg.projectile.diameter / x, 9)})


GRAINS = Control("grains", "D_b/d", (5.0, 8.0, 12.0, 16.0, 24.0), (2.5, 3.0, 3.5, 4.0), _grains, {
    "final_depth/D_b": (0.0, "Uehara et al. 2003 (3D): the depth does not depend on the grain size"),
    "(k/m)/(g/D_b)": (0.0, "Seguin et al. 2011 (2D): the quasi-static drag depends only weakly on it")})
SIZE = replace(CONTROLS["size"], values=(5.0, 12.0), quick_values=(2.5,))
FAMILIES = (GRAINS, SIZE)
LIMIT_QUANTITIES = (*QUANTITIES, "law F0/(m g)", "law D_b/d1")
ARMS = {"iterations-x2": lambda cfg: cfg.replace(solver={"iterations": 2 * cfg.drop_iterations}),
        "dt-half": lambda cfg: cfg.replace(solver={"dt": cfg.solver.dt / 2})}
"""The solver against physics: the finest setting's drops again on its very same beds."""
ARMS_CSV = "resolution_arms.csv"
"""The arms' paired changes, beside resolution.csv."""
ARM_COST = 2
"""An arm's drop against the rule's: about twice the cost (twice the iterations, or twice the steps)."""
DEFAULT_DROP_SECONDS = 30.0
"""One core's wall time [s] of a default drop on pymunk, two drops at a time on 2 cores: the scaling study's
rho_b/rho_g = 3 drops took 38 s in a 7.6 cm pile at 70 iterations (docs/scaling.md), 30 s scaled to the
default's 7.2 cm and 60."""


def check_arguments(grains, sizes, merge: Path | None) -> None:
    """One-line errors (ConfigError) for the arguments no configuration rule covers."""
    if any(r <= 1 for r in (*grains, *sizes)):
        raise ConfigError(f"--ratios/--sizes {' '.join(f'{r:g}' for r in (*grains, *sizes))}: each must be > 1")
    if merge and not (merge / "resolution.csv").is_file():
        raise ConfigError(f"--merge {merge}: must hold resolution.csv")


def arm_spec(spec: SweepSpec, cfg: Config) -> SweepSpec:
    """The arms' drops: every other impact speed of ``spec`` from the first above 0 (of 6 from 0 to 7
    sqrt(g D_b): 1.4, 4.2 and 7), on every bed."""
    heights = heights_for_speeds(cfg.projectile.diameter, spec.max_speed, spec.speeds, cfg.bed.gravity)
    return SweepSpec(seeds=spec.seeds, heights=tuple(heights[1::2]))


P_RANGE = (0.1, 6.0)
"""The saturating form's exponent p is kept in this range (a p at its edge: the settings do not pin it)."""


def fit_saturating(x, y, se, p: float | None = None) -> dict | None:
    """y = y_inf + A x^p on x = d/D_b (y_inf the continuum limit), weighted by each setting's standard error;
    with ``p`` given, p held there (a linear fit: p = 1 is a correction linear in d/D_b, the excluded-layer
    kind). None when the settings do not outnumber the free parameters or the fit does not converge.

    The 95 % interval of y_inf is Student's t on settings - free parameters, the errors scaled up to the
    settings' scatter about the curve where it exceeds them (reduced chi^2 > 1)."""
    x, y, se = (np.asarray(a, dtype=float) for a in (x, y, se))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(se) & (se > 0) & (x > 0)
    n_free = 3 if p is None else 2
    if ok.sum() < n_free + 1:
        return None
    x, y, se = x[ok], y[ok], se[ok]
    if p is None:
        order = np.argsort(x)
        p0 = (y[order[0]], (y[order[-1]] - y[order[0]]) / x[order[-1]], 1.0)
        try:
            (y_inf, a, p), cov = optimize.curve_fit(
                lambda x, y_inf, a, p: y_inf + a * x ** p, x, y, p0=p0, sigma=se, absolute_sigma=True, maxfev=20000,
                bounds=([-np.inf, -np.inf, P_RANGE[0]], [np.inf, np.inf, P_RANGE[1]]))
        except (RuntimeError, ValueError):
            return None
    else:
        design = np.column_stack([np.ones_like(x), x ** p]) / se[:, None]
        (y_inf, a), *_ = np.linalg.lstsq(design, y / se, rcond=None)
        cov = np.linalg.inv(design.T @ design)
    dof = len(x) - n_free
    reduced = float(np.sum(((y - (y_inf + a * x ** p)) / se) ** 2)) / dof
    half = stats.t.ppf(0.975, dof) * math.sqrt(cov[0, 0] * max(1.0, reduced))
    if not math.isfinite(half):
        return None
    return {"y_inf": float(y_inf), "ci95": (float(y_inf - half), float(y_inf + half)), "A": float(a), "p": float(p),
            "reduced_chi2": reduced}


def limits(rows: list[dict], default_ratio: float) -> list[dict]:
    """Each quantity against D_b/d in the grains family: a power law, the saturating form's continuum value
    and how far the default (its D_b/d: 8) lies from it, and the size family's power law beside them."""
    out = []
    for q in LIMIT_QUANTITIES:
        row = {"quantity": q}
        for family in FAMILIES:
            # the base (the default's D_b/d) is one configuration in both families: the grains' run holds it
            mine = sorted((r for r in rows if r["family"] == family.name or (
                r["family"] == GRAINS.name and math.isclose(r["value"], default_ratio))), key=lambda r: r["value"])
            ratio = [r["value"] for r in mine]
            y, se = [r.get(q, math.nan) for r in mine], [r.get(f"{q}_se", math.nan) for r in mine]
            law = fit_power_law(ratio, y, se, sum(r["n_drops"] for r in mine),
                                error_dof=min((r["n_beds"] for r in mine), default=2) - 1)
            row[f"{family.name} exponent"] = law.exponent if law else math.nan
            row[f"{family.name} exponent_ci95_low"], row[f"{family.name} exponent_ci95_high"] = (
                (float(law.ci95[0]), float(law.ci95[1])) if law else (math.nan, math.nan))
            if family is not GRAINS:
                continue
            sat = fit_saturating(1 / np.asarray(ratio), y, se)
            row["y_inf"] = sat["y_inf"] if sat else math.nan
            row["y_inf_ci95_low"], row["y_inf_ci95_high"] = sat["ci95"] if sat else (math.nan, math.nan)
            row["p"], row["reduced_chi2"] = (sat["p"], sat["reduced_chi2"]) if sat else (math.nan, math.nan)
            at_default = [v for v, r in zip(y, ratio) if math.isclose(r, default_ratio)]
            row["default"] = at_default[0] if at_default else math.nan
            row["default_from_limit"] = row["default"] / row["y_inf"] - 1 if sat and row["y_inf"] else math.nan
            line = fit_saturating(1 / np.asarray(ratio), y, se, p=1.0)
            row["y_inf p=1"] = line["y_inf"] if line else math.nan
            row["y_inf p=1_ci95_low"], row["y_inf p=1_ci95_high"] = line["ci95"] if line else (math.nan, math.nan)
            row["reduced_chi2 p=1"] = line["reduced_chi2"] if line else math.nan
            row["default_from_limit p=1"] = row["default"] / line["y_inf"] - 1 if line and line["y_inf"] else math.nan
        out.append(row)
    return out


def plan_line(name: str, cfg: Config, spec: SweepSpec, arms: int, stored: Path | None) -> tuple[str, float]:
    """--plan's line for one setting, and its cost in default drops (its ``arms`` solver arms' too)."""
    n = len(spec.configs(cfg))
    cost = relative_cost(cfg, Config()) * n
    arm_cost = cost * ARM_COST * arms * len(arm_spec(spec, cfg).configs(cfg)) / n
    return (f"{name}: {cfg.bed.grain_diameter * 1e3:.3g} mm grains, {box_line(cfg)}, {n} drops, about "
            f"{cost:.3g} default drops" + (f", its solver arms {arm_cost:.3g} more" if arms else "")
            + (f" (stored in {stored})" if stored else "")), cost + arm_cost


def stored_in(cfg: Config, spec: SweepSpec, folders) -> Path | None:
    """The first sweep folder of ``folders`` (another study's, e.g. the scaling study's size-12) that already
    holds every drop of ``cfg`` x ``spec``: the setting resumes there and computes nothing it has."""
    keys = [run_key(c) for c in spec.configs(cfg)]
    return next((f for f in folders if all((f / RUNS_DIR / k).is_dir() for k in keys)), None)


def run_arms(setting: str, runs, spec: SweepSpec, out: Path, arms=tuple(ARMS), **sweep_kwargs) -> list[dict]:
    """Each arm of ``arms`` (names in ARMS) on the very beds of ``runs`` (one setting's drops at the rule's
    settings), at the speeds of :func:`arm_spec`: the paired change of the final depth at each speed."""
    swept = runs[0].config   # the setting as its sweep ran, deepened or not (the sweep sets seed and height)
    rows, spec = [], arm_spec(spec, swept)
    for arm in arms:
        cfg = ARMS[arm](swept)
        beds = out / "beds" / f"{setting}-{arm}"
        share_beds(spec.configs(cfg), swept.solver, beds)
        sweep = run_sweep(cfg, spec, out / f"{setting}-{arm}", cache_dir=beds, **sweep_kwargs)
        paired = paired_depth_changes([r for r in sweep.runs if r.ok], runs)
        rows += [{"setting": setting, "arm": arm, "speed/V_c": v, "change": m, "change_se": se, "n_beds": n}
                 for v, (m, se, n) in paired["by_speed"].items()]
    return rows


def kept(earlier: Path, settings, arms) -> tuple[list[dict], list[dict]]:
    """``earlier``'s rows (a folder's resolution.csv and resolution_arms.csv, if any) but those of the
    ``settings`` ((family, D_b/d) pairs) and ``arms`` ((setting, arm) pairs) about to run again: settings run
    at different times, one table. Read before the run, so that --merge and --out may name one folder."""
    runs_again, arms_again = {(family, float(value)) for family, value in settings}, set(arms)
    rows = [r for r in read_rows(earlier / "resolution.csv") if (r["family"], float(r["value"])) not in runs_again]
    old_arms = read_rows(earlier / ARMS_CSV) if (earlier / ARMS_CSV).is_file() else []
    return rows, [a for a in old_arms if (a["setting"], a["arm"]) not in arms_again]


def in_order(rows: list[dict]) -> list[dict]:
    """The settings' rows family by family (FAMILIES' order), each in order of D_b/d."""
    order = [f.name for f in FAMILIES]
    return sorted(rows, key=lambda r: (order.index(r["family"]), float(r["value"])))
