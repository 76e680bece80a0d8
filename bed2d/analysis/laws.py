"""The closed laws' forms and a fitted law: F(s)/m and c(s) on their bases, evaluated, integrated, written out.

The law, with s = -z >= 0 the depth and v > 0 downward (per unit mass): at first contact v: v0 -> r v0,
then dv/dt = g - F(s)/m - c(s) v^2 until v = 0. A :class:`LawForm` names the bases of F/m and of c (one
small class a form); :class:`FittedLaw` is a form with its coefficients. :mod:`.closure` fits them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .drops import DropData

GRID_STEP = 0.25
"""Spacing of the tabulated law's depth grid, in D_b: two grains. The default's drops do not resolve
it: leaving one bed out, the tabulated law closes no better than F0 + k s with one c
(docs/validation.md, section 7), so a finer grid would fit noise."""
SMOOTHNESS = 1.0
"""Weight of the tabulated law's smoothness penalty (:meth:`TabulatedLaw.penalty`), chosen by cross-validation
over beds (bed2d.analysis.closure.smoothness_cv; docs/validation.md, section 7)."""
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

    def c_ties(self, grid: np.ndarray, reach: float) -> np.ndarray:
        """The c coefficients as a matrix times the fitted unknowns, for drops that reach ``reach`` [m]
        deep (the identity: each coefficient fitted on its own)."""
        return np.eye(len(grid) if len(grid) else 1)

    def penalty(self, grid: np.ndarray, n_F: int, n_c: int, gravity: float, diameter: float) -> np.ndarray:
        """Rows of a penalty on the coefficients (r^2, F, c), added to the fit's least squares as rows
        that should be 0, weighted as one drop's energy rows are (none: a form fitted on the data alone)."""
        return np.zeros((0, 1 + n_F + n_c))

    def evaluators(self, grid: np.ndarray, F_coef: np.ndarray, c_coef: np.ndarray):
        """F/m and c as fast functions of depth arrays (the integration's inner loop)."""
        k, c0 = float(F_coef[-1]), float(c_coef[0])
        return (lambda s: k * s), (lambda s: c0)

    def row_terms(self, grid: np.ndarray, F_rows: np.ndarray, c_rows: np.ndarray):
        """(F/m, c) as a function of (s, rows), row i with its own coefficients F_rows[i], c_rows[i] (several
        laws of this form integrated together): the bases times each row's coefficients."""
        return lambda s, rows: (np.einsum("ij,ij->i", self.F_basis(s, grid), F_rows[rows]),
                                np.einsum("ij,ij->i", self.c_basis(s, grid), c_rows[rows]))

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
    """F/m and c on a depth grid, linear between its points and constant beyond; F never falls with depth;
    their curvature penalized with weight ``smoothness`` (0: none; large: F/m and c straight lines)."""

    grid_step: float = GRID_STEP   # D_b
    smoothness: float = SMOOTHNESS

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

    def c_ties(self, grid, reach):
        # a grid point below every final depth sees no drop move: its c (undetermined, once fitted as
        # 4e7 1/m, a wall) is that of the deepest point some drop reaches, as the table is beyond its end
        reached = max(1, int(np.searchsorted(grid, reach, side="right")))
        ties = np.eye(len(grid))[:, :reached]
        ties[reached:, reached - 1] = 1.0
        return ties

    def penalty(self, grid, n_F, n_c, gravity, diameter):
        # second differences of F/(m g) and of c D_b, both dimensionless: a straight line costs nothing,
        # so the penalty pulls the table towards F0 + k s and a c linear in depth, never towards 0
        n = len(grid)
        rows = np.zeros((2 * max(n - 2, 0), 1 + n_F + n_c))
        for j in range(1, n - 1):
            rows[j - 1, 1 + j - 1:1 + j + 2] = np.array([1.0, -2.0, 1.0]) / gravity
            rows[n - 3 + j, 1 + n_F + j - 1:1 + n_F + j + 2] = np.array([1.0, -2.0, 1.0]) * diameter
        return self.smoothness * rows

    def evaluators(self, grid, F_coef, c_coef):
        # the hat coefficients are the table's values, so np.interp is the law itself
        return (lambda s: np.interp(s, grid, F_coef)), (lambda s: np.interp(s, grid, c_coef))

    def row_terms(self, grid, F_rows, c_rows):
        def terms(s, rows):  # np.interp with a table a row, both tables at the same points
            s = np.clip(s, grid[0], grid[-1])
            j = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, len(grid) - 2)
            w = (s - grid[j]) / (grid[j + 1] - grid[j])
            return ((1 - w) * F_rows[rows, j] + w * F_rows[rows, j + 1],
                    (1 - w) * c_rows[rows, j] + w * c_rows[rows, j + 1])
        return terms

    def parameters(self, F_coef, c_coef, r, g, diameter):
        return {}


FORMS = (
    TabulatedLaw("tabulated", "F(s)/m and c(s) tabulated every 0.25 D_b, curvature penalized, entry ratio r",
                 True),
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

        A projectile the law holds at rest (F/m >= g, v = 0) stops there; one still moving at t_max or
        below s_max keeps the depth it reached, with a NaN stop time (:func:`integrate_laws`).
        """
        return integrate_laws([self], [v0], t_out, dt, t_max, s_max)[0]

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


def integrate_laws(laws: list[FittedLaw], v0s: list, t_out=None, dt: float = LAW_DT, t_max: float = 2.0,
                   s_max: float = math.inf) -> list[dict[str, np.ndarray]]:
    """:meth:`FittedLaw.integrate` of several laws of one form and grid, each from its own impact speeds
    ``v0s[i]`` [m/s], in one RK4 loop over every (law, speed): the closure's fits that leave one bed out
    cost one loop, not one each.

    Each law's v0 -> r v0 at contact, then dv/dt = g - F(s)/m - c(s) v^2 (s the depth, v > 0 down) with
    dt [s] to v = 0, the stop placed linearly within its last step; stopped, moving at t_max [s] or below
    s_max [m], a row keeps its depth. Returns per law: final_depth [m], stop_time [s] (NaN if it did not
    stop), z [m] at t_out [s].
    """
    form, grid = laws[0].form, laws[0].grid
    if any(law.form != form or not np.array_equal(law.grid, grid) for law in laws):
        raise ValueError("integrate_laws: the laws must share one form and one depth grid")
    v0 = [np.atleast_1d(np.asarray(v, dtype=float)) for v in v0s]
    row_law = np.concatenate([np.full(len(v), i) for i, v in enumerate(v0)])
    terms = _row_terms(laws, row_law)
    g = np.array([law.gravity for law in laws])[row_law]
    s = np.zeros(len(row_law))
    v = np.array([law.entry_speed_ratio for law in laws])[row_law] * np.concatenate(v0)
    moving = (v > 0) | (terms(s, np.arange(len(s)))[0] < g)
    t_stop = np.where(moving, np.nan, 0.0)
    t_out = np.asarray([] if t_out is None else t_out, dtype=float)
    z_out = np.full((len(s), len(t_out)), np.nan)
    z_out[:, t_out <= 0] = 0.0

    t = 0.0
    while moving.any() and t < t_max:
        i = np.nonzero(moving)[0]
        si, vi, gi = s[i], v[i], g[i]

        def acc(s_, v_):
            F, c = terms(s_, i)
            return gi - F - c * v_ * v_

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
    return [{"final_depth": s[row_law == k], "stop_time": t_stop[row_law == k], "z": z_out[row_law == k]}
            for k in range(len(laws))]


def _row_terms(laws: list[FittedLaw], row_law: np.ndarray):
    """(F/m, c) at (s, rows) for rows that each follow law ``row_law[rows]``: one law's own evaluators,
    else its form's with a row's coefficients a row."""
    if len(laws) == 1:
        F1, c1 = laws[0]._evaluators()
        return lambda s, rows: (F1(s), c1(s))
    F_rows = np.array([law.F_coef for law in laws])[row_law]
    c_rows = np.array([law.c_coef for law in laws])[row_law]
    return laws[0].form.row_terms(laws[0].grid, F_rows, c_rows)
