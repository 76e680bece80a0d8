"""The force law read directly: an intruder driven at constant speed, its force against depth and speed.

At constant speed the contact force on the intruder is the bed's force itself: no m a to subtract, no
gravity term, no differentiated trajectory. A grid of speeds x depths, each averaged over depth bins and
over bed realizations, separates the two terms of Katsuragi & Durian's law where they are additive,

    F(z, v) = F_qs(z) + C'(z) v^2,      C' = m / d1 = C rho_A D_b     (2D: rho_A the bed's areal density)

or shows that they are not (an exponent of v other than 2, a C' that changes with depth). Works on
recorded runs only (numpy, scipy; no pymunk).

>>> import numpy as np
>>> z = (np.arange(300) + 0.5) * 1e-4          # 3 cm in 0.1 mm steps
>>> recs = [IntrusionRecord(speed=v, seed=s, depth=z, force=50 * z + 2.0 * v**2, diameter=0.01, mass=0.1)
...         for v in (0.05, 0.5, 1.0) for s in (1, 2)]
>>> m = force_map(recs, bin_width=0.005)
>>> fit = quasi_static_slope(m, surface=0.01)
>>> round(fit.slope, 6), round(drag_coefficients(m).joint, 4)
(50.0, 2.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.integrate import solve_ivp
from scipy.interpolate import RegularGridInterpolator

from .resampling import standard_error


@dataclass(frozen=True)
class IntrusionRecord:
    """What the force map reads of one driven run (SI units): the force on the intruder against its depth."""

    speed: float          # the drive's speed [m/s], downward
    seed: int             # the bed realization
    depth: np.ndarray     # depth of the intruder's lowest point below the surface [m], from first contact
    force: np.ndarray     # vertical contact force on it [N], upward (resisting) positive
    diameter: float       # its width D_b [m]
    mass: float           # its mass [kg]: C' = m/d1 gives d1
    areal_density: float = math.nan   # the bed's rho_A = area fraction x grain density x thickness [kg/m^2]


def intrusion_records(runs) -> list[IntrusionRecord]:
    """The driven runs among ``runs`` (:class:`bed2d.record.Run`), from first contact to the drive's depth."""
    out = []
    for run in runs:
        cfg, traj = run.config, run.trajectory
        if cfg.drop.drive != "constant_speed" or not run.ok:
            continue
        after = np.asarray(traj.t) >= 0
        phi = run.bed_stats.get("area_fraction", math.nan)
        out.append(IntrusionRecord(speed=cfg.drop.drive_speed, seed=cfg.bed.seed, depth=-np.asarray(traj.z)[after],
                                   force=np.asarray(traj.f_contact)[after], diameter=cfg.projectile.diameter,
                                   mass=traj.mass, areal_density=phi * cfg.bed.grain_density * cfg.bed.thickness))
    return out


@dataclass(frozen=True)
class ForceMap:
    """F(z, v): the force averaged over each depth bin of each run, then over bed realizations.

    ``force[i, j]`` [N] is speed ``speeds[i]`` at the bin centred on ``depth[j]`` [m]; ``force_se`` its
    standard error over realizations (NaN below 2), ``n_beds[i, j]`` how many realizations it holds.
    """

    speeds: np.ndarray
    depth: np.ndarray
    force: np.ndarray
    force_se: np.ndarray
    n_beds: np.ndarray
    diameter: float
    mass: float
    areal_density: float

    def rows(self) -> list[dict]:
        """One row a (speed, depth bin): speed [m/s], depth [m], force [N], its standard error, beds."""
        return [{"speed": float(v), "depth": float(z), "force": float(self.force[i, j]),
                 "force_se": float(self.force_se[i, j]), "n_beds": int(self.n_beds[i, j])}
                for i, v in enumerate(self.speeds) for j, z in enumerate(self.depth)]


def force_map(records: list[IntrusionRecord], bin_width: float, max_depth: float | None = None) -> ForceMap:
    """Bin every record's force by depth (bins of ``bin_width`` [m] from the surface; a bin counts for a run
    only if the run crossed it whole), average over each bin, then over the records of each speed, one
    bed realization at a time (several runs on one bed count once)."""
    if not records:
        raise ValueError("force_map: no driven runs")
    reach = min(float(np.max(r.depth)) for r in records)
    top = reach if max_depth is None else min(max_depth, reach)
    n_bins = int(math.floor(top / bin_width + 1e-9))
    if n_bins < 1:
        raise ValueError(f"force_map: the runs reach {reach:.4g} m, less than one bin of {bin_width:g} m")
    edges = np.arange(n_bins + 1) * bin_width
    speeds = np.unique([r.speed for r in records])
    force = np.full((len(speeds), n_bins), np.nan)
    force_se, n_beds = np.full_like(force, np.nan), np.zeros(force.shape, dtype=int)
    for i, v in enumerate(speeds):
        at_speed = [r for r in records if r.speed == v]
        seeds = np.array([r.seed for r in at_speed])
        per_run = np.array([binned_mean(r.depth, r.force, edges) for r in at_speed])
        for j in range(n_bins):
            per_bed = [np.nanmean(per_run[seeds == s, j]) for s in np.unique(seeds)
                       if np.isfinite(per_run[seeds == s, j]).any()]
            if per_bed:
                force[i, j], force_se[i, j], n_beds[i, j] = np.mean(per_bed), standard_error(per_bed), len(per_bed)
    first = records[0]
    return ForceMap(speeds=speeds, depth=(edges[:-1] + edges[1:]) / 2, force=force, force_se=force_se,
                    n_beds=n_beds, diameter=first.diameter, mass=first.mass, areal_density=first.areal_density)


def mean_force(record: IntrusionRecord, top: float, bottom: float) -> float:
    """A record's force [N] averaged from depth ``top`` to ``bottom`` [m]: at constant speed, over time."""
    inside = (record.depth >= top) & (record.depth <= bottom)
    return float(np.mean(record.force[inside])) if inside.any() else math.nan


def binned_mean(depth: np.ndarray, value: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The mean of ``value`` over the samples whose depth falls in each bin [edges[j], edges[j+1]) (NaN where
    none does): at constant speed, the time average over the bin."""
    j = np.searchsorted(edges, depth, side="right") - 1
    inside = (j >= 0) & (j < len(edges) - 1)
    sums = np.bincount(j[inside], weights=value[inside], minlength=len(edges) - 1)
    counts = np.bincount(j[inside], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / counts, np.nan)


@dataclass(frozen=True)
class SlopeFit:
    """F = intercept + slope z, fitted to the map's slowest speed below the surface region."""

    speed: float          # [m/s]
    surface: float        # the depth [m] above which the points are left out
    slope: float          # k [N/m]
    slope_se: float
    intercept: float      # [N]
    n_points: int

    def k_over_m(self, mass: float) -> tuple[float, float]:
        """k/m [1/s^2] and its standard error."""
        return self.slope / mass, self.slope_se / mass


def quasi_static_slope(fmap: ForceMap, surface: float, speed_index: int = 0) -> SlopeFit:
    """The quasi-static branch F_qs(z): the map at its slowest speed (``speed_index``), a line fitted past
    ``surface`` [m] (linear in depth past a surface region of about one intruder size: Brzinski, Mayor &
    Durian 2013), weighted by each bin's error over realizations where every bin has one."""
    z, f, se = fmap.depth, fmap.force[speed_index], fmap.force_se[speed_index]
    keep = (z >= surface) & np.isfinite(f)
    if keep.sum() < 3:
        raise ValueError(f"quasi_static_slope: {int(keep.sum())} depth bins below {surface:g} m; need 3")
    w = 1 / se[keep] if np.all(np.isfinite(se[keep]) & (se[keep] > 0)) else None
    (slope, intercept), cov = np.polyfit(z[keep], f[keep], 1, w=w, cov="unscaled" if w is not None else True)
    return SlopeFit(speed=float(fmap.speeds[speed_index]), surface=surface, slope=float(slope),
                    slope_se=float(math.sqrt(cov[0, 0])), intercept=float(intercept), n_points=int(keep.sum()))


@dataclass(frozen=True)
class DragFit:
    """F(z, v) - F_qs(z) = C'(z) v^2 at each depth bin and jointly: C' [N s^2/m^2] = m/d1 = C rho_A D_b."""

    depth: np.ndarray        # [m]
    coefficient: np.ndarray  # C'(z)
    coefficient_se: np.ndarray
    exponent: np.ndarray     # n(z) of F - F_qs ~ v^n, where every speed's excess is positive
    joint: float             # one C' for every depth
    joint_se: float
    mass: float
    diameter: float
    areal_density: float

    @property
    def drag_length(self) -> float:
        """d1 = m / C' [m] of the joint coefficient."""
        return self.mass / self.joint if self.joint > 0 else math.inf

    @property
    def C(self) -> float:
        """The 2D drag coefficient C = C' / (rho_A D_b) (NaN without the bed's areal density)."""
        return self.joint / (self.areal_density * self.diameter)


def drag_coefficients(fmap: ForceMap, reference: int = 0, surface: float = 0.0) -> DragFit:
    """At each depth, the excess over the ``reference`` (slowest) speed against v^2 - v_ref^2, a line through
    0 weighted by the errors where there are some; the exponent from log(excess) against log(v) over the
    faster speeds; the joint C' over every speed and every depth from ``surface`` [m] down, each point
    counted alike (weights from standard errors over a few beds are noisy themselves: on 4 beds they let
    one bin dominate, and leaving one bed out moved a weighted joint C' from 0.09 to 0.17)."""
    v = fmap.speeds
    faster = np.arange(len(v)) != reference
    if faster.sum() < 1:
        raise ValueError("drag_coefficients: needs at least two speeds")
    x = v[faster] ** 2 - v[reference] ** 2
    excess = fmap.force[faster] - fmap.force[reference]
    se = np.sqrt(fmap.force_se[faster] ** 2 + fmap.force_se[reference] ** 2)
    coef, coef_se, expo = (np.full(len(fmap.depth), np.nan) for _ in range(3))
    for j in range(len(fmap.depth)):
        c, s = _through_origin(x, excess[:, j], se[:, j])
        coef[j], coef_se[j] = c, s
        y = excess[:, j]
        if faster.sum() >= 2 and np.all(y > 0):
            expo[j] = stats.linregress(np.log(v[faster]), np.log(y)).slope
    ok = np.isfinite(excess) & (fmap.depth >= surface)[None, :]
    joint, joint_se = _through_origin(np.broadcast_to(x[:, None], excess.shape)[ok], excess[ok],
                                      np.full(int(ok.sum()), np.nan))
    return DragFit(depth=fmap.depth, coefficient=coef, coefficient_se=coef_se, exponent=expo, joint=joint,
                   joint_se=joint_se, mass=fmap.mass, diameter=fmap.diameter, areal_density=fmap.areal_density)


def _through_origin(x: np.ndarray, y: np.ndarray, se: np.ndarray) -> tuple[float, float]:
    """y = c x by least squares (weighted by 1/se^2 where every se is finite and positive), c and its error."""
    ok = np.isfinite(y)
    x, y, se = x[ok], y[ok], se[ok]
    if len(x) == 0 or not np.any(x):
        return math.nan, math.nan
    w = 1 / se**2 if np.all(np.isfinite(se) & (se > 0)) else np.ones_like(x)
    c = float(np.sum(w * x * y) / np.sum(w * x * x))
    if np.all(np.isfinite(se) & (se > 0)):
        return c, float(1 / math.sqrt(np.sum(w * x * x)))
    resid = y - c * x
    dof = len(x) - 1
    return c, float(math.sqrt(np.sum(resid**2) / dof / np.sum(x * x))) if dof > 0 else math.nan


@dataclass(frozen=True)
class FreeFallPrediction:
    """The driven map's law integrated from impact speeds: m dv/dt = m g - F(s, v) (s the depth, v > 0 down)."""

    impact_speed: np.ndarray     # [m/s]
    final_depth: np.ndarray      # [m]; NaN where the law does not stop it within the map's reach x 3
    stop_time: np.ndarray        # [s]
    final_depth_ci68: np.ndarray  # (n, 2) [m]: the map redrawn within its errors over realizations


def map_law(fmap: ForceMap, force: np.ndarray | None = None):
    """F(s, v) [N] from the map: linear in depth and in v^2 between its points, linear beyond them (the
    slowest speed's force below it: the quasi-static branch)."""
    table = fmap.force if force is None else force
    interp = RegularGridInterpolator((fmap.speeds ** 2, fmap.depth), table, bounds_error=False, fill_value=None)
    v2_min = float(fmap.speeds[0] ** 2)

    def F(s: float, v: float) -> float:
        return float(interp([[max(v * v, v2_min), s]])[0])
    return F


def predict_free_fall(fmap: ForceMap, impact_speeds, gravity: float, n_draws: int = 100,
                      seed: int = 0) -> FreeFallPrediction:
    """Integrate the map's law from each impact speed [m/s] to rest (solve_ivp, a stop event at v = 0); the
    68 % interval from ``n_draws`` maps drawn within each point's standard error over realizations."""
    v0 = np.asarray(impact_speeds, dtype=float)
    reach = 3 * float(fmap.depth[-1])

    def integrate(F) -> tuple[np.ndarray, np.ndarray]:
        depth, t_stop = np.full(len(v0), np.nan), np.full(len(v0), np.nan)
        for i, u in enumerate(v0):
            if u <= 0 and F(0.0, 0.0) >= fmap.mass * gravity:
                depth[i], t_stop[i] = 0.0, 0.0
                continue
            rhs = lambda t, y: [y[1], gravity - F(y[0], y[1]) / fmap.mass]  # noqa: E731
            stop = lambda t, y: y[1]  # noqa: E731
            stop.terminal, stop.direction = True, -1
            deep = lambda t, y: y[0] - reach  # noqa: E731
            deep.terminal = True
            sol = solve_ivp(rhs, (0.0, 10.0), [0.0, max(u, 1e-9)], events=(stop, deep), rtol=1e-7, atol=1e-10,
                            max_step=1e-3)
            if sol.t_events[0].size:
                depth[i], t_stop[i] = sol.y_events[0][0][0], sol.t_events[0][0]
        return depth, t_stop

    depth, t_stop = integrate(map_law(fmap))
    rng = np.random.default_rng(seed)
    se = np.nan_to_num(fmap.force_se)
    draws = np.array([integrate(map_law(fmap, fmap.force + se * rng.standard_normal(se.shape)))[0]
                      for _ in range(n_draws)]) if n_draws else np.full((1, len(v0)), np.nan)
    with np.errstate(all="ignore"):
        ci = np.nanpercentile(draws, [16, 84], axis=0).T if np.isfinite(draws).any() else np.full((len(v0), 2), np.nan)
    return FreeFallPrediction(impact_speed=v0, final_depth=depth, stop_time=t_stop, final_depth_ci68=ci)


@dataclass(frozen=True)
class EntryTransient:
    """One driven run's entry: its force's peak within ``window`` of the surface and where it relaxes."""

    speed: float           # [m/s]
    seed: int
    peak_force: float      # [N], of the force averaged over depth bins (one step's impulse is the solver's)
    peak_depth: float      # [m]
    relax_depth: float     # [m]: the first depth past the peak where the binned force is half the peak;
                           # NaN where it never falls that far (no transient: the force keeps rising)

    @property
    def relax_time(self) -> float:
        """[s] from first contact: at constant speed, depth / speed."""
        return self.relax_depth / self.speed


def entry_transients(records: list[IntrusionRecord], bin_width: float, window: float) -> list[EntryTransient]:
    """Each record's entry transient, on its force averaged over depth bins of ``bin_width`` [m]: the
    largest bin within ``window`` [m] of the surface, and the depth at which the force, past it, first
    falls to half of it (linear between bin centres)."""
    out = []
    for r in records:
        edges = np.arange(0.0, float(np.max(r.depth)) + 1e-12, bin_width)
        f = binned_mean(r.depth, r.force, edges)
        z = (edges[:-1] + edges[1:]) / 2
        inside = np.nonzero((z <= window) & np.isfinite(f))[0]
        if not len(inside):
            continue
        j = int(inside[np.argmax(f[inside])])
        below = np.nonzero(np.isfinite(f[j:]) & (f[j:] <= f[j] / 2))[0]
        relax = math.nan
        if len(below):
            k = j + int(below[0])
            relax = float(np.interp(f[j] / 2, [f[k], f[k - 1]], [z[k], z[k - 1]]))
        out.append(EntryTransient(speed=r.speed, seed=r.seed, peak_force=float(f[j]), peak_depth=float(z[j]),
                                  relax_depth=relax))
    return out


def crossover_depths(fmap: ForceMap, reference: int = 0) -> np.ndarray:
    """At each speed (not the ``reference``, the slowest), the depth [m] at which the speed-dependent part
    F(z, v) - F_qs(z) falls to the quasi-static branch F_qs(z) itself, the first time (linear between bins):
    above it the force depends mostly on speed, below it mostly on depth, in the sense of Roth, Han & Jaeger
    (PRL 2021), whose crossover time is this depth / v. NaN where the excess stays above F_qs over the whole
    map (the crossover is deeper than the map), 0 where it never exceeds it."""
    qs = fmap.force[reference]
    out = np.full(len(fmap.speeds), np.nan)
    for i in range(len(fmap.speeds)):
        if i == reference:
            continue
        gap = (fmap.force[i] - qs) - qs          # > 0: the speed's part dominates
        ok = np.isfinite(gap)
        z, gap = fmap.depth[ok], gap[ok]
        if not len(z):
            continue
        if gap[0] <= 0:
            out[i] = 0.0
            continue
        after = np.nonzero(gap <= 0)[0]
        if len(after):
            k = int(after[0])
            out[i] = float(np.interp(0.0, [gap[k], gap[k - 1]], [z[k], z[k - 1]]))
    return out
