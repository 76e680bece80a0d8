"""The force-law decomposition of Katsuragi & Durian (2007) on recorded drops.

Works on recorded trajectories only (numpy and scipy; no pymunk), so it can be
pointed at runs made elsewhere. The recipe (the paper, Fig. 3):

1. at fixed depths z_i, take a + g and v of every drop passing through z_i;
2. fit a + g = F_i/m + v^2/d1 jointly, one d1 for all depths, and each depth
   on its own to see whether d1 drifts;
3. with that d1, F(z)/m = a + g - v^2/d1 along every trajectory should collapse
   onto one curve of depth alone: fit k|z| and the d = (d0^2 H)^(1/3) form;
4. check what follows: t_stop(v0), the jump in a at stoppage against final
   depth, d(H) and d(v0), and the final depth the fitted law predicts.

Uncertainties come from a bootstrap over drops (runs resampled with replacement).

>>> from bed2d.analysis import AnalysisOptions
>>> AnalysisOptions().depths_in_diameters
(0.5, 0.75, 1.0, 1.25)
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats
from scipy.optimize import brentq, curve_fit
from scipy.signal import savgol_filter

from . import forcelaw
from .spec import G

PAPER_3D = {
    "source": "Katsuragi & Durian, Nature Physics 3, 420 (2007): 1-inch steel sphere into glass beads",
    "D_b": 0.0254, "m": 0.0692, "d1": 0.087, "d1_err": 0.007, "k_over_m": 1040.0, "k_over_m_err": 10.0,
    "rho_g": 1520.0, "mu": 0.45, "packing_fraction": 0.59,
    "drag_coefficient_C": 0.8,   # m/d1 = C rho_g D_b^2
    "friction_coefficient_kappa": 20.0,  # k = kappa mu rho_g g D_b^2
}


@dataclass(frozen=True)
class AnalysisOptions:
    """How the analysis reads the drops.

    depths_in_diameters: fixed depths |z_i| / D_b (the paper: 0-4 cm, i.e. 0-1.6 D_b). The
        first half diameter, before the disk's widest section is in the bed, is left
        out by default: there the impact transient dominates (at z = 0 and 0.25 D_b the
        v^2 coefficient is 1.5-3 times the one below, and moves with the time step;
        docs/validation.md sections 1c and 3).
    band_in_diameters: half-width of each depth band / D_b (the paper: 0.1 cm = 0.04 D_b).
    acceleration: "kinematic" (dv/dt per step) or "contact" (contact force / m - g).
    min_runs_per_depth: a depth is fitted only if this many drops pass through it.
    """

    depths_in_diameters: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25)
    band_in_diameters: float = 0.05
    acceleration: str = "kinematic"
    min_runs_per_depth: int = 4
    n_bootstrap: int = 300
    seed: int = 0
    collapse_bins: int = 24

    def __post_init__(self):
        if self.acceleration not in ("kinematic", "contact"):
            raise ValueError(f"acceleration = {self.acceleration!r}: must be 'kinematic' or 'contact'")
        if self.band_in_diameters <= 0:
            raise ValueError(f"band_in_diameters = {self.band_in_diameters!r}: must be > 0")
        if len(self.depths_in_diameters) < 2:
            raise ValueError("depths_in_diameters: need at least 2 depths for a joint fit")


@dataclass(frozen=True)
class DropData:
    """What the analysis needs of one drop (SI units, the paper's sign conventions)."""

    t: np.ndarray
    z: np.ndarray
    v: np.ndarray
    a: np.ndarray          # instantaneous acceleration (the chosen kind)
    a_smooth: np.ndarray   # smoothed acceleration
    diameter: float
    height: float
    impact_speed: float
    final_depth: float
    stop_time: float
    accel_jump: float
    seed: int
    label: str = ""

    @property
    def moving(self) -> np.ndarray:
        """Samples between first contact and stoppage while the projectile goes down."""
        return (self.t >= 0) & (self.t <= self.stop_time) & (self.v < 0)


def drop_data(run, acceleration: str = "kinematic") -> DropData:
    """DropData from a :class:`bed2d.record.Run` (its trajectory and summary)."""
    traj, s = run.trajectory, run.summary
    if acceleration == "contact":
        a = traj.f_contact / traj.mass - G
        a_smooth = _smooth_like(a, traj)
    else:
        a, a_smooth = traj.a, traj.a_smooth
    return DropData(t=traj.t, z=traj.z, v=traj.v, a=a, a_smooth=a_smooth, diameter=traj.diameter,
                    height=traj.height, impact_speed=s.impact_speed, final_depth=s.final_depth,
                    stop_time=s.stop_time, accel_jump=s.accel_jump, seed=run.config.bed.seed,
                    label=f"h={traj.height:g} seed={run.config.bed.seed} x={run.config.projectile.x_offset:g}")


def _smooth_like(a: np.ndarray, traj) -> np.ndarray:
    """Smooth a sampled acceleration with the same local quadratic window as a_smooth."""
    n = int(round(traj.smoothing_time / traj.dt)) | 1
    n = max(5, min(n, len(a) if len(a) % 2 else len(a) - 1))
    return savgol_filter(a, n, polyorder=2, mode="interp") if len(a) >= 5 else a


# --- fixed depths -----------------------------------------------------------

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
                rows.append((r, i, d.v[sel].mean(), (d.v[sel] ** 2).mean(), d.a[sel].mean() + G))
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
    it raised the false alarms on exact-law sets from 5.5 % to 9 % (docs/validation.md 1i).
    The percentile interval of the bootstrapped ratio used before excluded 1 on 8-15 % of them.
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


def depth_scatter(c, std) -> dict:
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
    out = {"chi2": nan, "dof": int(max(0, ok.sum() - 1)), "p": nan, "mean": nan, "tau": nan, "tau_ci95": [nan, nan]}
    if ok.sum() < 3:
        return out
    c, var = c[ok], std[ok] ** 2

    def q(tau2: float) -> tuple[float, float]:
        w = 1 / (var + tau2)
        mean = np.sum(w * c) / np.sum(w)
        return float(np.sum(w * (c - mean) ** 2)), float(mean)

    chi2, _ = q(0.0)
    w = 1 / var
    tau2 = max(0.0, (chi2 - out["dof"]) / (w.sum() - (w**2).sum() / w.sum()))

    def root(target: float) -> float:  # Q falls as tau^2 grows: the tau^2 where Q = target
        if chi2 <= target:
            return 0.0
        hi = np.ptp(c) ** 2 + var.max()
        while q(hi)[0] > target:
            hi *= 4
        return brentq(lambda t: q(t)[0] - target, 0.0, hi)

    lo, hi = (root(stats.chi2.ppf(x, out["dof"])) for x in (0.975, 0.025))
    out.update(chi2=chi2, p=float(stats.chi2.sf(chi2, out["dof"])), mean=q(tau2)[1],
               tau=math.sqrt(tau2), tau_ci95=[math.sqrt(lo), math.sqrt(hi)])
    return out


def r_squared(y: np.ndarray, resid: np.ndarray) -> float:
    """Coefficient of determination of a fit with residuals ``resid``."""
    total = np.sum((y - y.mean()) ** 2)
    return float(1 - resid @ resid / total) if total > 0 else float("nan")


# --- friction collapse ---------------------------------------------------------

def collapse_samples(drops: list[DropData], c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth s = -z, F/m = a_smooth + g - c v^2, drop index) along every moving trajectory."""
    s, f, r = [], [], []
    for i, d in enumerate(drops):
        m = d.moving
        s.append(-d.z[m])
        f.append(d.a_smooth[m] + G - c * d.v[m] ** 2)
        r.append(np.full(m.sum(), i))
    return np.concatenate(s), np.concatenate(f), np.concatenate(r)


def fit_linear_friction(s: np.ndarray, f: np.ndarray) -> float:
    """k/m of F/m = (k/m) s, least squares through the origin [1/s^2]."""
    return float(np.sum(s * f) / np.sum(s * s)) if np.sum(s * s) > 0 else float("nan")


def fit_friction_form(s: np.ndarray, f: np.ndarray, d1: float, guess: float) -> float:
    """d0 of F/(m g) = 1 + [3 (z/d0)^2 - 1] exp(-2|z|/d1), with d1 held fixed [m]."""
    if not (math.isfinite(d1) and d1 > 0):
        return float("nan")
    try:
        lo, hi = 1e-3 * guess, 1e2 * guess
        (d0,), _ = curve_fit(lambda x, d0: forcelaw.friction_form(x, d0, d1), s, f, p0=[guess], bounds=(lo, hi))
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


# --- what follows from the law ------------------------------------------------

def line_fit(x, y) -> dict:
    """y = intercept + slope x with R^2."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return {"slope": float("nan"), "intercept": float("nan"), "r2": float("nan"), "n": int(ok.sum())}
    slope, intercept = np.polyfit(x[ok], y[ok], 1)
    resid = y[ok] - (intercept + slope * x[ok])
    return {"slope": float(slope), "intercept": float(intercept), "r2": r_squared(y[ok], resid), "n": int(ok.sum())}


def cube_root_fit(total_drop, depth) -> dict:
    """d = (d0^2 H)^(1/3), H = h + d (the paper, Fig. 2a; Uehara et al. 2003)."""
    H, d = np.asarray(total_drop, float), np.asarray(depth, float)
    ok = np.isfinite(H) & np.isfinite(d) & (H > 0)
    if ok.sum() < 2:
        return {"d0": float("nan"), "r2": float("nan")}
    d0 = float(np.sqrt(np.exp(np.mean(3 * np.log(d[ok]) - np.log(H[ok])))))  # log-space least squares
    (d0,), _ = curve_fit(lambda h, d0: (d0**2 * h) ** (1 / 3), H[ok], d[ok], p0=[d0])
    resid = d[ok] - (d0**2 * H[ok]) ** (1 / 3)
    return {"d0": float(d0), "r2": r_squared(d[ok], resid)}


def stop_time_plateau(v0, t_stop) -> dict:
    """Mean and relative spread of t_stop over the faster half of the moving impacts."""
    v0, t_stop = np.asarray(v0, float), np.asarray(t_stop, float)
    ok = np.isfinite(t_stop) & (v0 > 0)
    if ok.sum() < 2:
        return {"fast_mean": float("nan"), "fast_rel_spread": float("nan"), "slowest": float("nan"),
                "fastest": float("nan")}
    v, t = v0[ok], t_stop[ok]
    fast = v >= np.median(v)
    return {"fast_mean": float(t[fast].mean()), "fast_rel_spread": float(t[fast].std() / t[fast].mean()),
            "slowest": float(t[np.argmin(v)]), "fastest": float(t[np.argmax(v)]),
            "v0_fast_threshold": float(np.median(v))}


# --- the whole analysis ---------------------------------------------------------

@dataclass
class ForceLawResult:
    """Everything the analysis finds. Plain data: see :meth:`to_json` for names and units."""

    options: AnalysisOptions
    diameter: float
    depths: np.ndarray
    points: DepthPoints
    joint: dict
    per_depth: list[dict]
    bootstrap: dict
    realizations: dict
    collapse: dict
    laws: dict
    drops: list[DropData] = field(repr=False)
    bed: dict = field(default_factory=dict)
    mass: float = float("nan")

    @property
    def drag_length(self) -> float:
        """d1 [m] from the joint fit (inf if the v^2 coefficient is not positive)."""
        c = self.joint["c"]
        return 1 / c if c > 0 else float("inf")

    @property
    def k_over_m(self) -> float:
        """k/m of the linear friction F = k|z| [1/s^2]."""
        return self.collapse["k_over_m"]

    def to_json(self) -> dict:
        return to_json(self)


def analyze(runs, options: AnalysisOptions | None = None, bed: dict | None = None) -> ForceLawResult:
    """The force-law decomposition of ``runs`` (:class:`bed2d.record.Run` objects, or DropData)."""
    opts = options or AnalysisOptions()
    drops = [r if isinstance(r, DropData) else drop_data(r, opts.acceleration) for r in runs]
    drops = [d for d in drops if math.isfinite(d.stop_time)]
    drops.sort(key=lambda d: (d.seed, d.height, d.label))  # the bootstrap must not depend on input order
    if len(drops) < 3:
        raise ValueError(f"analysis needs at least 3 drops that came to rest, got {len(drops)}")
    diameter = drops[0].diameter
    depths = -np.asarray(opts.depths_in_diameters) * diameter
    band = opts.band_in_diameters * diameter
    points = depth_points(drops, depths, band)
    counts = np.bincount(points.depth, minlength=len(depths))
    keep = counts >= opts.min_runs_per_depth
    points = points.subset(keep[points.depth])
    if keep.sum() < 2:
        raise ValueError("fewer than 2 fixed depths are reached by enough drops: "
                         f"counts per depth {counts.tolist()}, need {opts.min_runs_per_depth}")
    n_depths = len(depths)
    joint = joint_fit(points, n_depths)
    per_depth = per_depth_fits(points, n_depths)
    collapse = friction_collapse(drops, joint["c"], diameter, opts)
    boot = bootstrap(drops, points, n_depths, opts)
    spread = between_realizations(drops, points, n_depths, opts)
    laws = consequences(drops, collapse["k_over_m"], 1 / joint["c"] if joint["c"] > 0 else float("inf"))
    return ForceLawResult(options=opts, diameter=diameter, depths=depths, points=points, joint=joint,
                          per_depth=per_depth, bootstrap=boot, realizations=spread, collapse=collapse, laws=laws,
                          drops=drops, bed=bed or {})


def friction_collapse(drops, c, diameter, opts) -> dict:
    s, f, r = collapse_samples(drops, c)
    k_m = fit_linear_friction(s, f)
    d1 = 1 / c if c > 0 else float("nan")
    d0 = fit_friction_form(s, f, d1, guess=0.5 * diameter)
    edges = np.linspace(0, s.max(), opts.collapse_bins + 1)
    binned = binned_collapse(s, f, r, edges)
    rms_lin = float(np.sqrt(np.mean((f - k_m * s) ** 2)))
    rms_form = float(np.sqrt(np.mean((f - forcelaw.friction_form(s, d0, d1)) ** 2))) if math.isfinite(d0) else float("nan")
    mean, spread = np.array(binned["F_over_m"]), np.array(binned["spread_between_drops"])
    ok = np.isfinite(mean) & np.isfinite(spread) & (np.abs(mean) > 0)
    return {"k_over_m": k_m, "d0": d0, "rms_residual_linear": rms_lin, "rms_residual_form": rms_form,
            "binned": binned, "scatter_between_drops": float(np.median(spread[ok] / np.abs(mean[ok]))) if ok.any() else float("nan"),
            "n_samples": int(len(s))}


def bootstrap(drops, points: DepthPoints, n_depths: int, opts: AnalysisOptions) -> dict:
    """Resample drops with replacement; refit d1, each F_i, each per-depth c_i and k/m."""
    rng = np.random.default_rng(opts.seed)
    n = len(drops)
    samples = {"c": [], "F_over_m": [], "per_depth_c": [], "k_over_m": []}
    per_run_collapse = [collapse_samples([d], 0.0) for d in drops]  # s, a+g, _ with c = 0
    v2 = [d.v[d.moving] ** 2 for d in drops]
    for _ in range(opts.n_bootstrap):
        pick = rng.integers(0, n, n)
        idx = np.concatenate([np.nonzero(points.run == p)[0] for p in pick])
        sub = points.subset(idx) if len(idx) else None
        if sub is None or len(np.unique(sub.depth)) < 2:
            continue
        fit = joint_fit(sub, n_depths)
        samples["c"].append(fit["c"])
        samples["F_over_m"].append(fit["F_over_m"])
        samples["per_depth_c"].append([p["c"] for p in per_depth_fits(sub, n_depths)])
        s = np.concatenate([per_run_collapse[p][0] for p in pick])
        f = np.concatenate([per_run_collapse[p][1] - fit["c"] * v2[p] for p in pick])
        samples["k_over_m"].append(fit_linear_friction(s, f))
    out = {}
    for key, vals in samples.items():
        arr = np.array(vals, dtype=float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: depths never reached
            out[key] = {"std": np.nanstd(arr, axis=0).tolist(),
                        "ci68": np.nanpercentile(arr, [16, 84], axis=0).tolist(),
                        "ci95": np.nanpercentile(arr, [2.5, 97.5], axis=0).tolist()}
    out["n_resamples"] = len(samples["c"])
    return out


MIN_REALIZATIONS = 3
"""Bed realizations (seeds) needed for the spread between their separate fits."""


def between_realizations(drops, points: DepthPoints, n_depths: int, opts: AnalysisOptions) -> dict:
    """c = 1/d1 and k/m fitted on each bed realization alone; their standard errors over realizations.

    Drops on one bed share its force chains, so the bootstrap over drops
    under-covers d1 (by 1.15-1.5x on the default, docs/validation.md section 4);
    the spread between separate fits is the honest error of a pooled value.
    The per-depth coefficients, too noisy to fit on one bed, get theirs from
    resampling whole realizations (pooled fits of each resample).
    """
    seeds = np.array([d.seed for d in drops])
    per = []
    for seed in np.unique(seeds):
        mine = np.nonzero(seeds == seed)[0]
        sub = points.subset(np.isin(points.run, mine))
        if len(np.unique(sub.depth)) < 2:
            continue
        c = joint_fit(sub, n_depths)["c"]
        s, f, _ = collapse_samples([drops[i] for i in mine], c)
        per.append((int(seed), c, fit_linear_friction(s, f)))
    n = len(per)
    out = {"n": n, "seed": [p[0] for p in per], "c": [p[1] for p in per], "k_over_m": [p[2] for p in per]}
    for key in ("c", "k_over_m"):
        x = np.array(out[key], dtype=float)
        ok = n >= MIN_REALIZATIONS and np.isfinite(x).all()
        out[f"{key}_se"] = float(x.std(ddof=1) / math.sqrt(n)) if ok else float("nan")
    out["per_depth_c_std"] = [float("nan")] * n_depths
    if n >= MIN_REALIZATIONS:
        out["per_depth_c_std"] = _per_depth_std_over_realizations(seeds, points, n_depths, opts)
    return out


class PooledFit:
    """The pooled D_b/d1 and (k/m)/(g/D_b) of a result's drops on any multiset of its realizations.

    For resampling whole realizations (bed seeds) without analysing again: each
    seed's fixed-depth points and friction-collapse samples are kept, and the
    collapse is linear in c, so a resample is one joint fit and one line.
    """

    def __init__(self, res: ForceLawResult):
        self.res = res
        seed = np.array([d.seed for d in res.drops])
        self.seeds = sorted(int(s) for s in np.unique(seed))
        self.rows = {s: np.nonzero(seed[res.points.run] == s)[0] for s in self.seeds}
        self.samples = {}
        for s in self.seeds:
            mine = [d for d in res.drops if d.seed == s]
            depth, f0, _ = collapse_samples(mine, 0.0)
            self.samples[s] = (depth, f0, f0 - collapse_samples(mine, 1.0)[1])  # f0 - f(c=1) = v^2

    def __call__(self, seeds) -> tuple[float, float]:
        points = self.res.points.subset(np.concatenate([self.rows[s] for s in seeds]))
        c = joint_fit(points, len(self.res.depths))["c"]
        depth, f0, v2 = (np.concatenate(x) for x in zip(*(self.samples[s] for s in seeds)))
        return c * self.res.diameter, fit_linear_friction(depth, f0 - c * v2) * self.res.diameter / G


def pooled_ratios(res: ForceLawResult, ref: ForceLawResult, paired: bool, n_resamples: int = 400,
                  seed: int = 0) -> dict:
    """Pooled D_b/d1 and (k/m)/(g/D_b) of ``res`` over ``ref``'s, with 95 % intervals from resampling realizations.

    paired: both dropped on the same beds (only the drop phase differs), so both
    take the same picks of their common seeds and the beds' own noise cancels;
    otherwise each resamples its own realizations.
    """
    arm, base = PooledFit(res), PooledFit(ref)
    rng = np.random.default_rng(seed)
    if paired:
        common = sorted(set(arm.seeds) & set(base.seeds))
        picks = [(common, common)] + [(p, p) for p in (list(rng.choice(common, len(common)))
                                                       for _ in range(n_resamples))]
    else:
        picks = [(arm.seeds, base.seeds)] + [(list(rng.choice(arm.seeds, len(arm.seeds))),
                                              list(rng.choice(base.seeds, len(base.seeds))))
                                             for _ in range(n_resamples)]
    ratio = np.array([np.divide(arm(a), base(b)) for a, b in picks])
    out = {}
    for j, label in enumerate(("D_b/d1", "(k/m)/(g/D_b)")):
        out[f"{label}_pooled_ratio"] = float(ratio[0, j])
        out[f"{label}_pooled_ratio_ci95"] = np.percentile(ratio[1:, j], [2.5, 97.5]).tolist()
    return out


def _per_depth_std_over_realizations(seeds: np.ndarray, points: DepthPoints, n_depths: int,
                                     opts: AnalysisOptions) -> list[float]:
    """Std of each per-depth c_i over resamples of whole realizations."""
    rng = np.random.default_rng(opts.seed)
    unique = np.unique(seeds)
    rows_of = {s: np.nonzero(np.isin(points.run, np.nonzero(seeds == s)[0]))[0] for s in unique}
    per_depth = []
    for _ in range(opts.n_bootstrap):
        idx = np.concatenate([rows_of[s] for s in rng.choice(unique, len(unique))])
        per_depth.append([p["c"] for p in per_depth_fits(points.subset(idx), n_depths)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: depths never reached
        return np.nanstd(np.array(per_depth, dtype=float).reshape(-1, n_depths), axis=0, ddof=1).tolist()


def consequences(drops, k_over_m: float, d1: float) -> dict:
    """Stop time, acceleration jump, scaling of the final depth, and the law's predicted depths."""
    v0 = np.array([d.impact_speed for d in drops])
    depth = np.array([d.final_depth for d in drops])
    t_stop = np.array([d.stop_time for d in drops])
    jump = np.array([d.accel_jump for d in drops])
    h = np.array([d.height for d in drops])
    predicted = np.array([forcelaw.final_depth(v, k_over_m, d1) if math.isfinite(d1) else float("nan")
                          for v in v0])
    rel = (depth - predicted) / depth
    return {
        "stop_time": stop_time_plateau(v0, t_stop),
        "accel_jump_vs_depth": line_fit(depth, jump),
        "depth_vs_total_drop": cube_root_fit(h + depth, depth),
        "depth_vs_speed": line_fit(v0, depth),
        "predicted_final_depth": predicted.tolist(),
        "predicted_depth_rel_error_rms": float(np.sqrt(np.nanmean(rel**2))) if np.isfinite(rel).any() else float("nan"),
        "per_drop": {"impact_speed": v0.tolist(), "final_depth": depth.tolist(), "stop_time": t_stop.tolist(),
                     "accel_jump": jump.tolist(), "height": h.tolist(), "total_drop": (h + depth).tolist(),
                     "seed": [d.seed for d in drops]},
    }


def to_json(res: ForceLawResult) -> dict:
    """forcelaw.json: every number with its unit, and in dimensionless form (D_b, g, T_c = sqrt(D_b/g))."""
    D, boot = res.diameter, res.bootstrap
    c, tc = res.joint["c"], math.sqrt(res.diameter / G)
    inv = lambda ci: [1 / x if x > 0 else float("inf") for x in ci[::-1]]
    d1 = res.drag_length
    k_m = res.k_over_m
    per_depth = []
    for i, (z, p) in enumerate(zip(res.depths, res.per_depth)):
        per_depth.append({
            "depth": float(z), "depth/D_b": float(z / D),
            "n_drops": int(np.sum(res.points.depth == i)),
            "F_over_m": float(res.joint["F_over_m"][i]), "F_over_m_ci68": [b[i] for b in boot["F_over_m"]["ci68"]],
            "F_over_mg": float(res.joint["F_over_m"][i] / G),
            "d1_alone": 1 / p["c"] if p["c"] > 0 else (float("inf") if math.isfinite(p["c"]) else float("nan")),
            "c_alone": p["c"], "c_alone_se": p["c_se"],
            "c_alone_std": boot["per_depth_c"]["std"][i] if boot["per_depth_c"]["std"] else None,
            "c_alone_ci68": [b[i] for b in boot["per_depth_c"]["ci68"]] if boot["per_depth_c"]["ci68"] else None,
            # from resampling whole bed realizations (NaN below MIN_REALIZATIONS)
            "c_alone_std_realizations": res.realizations["per_depth_c_std"][i],
        })
    laws = res.laws
    # the per-depth errors that check (c) and the drift use: the wider of drops' and realizations'
    c_alone = [p["c_alone"] for p in per_depth]
    c_alone_err = [widest_error(p["c_alone_std"], p["c_alone_std_realizations"]) for p in per_depth]
    drift_error = depth_drift_interval(c_alone, c_alone_err)
    out = {
        "units": {"length": "m", "time": "s", "acceleration": "m/s^2", "c": "1/m", "k_over_m": "1/s^2"},
        "projectile_diameter": D, "g": G, "T_c": tc, "V_c": math.sqrt(G * D),
        "options": asdict(res.options),
        "n_drops": len(res.drops), "seeds": sorted({d.seed for d in res.drops}),
        "drag": {
            "c": c, "c_se": res.joint["c_se"], "c_std": boot["c"]["std"], "c_ci68": boot["c"]["ci68"], "c_ci95": boot["c"]["ci95"],
            "d1": d1, "d1_ci68": inv(boot["c"]["ci68"]), "d1_ci95": inv(boot["c"]["ci95"]),
            "d1/D_b": d1 / D, "d1/D_b_ci68": [x / D for x in inv(boot["c"]["ci68"])],
            "joint_fit_r2": res.joint["r2"], "joint_fit_rms_residual": res.joint["rms_residual"],
            "n_points": res.joint["n_points"],
            # standard error over bed realizations, each fitted alone (NaN below MIN_REALIZATIONS)
            "c_se_realizations": res.realizations["c_se"], "n_realizations": res.realizations["n"],
            # deep half over shallow half of the per-depth v^2 coefficients; 1 = no drift. Its interval
            # (Fieller) and the halves' difference in errors, from the per-depth errors
            "depth_drift": float(depth_drift(c_alone)),
            "depth_drift_ci95": drift_error["ci"], "depth_drift_sigmas": drift_error["sigmas"],
            # the per-depth c about one value; tau = 0 if the errors explain the scatter
            "depth_scatter": depth_scatter(c_alone, c_alone_err),
        },
        "fixed_depths": per_depth,
        "friction": {
            "k_over_m": k_m, "k_over_m_ci68": boot["k_over_m"]["ci68"], "k_over_m_ci95": boot["k_over_m"]["ci95"],
            "(k/m)/(g/D_b)": k_m * D / G, "(k/m)/(g/D_b)_ci68": [x * D / G for x in boot["k_over_m"]["ci68"]],
            "k_over_m_se_realizations": res.realizations["k_over_m_se"],
            "form_d0": res.collapse["d0"], "form_d0/D_b": res.collapse["d0"] / D,
            "rms_residual_linear": res.collapse["rms_residual_linear"],
            "rms_residual_form": res.collapse["rms_residual_form"],
            "scatter_between_drops": res.collapse["scatter_between_drops"],
        },
        "stop_time": {**laws["stop_time"],
                      "fast_mean/T_c": laws["stop_time"]["fast_mean"] / tc},
        "accel_jump_vs_depth": {**laws["accel_jump_vs_depth"],
                                "expected_slope_k_over_m": k_m, "expected_intercept": -G},
        "depth_vs_total_drop": {**laws["depth_vs_total_drop"],
                                "d0/D_b": laws["depth_vs_total_drop"]["d0"] / D},
        "depth_vs_speed": {**laws["depth_vs_speed"], "d0/D_b": laws["depth_vs_speed"]["intercept"] / D,
                           "alpha/T_c": laws["depth_vs_speed"]["slope"] / tc},
        "predicted_depth_rel_error_rms": laws["predicted_depth_rel_error_rms"],
        "bootstrap_resamples": boot["n_resamples"],
        "per_drop": {**laws["per_drop"], "predicted_final_depth": laws["predicted_final_depth"]},
        "bed": res.bed,
        "paper_3d": {**PAPER_3D, "d1/D_b": PAPER_3D["d1"] / PAPER_3D["D_b"],
                     "(k/m)/(g/D_b)": PAPER_3D["k_over_m"] * PAPER_3D["D_b"] / G},
    }
    out["two_d_coefficients"] = two_d_coefficients(res)
    return out


def widest_error(*errors, empty: float = float("nan")) -> float:
    """The largest of the finite errors given (None and NaN skipped), ``empty`` if none is."""
    return max((x for x in errors if x is not None and math.isfinite(x)), default=empty)


def two_d_coefficients(res: ForceLawResult) -> dict:
    """C and kappa of the 2D forms m v^2/d1 = C rho_A D_b v^2 and k = kappa mu rho_A g D_b.

    Needs the bed's area fraction, grain and projectile densities and friction
    (taken from ``res.bed``, filled by the caller from the runs' configuration).
    """
    b = res.bed
    need = ("area_fraction", "grain_density", "projectile_density", "friction")
    if not all(k in b and b[k] is not None for k in need):
        return {}
    rho_a = b["area_fraction"] * b["grain_density"]  # per unit thickness, like the masses
    mass_per_thickness = b["projectile_density"] * math.pi * res.diameter**2 / 4
    d1 = res.drag_length
    return {
        "C": mass_per_thickness / (d1 * rho_a * res.diameter) if math.isfinite(d1) else float("nan"),
        "kappa": res.k_over_m * mass_per_thickness / (b["friction"] * rho_a * G * res.diameter)
        if b["friction"] > 0 else float("nan"),
        "note": "2D analogues of the paper's m/d1 = 0.8 rho_g D_b^2 and k = 20 mu rho_g g D_b^2",
    }
