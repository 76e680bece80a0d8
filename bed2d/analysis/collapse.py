"""Friction collapse (the paper, Fig. 3b): F(z)/m = a + g - v^2/d1 along every trajectory, against depth.

With the right d1 every drop falls on one curve of depth alone; fitted by k|z|
(through the origin) and by the form F/(m g) = 1 + [3 (z/d0)^2 - 1] exp(-2|z|/d1).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

from . import forcelaw
from .drops import AnalysisOptions, DropData


def collapse_samples(drops: list[DropData], c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth s = -z, F/m = a_smooth + g - c v^2, drop index) along every moving trajectory."""
    s, f, r = [], [], []
    for i, d in enumerate(drops):
        m = d.moving
        s.append(-d.z[m])
        f.append(d.a_smooth[m] + d.gravity - c * d.v[m] ** 2)
        r.append(np.full(m.sum(), i))
    return np.concatenate(s), np.concatenate(f), np.concatenate(r)


def fit_linear_friction(s: np.ndarray, f: np.ndarray) -> float:
    """k/m of F/m = (k/m) s, least squares through the origin [1/s^2]."""
    return float(np.sum(s * f) / np.sum(s * s)) if np.sum(s * s) > 0 else float("nan")


def fit_friction_form(s: np.ndarray, f: np.ndarray, d1: float, guess: float, g: float) -> float:
    """d0 of F/(m g) = 1 + [3 (z/d0)^2 - 1] exp(-2|z|/d1), with d1 and g held fixed [m]."""
    if not (math.isfinite(d1) and d1 > 0):
        return float("nan")
    try:
        lo, hi = 1e-3 * guess, 1e2 * guess
        (d0,), _ = curve_fit(lambda x, d0: forcelaw.friction_form(x, d0, d1, g), s, f, p0=[guess], bounds=(lo, hi))
        # at a bound, the form cannot describe the data: no value rather than a meaningless one
        return float(d0) if lo * 1.01 < d0 < hi * 0.99 else float("nan")
    except (RuntimeError, ValueError):
        return float("nan")


def binned_collapse(s, f, r, edges) -> dict:
    """Mean F/m per depth bin, and the spread between drops (std of per-drop bin means)."""
    mean, spread, n_drops = [], [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (s >= lo) & (s < hi)
        per_drop = [f[sel & (r == i)].mean() for i in np.unique(r[sel])]
        mean.append(float(np.mean(f[sel])) if sel.any() else float("nan"))
        spread.append(float(np.std(per_drop)) if len(per_drop) > 1 else float("nan"))
        n_drops.append(len(per_drop))
    return {"depth": ((edges[:-1] + edges[1:]) / 2).tolist(), "F_over_m": mean,
            "spread_between_drops": spread, "n_drops": n_drops}


def friction_collapse(drops, c: float, diameter: float, opts: AnalysisOptions, g: float) -> dict:
    """k/m, the d0 form, their residuals and the binned collapse, with the drag c = 1/d1 taken out."""
    s, f, r = collapse_samples(drops, c)
    k_m = fit_linear_friction(s, f)
    d1 = 1 / c if c > 0 else float("nan")
    d0 = fit_friction_form(s, f, d1, guess=0.5 * diameter, g=g)
    edges = np.linspace(0, s.max(), opts.collapse_bins + 1)
    binned = binned_collapse(s, f, r, edges)
    rms_lin = float(np.sqrt(np.mean((f - k_m * s) ** 2)))
    rms_form = float(np.sqrt(np.mean((f - forcelaw.friction_form(s, d0, d1, g)) ** 2))) if math.isfinite(d0) else float("nan")
    mean, spread = np.array(binned["F_over_m"]), np.array(binned["spread_between_drops"])
    ok = np.isfinite(mean) & np.isfinite(spread) & (np.abs(mean) > 0)
    return {"k_over_m": k_m, "d0": d0, "rms_residual_linear": rms_lin, "rms_residual_form": rms_form,
            "binned": binned, "scatter_between_drops": float(np.median(spread[ok] / np.abs(mean[ok]))) if ok.any() else float("nan"),
            "n_samples": int(len(s))}
