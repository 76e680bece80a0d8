"""Fixed depths (the paper, Fig. 3a): a + g against v^2 at each depth z_i, jointly and one depth at a time.

a + g = F_i/m + c v^2 with one c = 1/d1 for all depths (the joint fit), and with
a c_i of its own at each depth, to see whether d1 drifts with depth.

>>> widest_error(0.1, None, float("nan"), 0.3)
0.3
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats
from scipy.optimize import brentq

from .drops import DropData


@dataclass(frozen=True)
class DepthPoints:
    """One point per (drop, depth): mean v, v^2 and a + g within the depth's band."""

    run: np.ndarray      # index of the drop
    depth: np.ndarray    # index of the depth
    v: np.ndarray        # [m/s]
    v2: np.ndarray       # [m^2/s^2]
    a_plus_g: np.ndarray  # [m/s^2]

    def subset(self, mask: np.ndarray) -> "DepthPoints":
        return DepthPoints(*(getattr(self, f)[mask] for f in ("run", "depth", "v", "v2", "a_plus_g")))


def depth_points(drops: list[DropData], depths: np.ndarray, band: float) -> DepthPoints:
    rows = []
    for r, d in enumerate(drops):
        moving = d.moving
        for i, z_i in enumerate(depths):
            sel = moving & (np.abs(d.z - z_i) <= band)
            if sel.sum() >= 2:
                rows.append((r, i, d.v[sel].mean(), (d.v[sel] ** 2).mean(), d.a[sel].mean() + d.gravity))
    arr = np.array(rows, dtype=float).reshape(-1, 5)
    return DepthPoints(arr[:, 0].astype(int), arr[:, 1].astype(int), arr[:, 2], arr[:, 3], arr[:, 4])


def joint_fit(points: DepthPoints, n_depths: int) -> dict:
    """Least squares of a + g = F_i/m + c v^2 with one c = 1/d1 for all depths."""
    x = np.zeros((len(points.v2), n_depths + 1))
    x[np.arange(len(points.v2)), points.depth] = 1.0
    x[:, -1] = points.v2
    used = x[:, :-1].any(axis=0)
    x = x[:, np.append(used, True)]
    coef, *_ = np.linalg.lstsq(x, points.a_plus_g, rcond=None)
    resid = points.a_plus_g - x @ coef
    dof = max(1, len(resid) - x.shape[1])
    cov = np.linalg.pinv(x.T @ x) * (resid @ resid) / dof
    forces = np.full(n_depths, np.nan)
    forces_se = np.full(n_depths, np.nan)
    forces[used], forces_se[used] = coef[:-1], np.sqrt(np.diag(cov))[:-1]
    return {"c": float(coef[-1]), "c_se": float(math.sqrt(cov[-1, -1])), "F_over_m": forces,
            "F_over_m_se": forces_se, "rms_residual": float(np.sqrt(np.mean(resid**2))),
            "r2": r_squared(points.a_plus_g, resid), "n_points": len(resid)}


def per_depth_fits(points: DepthPoints, n_depths: int) -> list[dict]:
    """a + g = F_i/m + c_i v^2 at each depth on its own (NaN where fewer than 3 points)."""
    out = []
    for i in range(n_depths):
        sel = points.depth == i
        n = int(sel.sum())
        fit = {"c": float("nan"), "c_se": float("nan"), "F_over_m": float("nan"), "n_points": n}
        if n >= 3 and np.ptp(points.v2[sel]) > 0:
            coef = np.polyfit(points.v2[sel], points.a_plus_g[sel], 1)
            fit.update(c=float(coef[0]), F_over_m=float(coef[1]))
            if n > 3:  # polyfit's covariance needs more points than parameters + 1
                _, cov = np.polyfit(points.v2[sel], points.a_plus_g[sel], 1, cov=True)
                fit["c_se"] = float(math.sqrt(cov[0, 0]))
        out.append(fit)
    return out


def depth_drift(per_depth_c, fitted=None) -> np.ndarray:
    """Mean v^2 coefficient of the deeper half of the fixed depths over that of the shallower half.

    1 when d1 is the same at every depth (the paper's claim). ``per_depth_c`` has the
    depths along its last axis, shallowest first; ``fitted`` says which depths take
    part (default: the finite ones of a 1-D input). With an odd number the middle
    depth is left out.
    """
    c = np.asarray(per_depth_c, dtype=float)
    shallow, deep = _drift_halves(np.isfinite(c) if fitted is None else fitted)
    if len(deep) == 0:
        return np.full(c.shape[:-1], np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an unfitted depth in a resample
        return np.mean(c[..., deep], axis=-1) / np.mean(c[..., shallow], axis=-1)


def _drift_halves(fitted) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the shallower and the deeper half of the fitted depths (an odd middle one left out)."""
    idx = np.nonzero(np.asarray(fitted))[0]
    half = len(idx) // 2
    return idx[:half], idx[len(idx) - half:]


def depth_drift_interval(c, std, level: float = 0.95) -> dict:
    """Fieller's interval for :func:`depth_drift`, from the per-depth errors.

    The ratio of two means with normal errors: its interval holds the ratios r for which
    deep - r shallow is within z errors of 0, so it contains 1 exactly when the two halves
    differ by less than z errors ("sigmas": their difference over its error). Unbounded when
    the shallow mean is not resolved from 0; NaN where an error is missing.

    The depths are taken as independent. The correlation that either bootstrap finds between
    them varies from set to set by 0.3-0.5 at the check's size, about a mean near 0, and using
    it raised the false alarms on exact-law sets from 5.5 % to 9 %, and the percentile interval
    of the bootstrapped ratio excluded 1 on 8-15 % of them (docs/statistics.md).
    """
    c, std = np.asarray(c, dtype=float), np.asarray(std, dtype=float)
    shallow, deep = _drift_halves(np.isfinite(c))
    half = len(deep)
    nan = float("nan")
    if half == 0 or not np.isfinite(std[np.isfinite(c)]).all():
        return {"ci": [nan, nan], "sigmas": nan}
    x, y = c[deep].mean(), c[shallow].mean()
    var_x, var_y = np.sum(std[deep] ** 2) / half**2, np.sum(std[shallow] ** 2) / half**2
    z2 = stats.norm.isf((1 - level) / 2) ** 2
    sigmas = float((x - y) / math.sqrt(var_x + var_y)) if var_x + var_y > 0 else nan
    a = y**2 - z2 * var_y  # (x - r y)^2 <= z^2 (var_x + r^2 var_y), a quadratic in r
    if a <= 0:
        return {"ci": [-math.inf, math.inf], "sigmas": sigmas}
    root = math.sqrt(z2 * (x**2 * var_y + y**2 * var_x - z2 * var_x * var_y))  # real when a > 0
    return {"ci": [(x * y - root) / a, (x * y + root) / a], "sigmas": sigmas}


@dataclass(frozen=True)
class DepthScatter:
    """The per-depth v^2 coefficients about one value: chi^2 and the spread beyond their errors."""

    chi2: float
    dof: int
    p: float
    mean: float
    tau: float                      # same unit as c; 0 when the errors explain the scatter
    tau_ci95: tuple[float, float]

    def to_dict(self) -> dict:
        return {**asdict(self), "tau_ci95": list(self.tau_ci95)}


def depth_scatter(c, std) -> DepthScatter:
    """How far the per-depth v^2 coefficients spread about one value, beyond their errors.

    chi2: about their weighted mean, with dof = depths - 1 and its p value (the
    depths share drops, so their errors are correlated; this ignores that).
    tau: the spread that, added to every error in quadrature, makes chi^2 its
    expectation (DerSimonian-Laird; 0 when the errors explain the scatter), with a
    95 % interval from the chi^2 distribution of Q (Q-profile). Same unit as c.
    """
    c, std = np.asarray(c, dtype=float), np.asarray(std, dtype=float)
    ok = np.isfinite(c) & np.isfinite(std) & (std > 0)
    nan = float("nan")
    dof = int(max(0, ok.sum() - 1))
    if ok.sum() < 3:
        return DepthScatter(nan, dof, nan, nan, nan, (nan, nan))
    c, var = c[ok], std[ok] ** 2

    def q(tau2: float) -> tuple[float, float]:
        w = 1 / (var + tau2)
        mean = np.sum(w * c) / np.sum(w)
        return float(np.sum(w * (c - mean) ** 2)), float(mean)

    chi2, _ = q(0.0)
    w = 1 / var
    tau2 = max(0.0, (chi2 - dof) / (w.sum() - (w**2).sum() / w.sum()))

    def root(target: float) -> float:  # Q falls as tau^2 grows: the tau^2 where Q = target
        if chi2 <= target:
            return 0.0
        hi = np.ptp(c) ** 2 + var.max()
        while q(hi)[0] > target:
            hi *= 4
        return brentq(lambda t: q(t)[0] - target, 0.0, hi)

    lo, hi = (root(stats.chi2.ppf(x, dof)) for x in (0.975, 0.025))
    return DepthScatter(chi2=chi2, dof=dof, p=float(stats.chi2.sf(chi2, dof)), mean=q(tau2)[1],
                        tau=math.sqrt(tau2), tau_ci95=(math.sqrt(lo), math.sqrt(hi)))


def r_squared(y: np.ndarray, resid: np.ndarray) -> float:
    """Coefficient of determination of a fit with residuals ``resid``."""
    total = np.sum((y - y.mean()) ** 2)
    return float(1 - resid @ resid / total) if total > 0 else float("nan")


def widest_error(*errors, empty: float = float("nan")) -> float:
    """The largest of the finite errors given (None and NaN skipped), ``empty`` if none is."""
    return max((x for x in errors if x is not None and math.isfinite(x)), default=empty)
