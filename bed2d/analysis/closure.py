"""A force law that closes: fitted on the drops' kinetic energy against depth, judged by the drops it came from.

The law, with s = -z >= 0 the depth and v > 0 downward (per unit mass):

    at first contact  v: v0 -> r v0,
    then              dv/dt = g - F(s)/m - c(s) v^2      until v = 0.

Per unit mass the kinetic energy K = v^2/2 obeys dK/ds = g - F/m - 2 c K, so
along a recorded path

    K(s) - g s = r^2 K0 - int_0^s F/m ds' - int_0^s c(s') v(s')^2 ds',

which is linear in r^2 and in every coefficient of F/m and c once the
measured v^2 stands in the last integral (the energy-depth method of Clark &
Behringer, EPL 101, 64001, 2013). Integrated, it is robust to the spikes of
a(s) that rigid contacts give. A :class:`LawForm` names the basis of F/m and
of c: the tabulated law (linear between grid points, constant beyond them),
the paper's k|z| with one d1, and that law with an entry loss and a friction
offset. :func:`closure` integrates a fitted law from each drop's impact speed
and compares its final depth, stop time and z(t) with the drop's, in sample
and leaving out one bed realization at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import lsq_linear

from .drops import AnalysisError, DropData

PATH_STEP = 0.01
"""Step of the fine depth grid the energy integrals run on, in D_b."""
SAMPLE_STEP = 0.05
"""Depth between the energy samples each drop contributes to the fit, in D_b."""
GRID_STEP = 0.25
"""Spacing of the tabulated law's depth grid, in D_b: two grains. The default's drops do not resolve
it: leaving one bed out, the tabulated law closes no better than F0 + k s with one c
(docs/validation.md, section 7), so a finer grid would fit noise."""
LAW_DT = 1e-4
"""Time step [s] of the law's integration (RK4), the simulation's own; halving it moves a final depth
by under 1e-4 relative (tested)."""


@dataclass(frozen=True)
class LawForm:
    """A law's shape: F/m = sum_j F_j f_j(s), c = sum_j c_j h_j(s), and whether r is fitted (else r = 1).

    One subclass a form says its bases, the bounds of its coefficients, how to evaluate it and what its
    numbers mean; the fit and the integration are written once for all of them.
    """

    name: str
    description: str
    entry: bool                    # fit r

    def grid(self, drops: list[DropData]) -> np.ndarray:
        """The law's depth grid [m] (empty: a parametric form has none)."""
        return np.zeros(0)

    def F_basis(self, s: np.ndarray, grid: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def c_basis(self, s: np.ndarray, grid: np.ndarray) -> np.ndarray:
        return np.ones((len(s), 1))  # one c = 1/d1

    def F_lower_bounds(self, n_F: int) -> np.ndarray:
        """Least values of the F coefficients in the fit (F/m >= 0 unless a form says otherwise)."""
        return np.zeros(n_F)

    def F_increments(self, n_F: int) -> np.ndarray:
        """The F coefficients as a matrix times the fitted unknowns (the identity: the coefficients themselves)."""
        return np.eye(n_F)

    def evaluators(self, grid: np.ndarray, F_coef: np.ndarray, c_coef: np.ndarray):
        """F/m and c as fast functions of depth arrays (the integration's inner loop)."""
        k, c0 = float(F_coef[-1]), float(c_coef[0])
        return (lambda s: k * s), (lambda s: c0)

    def parameters(self, F_coef: np.ndarray, c_coef: np.ndarray, r: float, g: float, diameter: float) -> dict:
        """The fitted numbers, dimensionless too."""
        k, c = float(F_coef[-1]), float(c_coef[0])
        return {"k_over_m": k, "(k/m)/(g/D_b)": k * diameter / g, "c": c, "d1": 1 / c if c > 0 else math.inf,
                "D_b/d1": c * diameter, "entry_speed_ratio": float(r)}


@dataclass(frozen=True)
class PaperLaw(LawForm):
    """The paper's F = k s and one d1."""

    def F_basis(self, s, grid):
        return s[:, None]


@dataclass(frozen=True)
class OffsetLaw(LawForm):
    """F = F0 + k s and one d1: a friction offset at the surface, which may be negative."""

    def F_basis(self, s, grid):
        return np.column_stack([np.ones_like(s), s])

    def F_lower_bounds(self, n_F):
        return np.array([-np.inf, 0.0])

    def evaluators(self, grid, F_coef, c_coef):
        F0, k, c0 = float(F_coef[0]), float(F_coef[1]), float(c_coef[0])
        return (lambda s: F0 + k * s), (lambda s: c0)

    def parameters(self, F_coef, c_coef, r, g, diameter):
        F0 = float(F_coef[0])
        return {**super().parameters(F_coef, c_coef, r, g, diameter), "F0_over_m": F0, "F0/(m g)": F0 / g}


@dataclass(frozen=True)
class TabulatedLaw(LawForm):
    """F/m and c on a depth grid, linear between its points and constant beyond; F never falls with depth."""

    grid_step: float = GRID_STEP   # D_b

    def grid(self, drops):
        """Every grid_step D_b from 0 to the deepest final depth [m]."""
        D = drops[0].diameter
        reach = max(d.final_depth for d in drops) / D
        top = max(self.grid_step, math.ceil(reach / self.grid_step - 1e-9) * self.grid_step)
        return np.arange(0.0, top + 1e-9, self.grid_step) * D

    def F_basis(self, s, grid):
        return hat_basis(s, grid)

    def c_basis(self, s, grid):
        return hat_basis(s, grid)

    def F_increments(self, n_F):
        # F_j = sum of increments >= 0. Without this the deepest grid points, which only the last
        # moments of the fastest drops see, can take F = 0 there and let the law sink forever.
        return np.tril(np.ones((n_F, n_F)))

    def evaluators(self, grid, F_coef, c_coef):
        # the hat coefficients are the table's values, so np.interp is the law itself
        return (lambda s: np.interp(s, grid, F_coef)), (lambda s: np.interp(s, grid, c_coef))

    def parameters(self, F_coef, c_coef, r, g, diameter):
        return {}


FORMS = (
    TabulatedLaw("tabulated", "F(s)/m and c(s) tabulated every 0.25 D_b, entry ratio r", True),
    PaperLaw("paper", "the paper's k|z| and one d1 (r = 1)", False),
    OffsetLaw("paper_entry", "F0 + k|z|, one d1, entry ratio r", True),
)
"""The forms compared. forcelaw.json's "law" is the one that closes best out of sample; the first's
depth grid carries every form's tables."""


def hat_basis(s: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Hat functions on ``grid`` at depths s: linear between grid points, constant beyond its ends."""
    s = np.clip(np.asarray(s, dtype=float), grid[0], grid[-1])
    j = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, len(grid) - 2)
    w = (s - grid[j]) / (grid[j + 1] - grid[j])
    B = np.zeros((len(s), len(grid)))
    B[np.arange(len(s)), j] = 1 - w
    B[np.arange(len(s)), j + 1] += w
    return B


@dataclass(frozen=True)
class FittedLaw:
    """A fitted law (SI units): evaluate it, integrate it, write it out."""

    form: LawForm
    grid: np.ndarray          # m; empty unless tabulated
    F_coef: np.ndarray        # m/s^2 (and 1/s^2 for k)
    c_coef: np.ndarray        # 1/m
    entry_speed_ratio: float  # r
    gravity: float            # g of the drops it was fitted to [m/s^2]

    def F_over_m(self, s) -> np.ndarray:
        """F(s)/m [m/s^2]."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return self._evaluators()[0](s) + np.zeros_like(s)

    def c(self, s) -> np.ndarray:
        """c(s) [1/m]."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return self._evaluators()[1](s) + np.zeros_like(s)

    def integrate(self, v0, t_out=None, dt: float = LAW_DT, t_max: float = 2.0,
                  s_max: float = math.inf) -> dict[str, np.ndarray]:
        """From each impact speed v0 [m/s]: final depth [m], stop time [s] and, at times t_out, z [m].

        Vectorized RK4 over the speeds. A projectile the law holds at rest (F/m >= g, v = 0) stops there;
        one still moving at t_max or below s_max keeps the depth it reached, with a NaN stop time.
        """
        v0 = np.atleast_1d(np.asarray(v0, dtype=float))
        F, c = self._evaluators()
        s, v = np.zeros_like(v0), self.entry_speed_ratio * v0
        g = self.gravity
        moving = (v > 0) | (F(s) < g)
        t_stop = np.where(moving, np.nan, 0.0)
        t_out = np.asarray([] if t_out is None else t_out, dtype=float)
        z_out = np.full((len(v0), len(t_out)), np.nan)
        z_out[:, t_out <= 0] = 0.0

        def acc(s_, v_):
            return g - F(s_) - c(s_) * v_ * v_

        t = 0.0
        while moving.any() and t < t_max:
            i = np.nonzero(moving)[0]
            si, vi = s[i], v[i]
            k1v = acc(si, vi)
            k2v = acc(si + dt / 2 * vi, vi + dt / 2 * k1v)
            k3v = acc(si + dt / 2 * (vi + dt / 2 * k1v), vi + dt / 2 * k2v)
            k4v = acc(si + dt * (vi + dt / 2 * k2v), vi + dt * k3v)
            v_new = vi + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            s_new = si + dt / 6 * (vi + 2 * (vi + dt / 2 * k1v) + 2 * (vi + dt / 2 * k2v) + (vi + dt * k3v))
            stops = v_new <= 0
            frac = np.where(stops, vi / np.maximum(vi - v_new, 1e-300), 1.0)  # linear in the last step
            s_new = np.where(stops, si + frac * (s_new - si), s_new)
            t_stop[i[stops]] = t + frac[stops] * dt
            for j in np.nonzero((t_out > t) & (t_out <= t + dt))[0]:
                z_out[i, j] = -(si + (t_out[j] - t) / dt * (s_new - si))
            s[i], v[i] = s_new, np.where(stops, 0.0, v_new)
            moving[i[stops | (s_new > s_max)]] = False
            t += dt
        after = t_out[None, :] >= np.nan_to_num(t_stop, nan=np.inf)[:, None]
        z_out = np.where(after, -s[:, None], z_out)
        return {"final_depth": s, "stop_time": t_stop, "z": z_out}

    def _evaluators(self):
        return self.form.evaluators(self.grid, self.F_coef, self.c_coef)

    def to_json(self, diameter: float, depth: np.ndarray | None = None) -> dict:
        """The law as tables on a depth grid (its own, else ``depth``) that anyone can integrate without bed2d."""
        depth = self.grid if len(self.grid) else depth
        if depth is None or not len(depth):
            depth = np.linspace(0.0, 2.0 * diameter, 9)
        return {"form": self.form.name, "description": self.form.description,
                "equation": "v -> entry_speed_ratio v at contact, then dv/dt = g - F_over_m(s) - c(s) v^2 "
                            "(s the depth, v > 0 down) until v = 0", "g": self.gravity,
                "depth": depth.tolist(), "depth/D_b": (depth / diameter).tolist(),
                "F_over_m": self.F_over_m(depth).tolist(), "c": self.c(depth).tolist(),
                "entry_speed_ratio": self.entry_speed_ratio,
                "interpolation": "F_over_m and c linear between depth points, constant beyond the last",
                "units": {"depth": "m", "F_over_m": "m/s^2", "c": "1/m", "entry_speed_ratio": "1", "g": "m/s^2"}}

    def as_table(self, grid: np.ndarray) -> "FittedLaw":
        """This law as the tabulated form on ``grid``: linear between its points, constant beyond."""
        return FittedLaw(form=FORMS[0], grid=grid, F_coef=self.F_over_m(grid), c_coef=self.c(grid),
                         entry_speed_ratio=self.entry_speed_ratio, gravity=self.gravity)

    def parameters(self, diameter: float) -> dict:
        """The fitted numbers of a parametric form, dimensionless too (empty for the tabulated one)."""
        return self.form.parameters(self.F_coef, self.c_coef, self.entry_speed_ratio, self.gravity, diameter)


@dataclass(frozen=True)
class EnergyPath:
    """One drop's energy-depth equation rows, weighted: y = X p, with p = (r^2, F coefficients, c coefficients)."""

    X: np.ndarray
    y: np.ndarray


def energy_path(d: DropData, form: LawForm, grid: np.ndarray) -> EnergyPath | None:
    """The drop's rows of the energy-depth equation, sampled every SAMPLE_STEP D_b from contact to rest."""
    D = d.diameter
    m = (d.t >= 0) & (d.t <= d.stop_time)
    if m.sum() < 3 or not math.isfinite(d.stop_time):
        return None
    s = np.maximum.accumulate(np.maximum(-d.z[m], 0.0))  # a rebound does not take depth back
    n_steps = math.ceil(s[-1] / (PATH_STEP * D) - 1e-9)
    if n_steps < 2:
        return None
    sf = np.linspace(0.0, s[-1], n_steps + 1)  # ends at the final depth: the K = 0 row is in
    v2 = np.interp(sf, s, d.v[m] ** 2)
    Fb, cb = form.F_basis(sf, grid), form.c_basis(sf, grid) * v2[:, None]
    Phi = cumulative_trapezoid(Fb, sf, axis=0, initial=0.0)   # int_0^s f_j
    Psi = cumulative_trapezoid(cb, sf, axis=0, initial=0.0)   # int_0^s h_j v^2
    K0 = 0.5 * d.impact_speed ** 2
    every = max(1, round(SAMPLE_STEP / PATH_STEP))
    pick = np.unique(np.append(np.arange(0, len(sf), every), len(sf) - 1))  # the rest point always
    X = np.hstack([np.full((len(pick), 1), K0 if form.entry else 0.0), -Phi[pick], -Psi[pick]])
    y = 0.5 * v2[pick] - d.gravity * sf[pick] - (0.0 if form.entry else K0)
    # each sample's error relative to the energy left there (plus g D_b), so the slow end of a drop,
    # which sets where it stops, counts as much as its fast start; every drop counts alike
    w = 1.0 / (math.sqrt(len(pick)) * (0.5 * v2[pick] + d.gravity * D))
    return EnergyPath(X=X * w[:, None], y=y * w)


def fit_law(drops: list[DropData], form: LawForm, grid: np.ndarray | None = None,
            paths: list[EnergyPath] | None = None) -> FittedLaw:
    """Least squares on the energy-depth rows of ``drops``, with c >= 0, 0 <= r <= 1 and the form's own
    bounds on F: F/m >= 0 for the paper's k s and the tabulated law (which also never falls with depth),
    F0 unbounded in F0 + k s."""
    grid = form.grid(drops) if grid is None else grid
    paths = [p for p in (paths or [energy_path(d, form, grid) for d in drops]) if p is not None]
    if not paths:
        raise AnalysisError("no drop reaches below the surface: nothing to fit a law on")
    X = np.vstack([p.X for p in paths])
    y = np.concatenate([p.y for p in paths])
    n_F = form.F_basis(np.zeros(1), grid).shape[1]
    lo = np.zeros(X.shape[1])
    hi = np.full(X.shape[1], np.inf)
    hi[0] = 1.0 if form.entry else np.inf
    if not form.entry:
        lo[0], hi[0] = 0.0, 1e-12  # the column is 0; keep r^2 pinned
    lo[1:1 + n_F] = form.F_lower_bounds(n_F)
    rise = np.eye(X.shape[1])
    rise[1:1 + n_F, 1:1 + n_F] = form.F_increments(n_F)
    p = rise @ lsq_linear(X @ rise, y, bounds=(lo, hi)).x
    return FittedLaw(form=form, grid=grid, F_coef=p[1:1 + n_F], c_coef=p[1 + n_F:],
                     entry_speed_ratio=math.sqrt(max(p[0], 0.0)) if form.entry else 1.0, gravity=drops[0].gravity)


@dataclass
class Closure:
    """How well one form, fitted to a set of drops, gives them back (relative errors of the final depth)."""

    law: FittedLaw
    impact_speed: np.ndarray           # v0 of each drop [m/s]
    final_depth: np.ndarray            # its measured final depth [m]
    depth_error: np.ndarray            # predicted / measured - 1, in sample
    depth_error_out: np.ndarray        # the same, each realization predicted by a law fitted without it
    stop_time_error: np.ndarray        # in sample
    z_rms: np.ndarray                  # rms of z_law(t) - z(t) over each drop's motion [m], in sample; inf
                                       # where the law does not stop the drop within caps (a failure)
    diameter: float                    # D_b [m]
    caps: dict                         # t_max, s_max: where a law that never stops is cut
    seeds: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # each drop's bed realization
    profile_ci68: dict = field(default_factory=dict)  # F_over_m, c, r: 16th and 84th percentiles over realizations

    def summary(self) -> dict:
        """Median and largest relative error (absolute values) in and out of sample; the z(t) rms."""
        return {"final_depth_in_sample": stats_of(self.depth_error),
                "final_depth_out_of_sample": stats_of(self.depth_error_out),
                "stop_time_in_sample": stats_of(self.stop_time_error),
                # a drop the law does not stop counts as infinitely far off, never as left out
                "z_rms/D_b_median": float(np.median(self.z_rms)) / self.diameter if len(self.z_rms) else math.nan,
                "not_stopped": int(np.sum(np.isinf(self.z_rms)))}


def stats_of(e: np.ndarray) -> dict:
    """Median and largest absolute value of the finite relative errors ``e``."""
    e = np.abs(e[np.isfinite(e)])
    return {"median": float(np.median(e)) if len(e) else math.nan, "max": float(e.max()) if len(e) else math.nan}


def closure(drops: list[DropData], form: LawForm = FORMS[0], n_resamples: int = 100, seed: int = 0) -> Closure:
    """Fit ``form`` to ``drops``; integrate it from each drop's impact speed; errors in and out of sample.

    Out of sample: one bed realization at a time is left out of the fit and predicted (needs 2 or more).
    The tabulated profile's 68 % band comes from resampling whole realizations (3 or more).
    """
    grid = form.grid(drops)
    paths = [energy_path(d, form, grid) for d in drops]
    law = fit_law(drops, form, grid, paths)
    v0 = np.array([d.impact_speed for d in drops])
    measured = np.array([d.final_depth for d in drops])
    t_stop = np.array([d.stop_time for d in drops])
    # a law that does not stop the projectile is cut where no drop went: its depth there is the error
    caps = {"t_max": 3 * float(np.nanmax(t_stop)) + 0.05, "s_max": 3 * float(measured.max()) + drops[0].diameter}
    pred = law.integrate(v0, **caps)
    seeds = np.array([d.seed for d in drops])
    unique = np.unique(seeds)
    out = np.full(len(drops), np.nan)
    if len(unique) >= 2:
        for s in unique:
            keep = seeds != s
            sub = fit_law([d for d, k in zip(drops, keep) if k], form, grid,
                          [p for p, k in zip(paths, keep) if k])
            out[~keep] = sub.integrate(v0[~keep], **caps)["final_depth"] / measured[~keep] - 1
    res = Closure(law=law, impact_speed=v0, final_depth=measured,
                  depth_error=pred["final_depth"] / measured - 1, depth_error_out=out,
                  stop_time_error=pred["stop_time"] / t_stop - 1, z_rms=_z_rms(law, drops, caps),
                  diameter=drops[0].diameter, caps=caps, seeds=seeds)
    if len(unique) >= 3 and n_resamples:
        res.profile_ci68 = _profile_band(drops, paths, form, grid, seeds, unique, n_resamples, seed)
    return res


def _z_rms(law: FittedLaw, drops: list[DropData], caps: dict) -> np.ndarray:
    """rms of the law's z(t) minus the drop's every millisecond, from contact to the drop's rest [m];
    inf for a drop the law does not stop within ``caps``."""
    end = np.array([d.stop_time if math.isfinite(d.stop_time) else d.t[-1] for d in drops])
    t = np.arange(0.0, end.max() + 1e-3, 1e-3)
    pred = law.integrate([d.impact_speed for d in drops], t_out=t, **caps)
    out = []
    for i, d in enumerate(drops):
        if not math.isfinite(pred["stop_time"][i]):
            out.append(math.inf)
            continue
        w = t <= end[i]
        out.append(float(np.sqrt(np.mean((pred["z"][i, w] - np.interp(t[w], d.t, d.z)) ** 2))))
    return np.array(out)


def _profile_band(drops, paths, form, grid, seeds, unique, n, seed) -> dict:
    rng = np.random.default_rng(seed)
    rows = {s: np.nonzero(seeds == s)[0] for s in unique}
    F, c, r = [], [], []
    for _ in range(n):
        idx = np.concatenate([rows[s] for s in rng.choice(unique, len(unique))])
        law = fit_law([drops[i] for i in idx], form, grid, [paths[i] for i in idx])
        F.append(law.F_over_m(grid if len(grid) else np.zeros(1)))
        c.append(law.c(grid if len(grid) else np.zeros(1)))
        r.append(law.entry_speed_ratio)
    def band(x):
        return np.percentile(np.array(x), [16, 84], axis=0).tolist()
    return {"F_over_m": band(F), "c": band(c), "entry_speed_ratio": band(r), "n_resamples": n}


@dataclass
class LawComparison:
    """Every form of FORMS fitted to the same drops and closed on them."""

    closures: dict[str, Closure]

    @property
    def best(self) -> Closure:
        """The form with the smallest median error of the final depth out of sample (in sample below
        2 realizations): the law forcelaw.json carries."""
        def key(c: Closure):
            s = c.summary()
            out = s["final_depth_out_of_sample"]["median"]
            return out if math.isfinite(out) else s["final_depth_in_sample"]["median"]
        return min(self.closures.values(), key=key)

    @cached_property
    def written(self) -> tuple[FittedLaw, np.ndarray]:
        """The best law as forcelaw.json writes it (tables on the tabulated grid), and the relative errors
        of the final depths that integrating those tables gives: what anyone reading the file gets."""
        best = self.best
        table = best.law.as_table(self.closures[FORMS[0].name].law.grid)
        return table, table.integrate(best.impact_speed, **best.caps)["final_depth"] / best.final_depth - 1

    def to_json(self, diameter: float) -> dict:
        """forcelaw.json's "law" (the best form, as tables on the tabulated grid) and "laws" (each form)."""
        grid = self.closures[FORMS[0].name].law.grid
        laws = {}
        for name, c in self.closures.items():
            laws[name] = {**c.law.to_json(diameter, grid), "parameters": c.law.parameters(diameter),
                          "closure": c.summary(), "profile_ci68": c.profile_ci68}
        table, errors = self.written
        return {"law": {**table.to_json(diameter), "fitted_form": self.best.law.form.name,
                        "closure": {**self.headline(),
                                    "definition": "|predicted / measured - 1| of the final depth: out of sample, "
                                    "the form fitted without each bed realization predicts that bed (the "
                                    "headline); in sample, these tables integrated onto the drops they were "
                                    "fitted to", "n_drops": len(errors),
                                    "n_realizations": int(len(np.unique(self.best.seeds)))}},
                "laws": laws}

    def headline(self) -> dict:
        """The best law's final-depth errors: out of sample (leave one bed out; NaN below 2 beds) and in
        sample as forcelaw.json's tables give them, median and worst."""
        return {"final_depth_out_of_sample": self.best.summary()["final_depth_out_of_sample"],
                "final_depth_in_sample": stats_of(self.written[1])}


def compare_laws(drops: list[DropData], n_resamples: int = 100, seed: int = 0) -> LawComparison:
    """:func:`closure` of every form in FORMS on ``drops``."""
    return LawComparison({f.name: closure(drops, f, n_resamples=n_resamples, seed=seed) for f in FORMS})
