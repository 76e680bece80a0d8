"""What follows from the law (the paper, Fig. 2): stop times, the jump in a at stoppage, d(H), d(v0),
and the final depths the fitted k and d1 predict.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import curve_fit

from . import forcelaw
from .fixed_depths import r_squared


@dataclass(frozen=True)
class LineFit:
    """y = intercept + slope x over n points, with R^2."""

    slope: float
    intercept: float
    r2: float
    n: int

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class CubeRootFit:
    """d = (d0^2 H)^(1/3): d0 [m] and R^2."""

    d0: float
    r2: float

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class StopTimes:
    """t_stop over the moving impacts [s]: the faster half's mean and relative spread, the extremes."""

    fast_mean: float
    fast_rel_spread: float
    slowest: float
    fastest: float
    v0_fast_threshold: float = float("nan")  # impacts at or above this speed [m/s] are the faster half

    def to_dict(self) -> dict:
        return asdict(self)


def line_fit(x, y) -> LineFit:
    """y = intercept + slope x with R^2."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return LineFit(math.nan, math.nan, math.nan, int(ok.sum()))
    slope, intercept = np.polyfit(x[ok], y[ok], 1)
    resid = y[ok] - (intercept + slope * x[ok])
    return LineFit(float(slope), float(intercept), r_squared(y[ok], resid), int(ok.sum()))


def cube_root_fit(total_drop, depth) -> CubeRootFit:
    """d = (d0^2 H)^(1/3), H = h + d (the paper, Fig. 2a; Uehara et al. 2003)."""
    H, d = np.asarray(total_drop, float), np.asarray(depth, float)
    ok = np.isfinite(H) & np.isfinite(d) & (H > 0)
    if ok.sum() < 2:
        return CubeRootFit(math.nan, math.nan)
    d0 = float(np.sqrt(np.exp(np.mean(3 * np.log(d[ok]) - np.log(H[ok])))))  # log-space least squares
    (d0,), _ = curve_fit(lambda h, d0: (d0**2 * h) ** (1 / 3), H[ok], d[ok], p0=[d0])
    resid = d[ok] - (d0**2 * H[ok]) ** (1 / 3)
    return CubeRootFit(float(d0), r_squared(d[ok], resid))


def stop_time_plateau(v0, t_stop) -> StopTimes:
    """Mean and relative spread of t_stop over the faster half of the moving impacts."""
    v0, t_stop = np.asarray(v0, float), np.asarray(t_stop, float)
    ok = np.isfinite(t_stop) & (v0 > 0)
    if ok.sum() < 2:
        return StopTimes(math.nan, math.nan, math.nan, math.nan)
    v, t = v0[ok], t_stop[ok]
    fast = v >= np.median(v)
    return StopTimes(fast_mean=float(t[fast].mean()), fast_rel_spread=float(t[fast].std() / t[fast].mean()),
                     slowest=float(t[np.argmin(v)]), fastest=float(t[np.argmax(v)]),
                     v0_fast_threshold=float(np.median(v)))


@dataclass(frozen=True)
class Consequences:
    """The side results of the paper, from the drops and the fitted k/m and d1."""

    stop_time: StopTimes
    accel_jump_vs_depth: LineFit       # Delta a against d: slope k/m, intercept -g expected
    depth_vs_total_drop: CubeRootFit
    depth_vs_speed: LineFit            # d = d0 + alpha |v0|
    predicted_final_depth: np.ndarray  # by the fitted k/m and d1, per drop [m]
    predicted_depth_rel_error_rms: float


def consequences(drops, k_over_m: float, d1: float, g: float) -> Consequences:
    """Stop time, acceleration jump, scaling of the final depth, and the law's predicted depths (under g [m/s^2])."""
    v0 = np.array([d.impact_speed for d in drops])
    depth = np.array([d.final_depth for d in drops])
    h = np.array([d.height for d in drops])
    predicted = np.array([forcelaw.final_depth(v, k_over_m, d1, g) if math.isfinite(d1) else math.nan for v in v0])
    rel = (depth - predicted) / depth
    return Consequences(
        stop_time=stop_time_plateau(v0, [d.stop_time for d in drops]),
        accel_jump_vs_depth=line_fit(depth, [d.accel_jump for d in drops]),
        depth_vs_total_drop=cube_root_fit(h + depth, depth),
        depth_vs_speed=line_fit(v0, depth),
        predicted_final_depth=predicted,
        predicted_depth_rel_error_rms=float(np.sqrt(np.nanmean(rel**2))) if np.isfinite(rel).any() else math.nan)
