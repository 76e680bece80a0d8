"""The physics trends of Katsuragi & Durian (2007) as pass/fail checks on a force-law analysis.

``bed2d check`` and the trend suite in tests/ both run :func:`check_trends` on
a set of drops over impact speeds. Each check says what it measured and the rule
it applied, so a failure reads as physics, not as a bare assertion:

(a) final depth rises with drop height (mean over bed realizations at each height);
(b) t_stop at the fastest impact is below t_stop at the slowest moving impact,
    and the fast half of the impacts spreads by less than FAST_SPREAD_MAX;
(c) at each fixed depth the v^2 coefficient is positive and agrees with the
    joint 1/d1 (within per_depth_sigmas(n) errors for n depths, or
    PER_DEPTH_REL_TOL), and the mean coefficient of the deeper half of the
    depths over that of the shallower half is within DRIFT_TOL of 1 or not
    resolved from 1 (its 95 % interval contains 1). Each depth's error is the wider of the
    bootstrap over drops and, with 3 or more bed realizations, over whole realizations (drops
    on one bed share its packing); the drift's interval follows from them (Fieller);
(d) the friction term rises with depth: k/m > 0, its 95 % interval excludes 0;
(e) the acceleration jump at stoppage grows with final depth (slope more than
    JUMP_SLOPE_SIGMAS standard errors above 0);
(f) final depth against |v0| is a line with R^2 >= DEPTH_SPEED_R2_MIN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .analysis import widest_error
from .spec import G

FAST_SPREAD_MAX = 0.15
PER_DEPTH_FALSE_ALARM = 0.05
"""At most this chance that check (c)'s per-depth rule fails a set on which one d1 holds at every depth."""
PER_DEPTH_REL_TOL = 0.25
DRIFT_TOL = 0.25
JUMP_SLOPE_SIGMAS = 2.0
DEPTH_SPEED_R2_MIN = 0.95


@dataclass(frozen=True)
class Trend:
    label: str      # "(a)" ... "(f)", or "runs"
    name: str       # what is checked, in words
    passed: bool
    measured: str   # the numbers, with units
    rule: str       # what had to hold

    def __str__(self) -> str:
        return f"{self.label} {self.name}: {'PASS' if self.passed else 'FAIL'}: {self.measured}; rule: {self.rule}"


def check_trends(j: dict, n_runs: int | None = None, failed: int = 0) -> list[Trend]:
    """The trend checks on ``j``, the analysis as :meth:`ForceLawResult.to_json` gives it.

    n_runs, failed: how many drops the set had and how many failed; a failed drop fails the "runs" check.
    """
    D, tc = j["projectile_diameter"], j["T_c"]
    per = j["per_drop"]
    h, depth = np.array(per["height"]), np.array(per["final_depth"])
    v0, t_stop, jump = np.array(per["impact_speed"]), np.array(per["stop_time"]), np.array(per["accel_jump"])
    out = []
    n = n_runs if n_runs is not None else j["n_drops"]
    out.append(Trend("runs", "every drop came to rest", failed == 0 and j["n_drops"] == n,
                     f"{j['n_drops']} of {n} drops at rest, {failed} failed", "all drops at rest, none failed"))

    heights = np.unique(h)
    mean_depth = np.array([depth[h == x].mean() for x in heights])
    rises = bool(len(heights) >= 2 and np.all(np.diff(mean_depth) > 0))
    out.append(Trend("(a)", "final depth rises with drop height", rises,
                     "mean d/D_b by height: " + ", ".join(f"{d / D:.3f}" for d in mean_depth),
                     "strictly increasing"))

    moving = heights[heights > 0]
    t_fast = float(np.nanmean(t_stop[h == moving.max()])) if len(moving) else math.nan
    t_slow = float(np.nanmean(t_stop[h == moving.min()])) if len(moving) else math.nan
    spread = j["stop_time"]["fast_rel_spread"]
    out.append(Trend("(b)", "stop time: fast impacts stop sooner, and alike",
                     bool(t_fast < t_slow and spread < FAST_SPREAD_MAX),
                     f"t_stop fastest {t_fast / tc:.2f} T_c, slowest moving {t_slow / tc:.2f} T_c; "
                     f"fast-half spread {spread:.1%}",
                     f"fastest < slowest, spread < {FAST_SPREAD_MAX:.0%}"))

    c = j["drag"]["c"]
    c_std = widest_error(j["drag"].get("c_std"), j["drag"].get("c_se_realizations"), empty=0.0)
    rows, ok = [], True
    fitted = [p for p in j["fixed_depths"] if p["c_alone"] is not None and math.isfinite(p["c_alone"])]
    sigmas = per_depth_sigmas(len(fitted))
    for p in fitted:
        ci, sigma = p["c_alone"], widest_error(p.get("c_alone_std"), p.get("c_alone_std_realizations"), empty=0.0)
        tol = max(sigmas * math.hypot(sigma, c_std), PER_DEPTH_REL_TOL * abs(c))
        agree = ci > 0 and abs(ci - c) <= tol
        ok &= agree
        rows.append(f"{abs(p['depth/D_b']):.2f} D_b: {ci * D:.2f}±{sigma * D:.2f}{'' if agree else ' (x)'}")
    drift, (d_lo, d_hi) = j["drag"].get("depth_drift", math.nan), _drift_interval(j["drag"])
    no_drift = abs(drift - 1) <= DRIFT_TOL or d_lo <= 1 <= d_hi
    out.append(Trend("(c)", "v^2 coefficient positive and the same at each depth", bool(ok and rows and no_drift),
                     f"D_b/d1 joint {c * D:.2f}; by depth " + ", ".join(rows) + _drift_text(j["drag"])
                     + _scatter_text(j["drag"]),
                     f"each > 0 and within max({sigmas:.2f} sigma, {PER_DEPTH_REL_TOL:.0%}) of the joint value "
                     f"({sigmas:.2f} sigma: {PER_DEPTH_FALSE_ALARM:.0%} false alarms over {len(fitted)} depths); "
                     f"deep/shallow within {DRIFT_TOL:.0%} of 1 or its interval containing 1"))

    k, (k_lo, _) = j["friction"]["k_over_m"], j["friction"]["k_over_m_ci95"]
    out.append(Trend("(d)", "friction rises with depth (k > 0)", bool(k > 0 and k_lo is not None and k_lo > 0),
                     f"(k/m)/(g/D_b) = {k * D / G:.3f}, 95 % interval from {k_lo * D / G:.3f}"
                     if k_lo is not None else f"(k/m) = {k:.3g} s^-2, no interval",
                     "k > 0 and the 95 % interval excludes 0"))

    good = np.isfinite(depth) & np.isfinite(jump)
    if good.sum() >= 3:
        fit = stats.linregress(depth[good], jump[good])
        slope, se, r2 = fit.slope, fit.stderr, fit.rvalue**2
    else:
        slope = se = r2 = math.nan
    out.append(Trend("(e)", "acceleration jump at stoppage grows with final depth",
                     bool(slope - JUMP_SLOPE_SIGMAS * se > 0),
                     f"slope {slope:.4g} ± {se:.2g} s^-2 (R^2 {r2:.2f}; the law expects k/m = {k:.4g})",
                     f"slope > {JUMP_SLOPE_SIGMAS:g} standard errors above 0"))

    r2v = j["depth_vs_speed"]["r2"]
    out.append(Trend("(f)", "final depth is linear in impact speed", bool(r2v >= DEPTH_SPEED_R2_MIN),
                     f"R^2 {r2v:.3f}, d0 = {j['depth_vs_speed']['d0/D_b']:.3f} D_b, "
                     f"alpha = {j['depth_vs_speed']['alpha/T_c']:.3f} T_c",
                     f"R^2 >= {DEPTH_SPEED_R2_MIN}"))
    return out


def per_depth_sigmas(n_depths: int) -> float:
    """Errors within which each of n_depths coefficients must lie, so that all of them together fail
    a set where one d1 holds with chance PER_DEPTH_FALSE_ALARM (Bonferroni; 2.50 for 4 depths).

    2 sigma at each of 4 depths failed 13.5 % of synthetic sets on which the law holds exactly
    (experiments/check_null.py, docs/validation.md 1h).
    """
    return float(stats.norm.isf(PER_DEPTH_FALSE_ALARM / (2 * max(1, n_depths))))


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _drift_interval(drag: dict) -> tuple[float, float]:
    """The drift's 95 % interval, NaN where it has none."""
    ci = drag.get("depth_drift_ci95")
    return tuple(ci) if ci and all(_finite(x) for x in ci) else (math.nan, math.nan)


def _drift_text(drag: dict) -> str:
    r, ci = drag.get("depth_drift"), _drift_interval(drag)
    if r is None or not math.isfinite(r):
        return ""
    ci_text = f" [95 %: {ci[0]:.2f}, {ci[1]:.2f}]" if all(math.isfinite(x) for x in ci) else ""
    return f"; deep/shallow half {r:.2f}{ci_text}"


def _scatter_text(drag: dict) -> str:
    """The depths' spread beyond their errors, relative to the joint coefficient (reported, not judged)."""
    sc, c = drag.get("depth_scatter"), drag["c"]
    if not sc or not _finite(sc["tau"]) or c <= 0:
        return ""
    lo, hi = sc["tau_ci95"]
    return (f"; chi^2 about one value {sc['chi2']:.1f}/{sc['dof']} (p {sc['p']:.2g}), "
            f"spread beyond errors {sc['tau'] / c:.0%} of the joint [95 %: {lo / c:.0%}, {hi / c:.0%}]")


def format_table(trends: list[Trend]) -> str:
    """A plain-text pass/fail table."""
    width = max(len(t.name) for t in trends)
    lines = [f"{'':<5} {'trend':<{width}}  result  measured (rule)"]
    for t in trends:
        lines.append(f"{t.label:<5} {t.name:<{width}}  {'PASS' if t.passed else 'FAIL':<6}  {t.measured}  ({t.rule})")
    n_fail = sum(not t.passed for t in trends)
    lines.append(f"{len(trends) - n_fail} of {len(trends)} passed" + (f"; {n_fail} FAILED" if n_fail else ""))
    return "\n".join(lines)
