"""The physics trends of Katsuragi & Durian (2007) as pass/fail checks on a force-law analysis.

``bed2d check`` and the trend suite in tests/ both run :func:`check_trends` on
a set of drops over impact speeds. Each check says what it measured and the rule
it applied, so a failure reads as physics, not as a bare assertion:

(a) final depth rises with drop height (mean over bed realizations at each height);
(b) t_stop at the fastest impact is below t_stop at the slowest moving impact,
    and the fast half of the impacts spreads by less than FAST_SPREAD_MAX;
(c) the v^2 drag exists and no depth contradicts it: the joint coefficient's
    95 % interval excludes 0 (the wider of the bootstrap over drops and, with 3
    or more bed realizations, the t interval over their separate fits: drops on
    one bed share its packing), and no fixed depth's 95 % interval lies wholly
    below 0. The depth profile of the coefficient, its drift (deep half over
    shallow half, Fieller interval) and its scatter are reported beside it, a
    measured 2D result rather than a verdict;
(d) the friction term rises with depth: k/m > 0, its 95 % interval excludes 0;
(e) the acceleration jump at stoppage grows with final depth (slope more than
    JUMP_SLOPE_SIGMAS standard errors above 0);
(f) final depth against |v0| is a line with R^2 >= DEPTH_SPEED_R2_MIN;
(g) with ``bed2d check --scaling`` only: the scaling study's density result (docs/scaling.md), the
    final depth grows as a power b > 0 of the projectile's density, the same beds and heights dropped
    on by a projectile DENSITY_SCALING_FACTOR times as dense;
(h) with ``bed2d check --packing`` only: the packing study's result (docs/packing.md), a denser bed stops
    the projectile shallower: the same seeds' beds poured at DENSE_POUR_FRICTION, the same heights;
(i) with ``bed2d check --shapes`` only: the shape study's result (docs/shapes.md), a sharper nose goes
    deeper at equal mass per width: a nose of NOSE_HALF_ANGLE degrees, rotation fixed, against the
    configured disk on the same beds from the check's SHAPE_HEIGHTS highest heights;
(j) with ``bed2d check --intrusion`` only: the driven-intrusion study's result (docs/intrusion.md), the
    force at constant speed grows with speed: the disk driven at each of INTRUSION_SPEEDS into the same
    beds, its mean force from INTRUSION_WINDOW[0] to INTRUSION_WINDOW[1] D_b larger at each faster speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .fixed_depths import DepthScatter, depth_drift, depth_drift_interval, widest_error
from .resampling import MIN_REALIZATIONS, standard_error
from .result import DepthCoefficient, ForceLawResult

FAST_SPREAD_MAX = 0.15
Z95 = float(stats.norm.isf(0.025))
"""Half-width of a two-sided 95 % interval in standard errors."""
JUMP_SLOPE_SIGMAS = 2.0
DEPTH_SPEED_R2_MIN = 0.95
DENSITY_SCALING_FACTOR = 0.5
"""``bed2d check --scaling`` drops a projectile this many times as dense as the configured one."""
NOSE_HALF_ANGLE = 30.0
SHAPE_HEIGHTS = 2
"""``bed2d check --shapes`` drops a nose of NOSE_HALF_ANGLE degrees from the check's SHAPE_HEIGHTS highest heights."""
NOSE_TREND = f"a sharper nose goes deeper: a {NOSE_HALF_ANGLE:g}-degree nose against the disk, at equal m/W"
INTRUSION_SPEEDS = (0.4, 1.6, 7.0)
"""``bed2d check --intrusion`` drives the disk at these speeds [sqrt(g D_b)]: on 4 beds every one of them
has more force than the one before, bed by bed (docs/intrusion.md)."""
INTRUSION_WINDOW = (0.5, 1.5)
"""The depths [D_b] over which it averages the force: past the entry's peak (halved by 0.3 D_b at 7 V_c)."""
INTRUSION_TREND = "the force at constant speed grows with speed"
DENSE_POUR_FRICTION = 0.0
"""``bed2d check --packing`` pours the same seeds' beds at this friction, then restores the configured one:
the densest of the protocols (on the default 0.843 under the impact point against 0.803)."""


@dataclass(frozen=True)
class Trend:
    label: str      # "(a)" ... "(i)", "runs" or "analysis"
    name: str       # what is checked, in words
    passed: bool
    measured: str   # the numbers, with units
    rule: str       # what had to hold

    def __str__(self) -> str:
        return f"{self.label} {self.name}: {'PASS' if self.passed else 'FAIL'}: {self.measured}; rule: {self.rule}"


def check_trends(res: ForceLawResult, n_runs: int | None = None, failed: int = 0) -> list[Trend]:
    """The trend checks on the analysis ``res``.

    n_runs, failed: how many drops the set had and how many failed; a failed drop fails the "runs" check.
    """
    D, tc = res.diameter, res.T_c
    h, depth = res.per_drop("height"), res.per_drop("final_depth")
    t_stop, jump = res.per_drop("stop_time"), res.per_drop("accel_jump")
    n_drops = len(res.drops)
    out = []
    n = n_runs if n_runs is not None else n_drops
    out.append(Trend("runs", "every drop came to rest", failed == 0 and n_drops == n,
                     f"{n_drops} of {n} drops at rest, {failed} failed", "all drops at rest, none failed"))

    heights = np.unique(h)
    mean_depth = np.array([depth[h == x].mean() for x in heights])
    rises = bool(len(heights) >= 2 and np.all(np.diff(mean_depth) > 0))
    out.append(Trend("(a)", "final depth rises with drop height", rises,
                     "mean d/D_b by height: " + ", ".join(f"{d / D:.3f}" for d in mean_depth),
                     "strictly increasing"))

    moving = heights[heights > 0]
    t_fast = float(np.nanmean(t_stop[h == moving.max()])) if len(moving) else math.nan
    t_slow = float(np.nanmean(t_stop[h == moving.min()])) if len(moving) else math.nan
    spread = res.laws.stop_time.fast_rel_spread
    out.append(Trend("(b)", "stop time: fast impacts stop sooner, and alike",
                     bool(t_fast < t_slow and spread < FAST_SPREAD_MAX),
                     f"t_stop fastest {t_fast / tc:.2f} T_c, slowest moving {t_slow / tc:.2f} T_c; "
                     f"fast-half spread {spread:.1%}",
                     f"fastest < slowest, spread < {FAST_SPREAD_MAX:.0%}"))

    out.append(drag_exists_at_every_depth(res))

    k, (k_lo, _) = res.k_over_m, res.k_over_m_ci95
    out.append(Trend("(d)", "friction rises with depth (k > 0)", bool(k > 0 and k_lo > 0),
                     f"(k/m)/(g/D_b) = {k * D / res.gravity:.3f}, 95 % interval from {k_lo * D / res.gravity:.3f}"
                     if math.isfinite(k_lo) else f"(k/m) = {k:.3g} s^-2, no interval",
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

    line = res.laws.depth_vs_speed
    out.append(Trend("(f)", "final depth is linear in impact speed", bool(line.r2 >= DEPTH_SPEED_R2_MIN),
                     f"R^2 {line.r2:.3f}, d0 = {line.intercept / D:.3f} D_b, alpha = {line.slope / tc:.3f} T_c",
                     f"R^2 >= {DEPTH_SPEED_R2_MIN}"))
    return out


def paired_log_ratio(base, other) -> tuple[float, float, int]:
    """log(d_other / d) of paired drops, averaged on each bed, then over the beds: (mean, half-width of its
    95 % interval, Student's t over the beds; number of beds).

    base, other: (seed, height [m], final depth [m], ...) of every drop of two arms on the same seeds from
    the same heights; pairs from h > 0 where both went in count.
    """
    other_depth = {(seed, round(h, 12)): d for seed, h, d, *_ in other}
    by_bed: dict[int, list[float]] = {}
    for seed, h, d, *_ in base:
        d_other = other_depth.get((seed, round(h, 12)), math.nan)
        if h > 0 and d > 0 and d_other > 0:
            by_bed.setdefault(seed, []).append(math.log(d_other / d))
    r = np.array([np.mean(v) for v in by_bed.values()])
    if len(r) >= 2:
        return float(r.mean()), float(stats.t.isf(0.025, len(r) - 1) * standard_error(r)), len(r)
    return (float(r.mean()) if len(r) else math.nan), math.nan, len(r)


def _ratio_text(mean: float, half: float) -> str:
    return f"{math.exp(mean):.2f} [95 %: {math.exp(mean - half):.2f}, {math.exp(mean + half):.2f}]"


def depth_grows_with_density(heavy, light, density_ratio: float) -> Trend:
    """Check (g): d ~ rho_b^b with b > 0, from paired drops.

    heavy, light: (seed, height [m], final depth [m]) of every drop of the configured projectile and
    of one ``density_ratio`` (> 1) times lighter, on the same beds from the same heights. b is
    log(d / d_light) / log(density_ratio) of each pair from h > 0, averaged on each bed; its 95 %
    interval is Student's t over the beds.
    """
    log_ratio, log_half, n = paired_log_ratio(light, heavy)
    mean, half = log_ratio / math.log(density_ratio), log_half / math.log(density_ratio)
    return Trend("(g)", "a denser projectile goes deeper: d ~ rho_b^b, b > 0", bool(mean - half > 0),
                 f"b = {mean:.2f} [95 %: {mean - half:.2f}, {mean + half:.2f}] over {n} beds, "
                 f"against a projectile {density_ratio:g} times lighter",
                 "b's 95 % interval (t over beds) excludes 0")


def denser_bed_stops_shallower(loose, dense) -> Trend:
    """Check (h): a denser bed stops the projectile shallower, from paired drops.

    loose, dense: (seed, height [m], final depth [m], packing under the impact point) of every drop on the
    configured beds and on the same seeds' denser beds, from the same heights. log(d_dense / d) of each
    pair from h > 0 is averaged on each bed; its 95 % interval is Student's t over the beds, and the
    dense beds must be denser.
    """
    mean, half, n = paired_log_ratio(loose, dense)
    phi_loose, phi_dense = (float(np.mean([p for *_, p in drops])) if drops else math.nan for drops in (loose, dense))
    return Trend("(h)", "a denser bed stops the projectile shallower", bool(mean + half < 0 and phi_dense > phi_loose),
                 f"d_dense/d = {_ratio_text(mean, half)} over {n} beds, area fraction under the impact point "
                 f"{phi_dense:.3f} against {phi_loose:.3f}",
                 "the ratio's 95 % interval (t over beds) lies below 1, on denser beds")


def sharper_nose_goes_deeper(disk, nose) -> Trend:
    """Check (i): a nose of NOSE_HALF_ANGLE degrees goes deeper than the disk of its width and mass, from
    paired drops: (seed, height [m], final depth [m]) of each on the same beds from the same heights."""
    mean, half, n = paired_log_ratio(disk, nose)
    return Trend("(i)", NOSE_TREND, bool(mean - half > 0), f"d_nose/d = {_ratio_text(mean, half)} over {n} beds",
                 "the ratio's 95 % interval (t over beds) lies above 1")


def force_grows_with_speed(forces, v_c: float) -> Trend:
    """Check (j): the mean force of a driven disk grows with its speed, from paired runs.

    forces: (seed, drive speed [m/s], mean force [N]) of every run on the same beds at each speed. For
    each speed and the next faster one, log(F_fast / F_slow) is taken bed by bed; its 95 % interval
    (Student's t over the beds) must lie above 0 for every pair.
    """
    by_speed: dict[float, dict[int, float]] = {}
    for seed, v, f in forces:
        by_speed.setdefault(v, {})[seed] = f
    speeds, texts, passed = sorted(by_speed), [], len(by_speed) >= 2
    for slow, fast in zip(speeds, speeds[1:]):
        r = np.array([math.log(by_speed[fast][s] / by_speed[slow][s]) for s in by_speed[slow]
                      if s in by_speed[fast] and by_speed[fast][s] > 0 and by_speed[slow][s] > 0])
        half = float(stats.t.isf(0.025, len(r) - 1) * standard_error(r)) if len(r) >= 2 else math.nan
        mean = float(r.mean()) if len(r) else math.nan
        passed = passed and bool(mean - half > 0)
        texts.append(f"F({fast / v_c:.2g} V_c)/F({slow / v_c:.2g} V_c) = {_ratio_text(mean, half)} over {len(r)} beds")
    return Trend("(j)", INTRUSION_TREND, passed, "; ".join(texts) or "no driven run",
                 "each ratio's 95 % interval (t over beds) lies above 1")


def drag_exists_at_every_depth(res: ForceLawResult, fixed_depths: list[DepthCoefficient] | None = None) -> Trend:
    """Check (c) on ``res``, or on other per-depth coefficients given in its place (to probe the rule)."""
    D, c = res.diameter, res.c
    depths = res.fixed_depths if fixed_depths is None else fixed_depths
    lo, hi = joint_c_interval(res)
    rows, contradicted = [], []
    for p in depths:
        if not p.fitted:
            rows.append(f"{abs(p.depth) / D:.2f} D_b: not reached")
            continue
        top = p.c + Z95 * widest_error(p.error, empty=0.0)
        if top < 0:
            contradicted.append(p)
        rows.append(f"{abs(p.depth) / D:.2f} D_b: {p.c * D:.2f}±{widest_error(p.error, empty=0.0) * D:.2f}"
                    + (" (x)" if top < 0 else ""))
    c_all = [p.c for p in depths]
    drift = float(depth_drift(c_all))
    drift_ci = depth_drift_interval(c_all, [p.error for p in depths])["ci"]
    scatter = scatter_text(res.depth_scatter, c)
    n = res.n_realizations
    return Trend("(c)", "v^2 drag exists, and no depth contradicts it",
                 bool(lo > 0 and not contradicted and any(p.fitted for p in depths)),
                 f"D_b/d1 joint {c * D:.2f} [95 %: {lo * D:.2f}, {hi * D:.2f}]"
                 + (f" over {n} realizations" if n >= MIN_REALIZATIONS else " (bootstrap over drops)")
                 + "; by depth (reported) " + ", ".join(rows) + _drift_text(drift, drift_ci)
                 + (f"; {scatter}" if scatter else ""),
                 "the joint 95 % interval excludes 0 and no depth's 95 % interval lies wholly below 0")


def joint_c_interval(res: ForceLawResult) -> tuple[float, float]:
    """The joint v^2 coefficient's 95 % interval [1/m]: the wider of the bootstrap over drops and, with
    MIN_REALIZATIONS or more beds, c +- t(n-1) times its standard error over their separate fits."""
    c, (b_lo, b_hi) = res.c, res.c_ci95
    n, se = res.n_realizations, res.c_se_realizations
    if n < MIN_REALIZATIONS or not math.isfinite(se):
        return b_lo, b_hi
    half = float(stats.t.isf(0.025, n - 1)) * se
    return min(b_lo, c - half), max(b_hi, c + half)


def _drift_text(drift: float, ci: tuple[float, float]) -> str:
    if not math.isfinite(drift):
        return ""
    ci_text = f" [95 %: {ci[0]:.2f}, {ci[1]:.2f}]" if all(math.isfinite(x) for x in ci) else ""
    return f"; deep/shallow half {drift:.2f}{ci_text}"


def scatter_text(sc: DepthScatter, c: float) -> str:
    """The depths' spread beyond their errors, relative to the joint coefficient (reported, not judged).

    The one wording of it, for the check's table and for summary.md.
    """
    if not math.isfinite(sc.tau) or c <= 0:
        return ""
    lo, hi = sc.tau_ci95
    return (f"chi^2 about one value {sc.chi2:.1f}/{sc.dof} (p {sc.p:.2g}), "
            f"spread beyond errors {sc.tau / c:.0%} of the joint [95 %: {lo / c:.0%}, {hi / c:.0%}]")


def format_table(trends: list[Trend]) -> str:
    """A plain-text pass/fail table."""
    width = max(len(t.name) for t in trends)
    lines = [f"{'':<5} {'trend':<{width}}  result  measured (rule)"]
    for t in trends:
        lines.append(f"{t.label:<5} {t.name:<{width}}  {'PASS' if t.passed else 'FAIL':<6}  {t.measured}  ({t.rule})")
    n_fail = sum(not t.passed for t in trends)
    lines.append(f"{len(trends) - n_fail} of {len(trends)} passed" + (f"; {n_fail} FAILED" if n_fail else ""))
    return "\n".join(lines)
