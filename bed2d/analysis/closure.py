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
a(s) that rigid contacts give. A :class:`~.laws.LawForm` (:mod:`.laws`) names the basis of F/m and
of c: the tabulated law (linear between grid points, constant beyond them),
the paper's k|z| with one d1, and that law with an entry loss and a friction
offset. :func:`closure` integrates a fitted law from each drop's impact speed
and compares its final depth, stop time and z(t) with the drop's, in sample
and leaving out one bed realization at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import lsq_linear

from .drops import AnalysisError, DropData
from .resampling import resamples, rows_of
from .laws import FORMS, FittedLaw, LawForm, integrate_laws

PATH_STEP = 0.01
"""Step of the fine depth grid the energy integrals run on, in D_b."""
SAMPLE_STEP = 0.05
"""Depth between the energy samples each drop contributes to the fit, in D_b."""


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
            paths: list[EnergyPath] | None = None, drag: float | None = None) -> FittedLaw:
    """Least squares on the energy-depth rows of ``drops``, with c >= 0, 0 <= r <= 1 and the form's own
    bounds on F: F/m >= 0 for the paper's k s and the tabulated law (which also never falls with depth),
    F0 unbounded in F0 + k s; c where no drop reaches is tied by the form (:meth:`LawForm.c_ties`).

    drag: hold the form's one c at this value [1/m] (1/d1 measured otherwise, at fixed depths say) and fit
    the rest; a form with c tabulated is refused (ValueError)."""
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
    ties = form.c_ties(grid, max(d.final_depth for d in drops))
    n_c = ties.shape[1]
    rise = np.zeros((X.shape[1], 1 + n_F + n_c))
    rise[0, 0] = 1.0
    rise[1:1 + n_F, 1:1 + n_F] = form.F_increments(n_F)
    rise[1 + n_F:, 1 + n_F:] = ties
    lo, hi = lo[:1 + n_F + n_c], hi[:1 + n_F + n_c]
    # the penalty counts as much per drop whatever the number of drops: its weight is per drop
    P = form.penalty(grid, n_F, ties.shape[0], drops[0].gravity, drops[0].diameter)
    X, y = np.vstack([X, math.sqrt(len(paths)) * P]), np.concatenate([y, np.zeros(len(P))])
    A, held = X @ rise, np.zeros(1 + n_F + n_c)
    free = np.ones(len(held), dtype=bool)
    if drag is not None:
        if n_c != 1 or not drag >= 0:
            raise ValueError(f"drag = {drag}: a held c needs a form with one c (not {form.name}) and c >= 0")
        held[-1], free[-1] = drag, False
    held[free] = lsq_linear(A[:, free], y - A @ held, bounds=(lo[free], hi[free])).x
    p = rise @ held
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
    laws_out: list = field(default_factory=list)  # the law fitted without each realization, in seed order

    def parameters_se(self) -> dict:
        """The jackknife standard error over bed realizations of each of the law's finite scalar numbers
        (:meth:`FittedLaw.parameters`), from the fits that leave one realization out; {} below 3 of them."""
        n = len(self.laws_out)
        if n < 3:
            return {}
        each = [law.parameters(self.diameter) for law in self.laws_out]
        out = {}
        for key in (k for k, v in each[0].items() if isinstance(v, (int, float))):
            x = np.array([p[key] for p in each], dtype=float)
            if np.isfinite(x).all():
                out[key] = float(math.sqrt((n - 1) / n * np.sum((x - x.mean()) ** 2)))
        return out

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


def closure(drops: list[DropData], form: LawForm = FORMS[0], n_resamples: int = 100, seed: int = 0,
            drag: float | None = None) -> Closure:
    """Fit ``form`` to ``drops`` (its c held at ``drag``, if given: :func:`fit_law`); integrate it from each
    drop's impact speed; errors in and out of sample.

    Out of sample: one bed realization at a time is left out of the fit and predicted (needs 2 or more).
    The tabulated profile's 68 % band comes from resampling whole realizations (3 or more).
    """
    grid = form.grid(drops)
    paths = [energy_path(d, form, grid) for d in drops]
    law = fit_law(drops, form, grid, paths, drag)
    v0 = np.array([d.impact_speed for d in drops])
    measured = np.array([d.final_depth for d in drops])
    t_stop = np.array([d.stop_time for d in drops])
    caps = _caps(drops)
    seeds = np.array([d.seed for d in drops])
    unique = np.unique(seeds)
    left_out = unique if len(unique) >= 2 else unique[:0]
    laws_out = [fit_law([d for d, k in zip(drops, seeds != s) if k], form, grid,
                        [p for p, k in zip(paths, seeds != s) if k], drag) for s in left_out]
    # in sample (with z(t) every millisecond) and each bed by the fit without it: one integration
    t_z = _z_times(drops)
    pred, *preds_out = integrate_laws([law, *laws_out], [v0, *(v0[seeds == s] for s in left_out)], t_out=t_z,
                                      **caps)
    out = np.full(len(drops), np.nan)
    for s, p in zip(left_out, preds_out):
        out[seeds == s] = p["final_depth"] / measured[seeds == s] - 1
    res = Closure(law=law, impact_speed=v0, final_depth=measured,
                  depth_error=pred["final_depth"] / measured - 1, depth_error_out=out,
                  stop_time_error=pred["stop_time"] / t_stop - 1, z_rms=_z_rms(pred, drops, t_z),
                  diameter=drops[0].diameter, caps=caps, seeds=seeds, laws_out=laws_out)
    if len(unique) >= 3 and n_resamples:
        res.profile_ci68 = _profile_band(drops, paths, form, grid, seeds, unique, n_resamples, seed, drag)
    return res


def _caps(drops: list[DropData]) -> dict:
    """Where a law that does not stop the projectile is cut: where no drop went (its depth there is the error)."""
    return {"t_max": 3 * float(np.nanmax([d.stop_time for d in drops])) + 0.05,
            "s_max": 3 * max(d.final_depth for d in drops) + drops[0].diameter}


def _z_times(drops: list[DropData]) -> np.ndarray:
    """Every millisecond from contact to the last drop's rest [s]: where :func:`_z_rms` compares z(t)."""
    return np.arange(0.0, max(_rest_times(drops)) + 1e-3, 1e-3)


def _rest_times(drops: list[DropData]) -> np.ndarray:
    return np.array([d.stop_time if math.isfinite(d.stop_time) else d.t[-1] for d in drops])


def _z_rms(pred: dict, drops: list[DropData], t: np.ndarray) -> np.ndarray:
    """rms of the law's z(t) (``pred``, integrated from each drop's impact speed with ``t_out=t``) minus the
    drop's, from contact to the drop's rest [m]; inf for a drop the law did not stop within its caps."""
    end = _rest_times(drops)
    out = []
    for i, d in enumerate(drops):
        if not math.isfinite(pred["stop_time"][i]):
            out.append(math.inf)
            continue
        w = t <= end[i]
        out.append(float(np.sqrt(np.mean((pred["z"][i, w] - np.interp(t[w], d.t, d.z)) ** 2))))
    return np.array(out)


def _profile_band(drops, paths, form, grid, seeds, unique, n, seed, drag=None) -> dict:
    members = {s: np.nonzero(seeds == s)[0] for s in unique}
    F, c, r = [], [], []
    for (picked,) in resamples(n, seed, unique):
        idx = rows_of(members, picked)
        law = fit_law([drops[i] for i in idx], form, grid, [paths[i] for i in idx], drag)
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
            laws[name] = {**c.law.to_json(diameter, grid), **_smoothness(c.law.form),
                          "parameters": c.law.parameters(diameter), "parameters_se": c.parameters_se(),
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


def _smoothness(form: LawForm) -> dict:
    """forcelaw.json's record of a penalized form's weight (bed2d.analysis.laws.TabulatedLaw)."""
    return {"smoothness": form.smoothness} if hasattr(form, "smoothness") else {}


def compare_laws(drops: list[DropData], n_resamples: int = 100, seed: int = 0) -> LawComparison:
    """:func:`closure` of every form in FORMS on ``drops``."""
    return LawComparison({f.name: closure(drops, f, n_resamples=n_resamples, seed=seed) for f in FORMS})


SMOOTHNESS_CANDIDATES = (0.0, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
"""The tabulated law's smoothness weights that :func:`smoothness_cv` tries (0: the table unpenalized)."""


def smoothness_cv(drops: list[DropData], candidates=SMOOTHNESS_CANDIDATES, form: LawForm = FORMS[0]) -> list[dict]:
    """Each smoothness weight's closure leaving one bed out (2 or more beds): the median and worst
    |error| of the final depth out of sample, the median in sample, and the largest knot-to-knot step of
    c D_b. The weight to use is the one with the smallest median out of sample (:func:`chosen_smoothness`)."""
    if len(np.unique([d.seed for d in drops])) < 2:
        raise AnalysisError("smoothness_cv: needs drops on 2 or more bed realizations")
    rows = []
    for lam in candidates:
        c = closure(drops, replace(form, smoothness=float(lam)), n_resamples=0)
        s = c.summary()
        rows.append({"smoothness": float(lam), "out_of_sample_median": s["final_depth_out_of_sample"]["median"],
                     "out_of_sample_max": s["final_depth_out_of_sample"]["max"],
                     "in_sample_median": s["final_depth_in_sample"]["median"],
                     "largest c D_b step": float(np.max(np.abs(np.diff(c.law.c_coef)), initial=0.0)) * c.diameter})
    return rows


def chosen_smoothness(rows: list[dict]) -> float:
    """The weight of :func:`smoothness_cv`'s rows with the smallest median error out of sample (the
    smoother one of a tie)."""
    best = min(r["out_of_sample_median"] for r in rows)
    return max(r["smoothness"] for r in rows if r["out_of_sample_median"] <= best)


def nested_closure(drops: list[DropData], candidates=SMOOTHNESS_CANDIDATES, form: LawForm = FORMS[0]) -> dict:
    """The out-of-sample closure of the smoothness chosen by cross-validation, honestly: each bed in turn
    is left out, the weight chosen by :func:`smoothness_cv` on the other beds (3 or more in all), the law
    fitted on them at that weight predicts the bed left out. Returns the relative errors of the final
    depth (drop order), each bed's chosen weight and their median and worst |error|."""
    seeds = np.array([d.seed for d in drops])
    unique = np.unique(seeds)
    if len(unique) < 3:
        raise AnalysisError("nested_closure: needs drops on 3 or more bed realizations")
    errors, chosen = np.full(len(drops), np.nan), {}
    for s in unique:
        kept = [d for d in drops if d.seed != s]
        lam = chosen_smoothness(smoothness_cv(kept, candidates, form))
        law = fit_law(kept, replace(form, smoothness=lam), form.grid(drops))
        out = [d for d in drops if d.seed == s]
        pred = law.integrate([d.impact_speed for d in out], **_caps(drops))["final_depth"]
        errors[seeds == s] = pred / np.array([d.final_depth for d in out]) - 1
        chosen[int(s)] = lam
    return {"depth_error_out": errors, "chosen": chosen, **stats_of(errors)}
