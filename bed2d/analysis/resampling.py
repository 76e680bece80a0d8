"""Errors by resampling: the bootstrap over drops, and fits over whole bed realizations.

Drops on one bed share its force chains, so the spread between realizations,
not the bootstrap over drops, is the error to compare settings by.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Iterator

import numpy as np

from .collapse import collapse_samples, fit_linear_friction
from .drops import AnalysisOptions
from .fixed_depths import DepthPoints, joint_fit, per_depth_fits

if TYPE_CHECKING:
    from .result import ForceLawResult


def resamples(n: int, seed: int, *groups, size: int | None = None) -> Iterator[tuple[list, ...]]:
    """n draws with replacement from each of ``groups`` (drops, bed seeds): each draw a list as long as
    its group (or ``size``), all from one generator seeded ``seed``. Every resampling loop of the
    analysis draws by it, so a seed means the same resamples everywhere."""
    rng = np.random.default_rng(seed)
    groups = [list(g) for g in groups]
    for _ in range(n):
        yield tuple([g[i] for i in rng.integers(0, len(g), size or len(g))] for g in groups)


def rows_of(members: dict, picked) -> np.ndarray:
    """The item indices of the picked groups, a group drawn twice counted twice."""
    return np.concatenate([members[p] for p in picked]) if len(picked) else np.zeros(0, dtype=int)


def bootstrap(drops, points: DepthPoints, n_depths: int, opts: AnalysisOptions) -> dict:
    """Resample drops with replacement; refit d1, each F_i, each per-depth c_i and k/m."""
    samples = {"c": [], "F_over_m": [], "per_depth_c": [], "k_over_m": []}
    per_run_collapse = [collapse_samples([d], 0.0) for d in drops]  # s, a+g, _ with c = 0
    v2 = [d.v[d.moving] ** 2 for d in drops]
    members = {i: np.nonzero(points.run == i)[0] for i in range(len(drops))}
    for (pick,) in resamples(opts.n_bootstrap, opts.seed, range(len(drops))):
        idx = rows_of(members, pick)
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


def standard_error(x) -> float:
    """Standard error of the mean of the finite values of ``x`` (NaN below two of them)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else math.nan


def jackknife(estimate, seeds) -> tuple[float, float]:
    """``estimate(seeds)`` (a number from the data of those bed realizations) on every realization, and its
    jackknife standard error, leaving one realization out at a time (3 or more)."""
    seeds = sorted(seeds)
    if len(seeds) < 3:
        raise ValueError(f"jackknife: {len(seeds)} realizations; needs 3")
    each = np.array([estimate([s for s in seeds if s != out]) for out in seeds], dtype=float)
    n = len(seeds)
    return float(estimate(seeds)), float(math.sqrt((n - 1) / n * np.sum((each - each.mean()) ** 2)))


def mean_over_realizations(values, seeds) -> tuple[float, float, int]:
    """Mean and standard error over bed realizations of per-drop ``values``: the drops of one seed are
    averaged first, so that several drops on one bed (impact points) count as one realization.
    Non-finite values are left out; returns (mean, its standard error, realizations)."""
    values, seeds = np.asarray(values, dtype=float), np.asarray(seeds)
    ok = np.isfinite(values)
    per_bed = [values[ok & (seeds == s)].mean() for s in np.unique(seeds[ok])]
    return (float(np.mean(per_bed)) if per_bed else math.nan), standard_error(per_bed), len(per_bed)


MIN_REALIZATIONS = 3
"""Bed realizations (seeds) needed for the spread between their separate fits."""


def between_realizations(drops, points: DepthPoints, n_depths: int, opts: AnalysisOptions) -> dict:
    """c = 1/d1 and k/m fitted on each bed realization alone; their standard errors over realizations.

    Drops on one bed share its force chains, so the bootstrap over drops
    under-covers d1 (by 1.15-1.5x on the default, docs/statistics.md);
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
        out[f"{key}_se"] = standard_error(x) if ok else float("nan")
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

    def __init__(self, res: "ForceLawResult"):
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
        return c * self.res.diameter, fit_linear_friction(depth, f0 - c * v2) * self.res.diameter / self.res.gravity


def pooled_ratios(res: "ForceLawResult", ref: "ForceLawResult", paired: bool, n_resamples: int = 400,
                  seed: int = 0) -> dict:
    """Pooled D_b/d1 and (k/m)/(g/D_b) of ``res`` over ``ref``'s, with 95 % intervals from resampling realizations.

    paired: both dropped on the same beds (only the drop phase differs), so both
    take the same picks of their common seeds and the beds' own noise cancels;
    otherwise each resamples its own realizations.
    """
    arm, base = PooledFit(res), PooledFit(ref)
    if paired:
        common = sorted(set(arm.seeds) & set(base.seeds))
        picks = [(common, common)] + [(p, p) for (p,) in resamples(n_resamples, seed, common)]
    else:
        picks = [(arm.seeds, base.seeds)] + list(resamples(n_resamples, seed, arm.seeds, base.seeds))
    ratio = np.array([np.divide(arm(a), base(b)) for a, b in picks])
    out = {}
    for j, label in enumerate(("D_b/d1", "(k/m)/(g/D_b)")):
        out[f"{label}_pooled_ratio"] = float(ratio[0, j])
        out[f"{label}_pooled_ratio_ci95"] = np.percentile(ratio[1:, j], [2.5, 97.5]).tolist()
    return out


def _per_depth_std_over_realizations(seeds: np.ndarray, points: DepthPoints, n_depths: int,
                                     opts: AnalysisOptions) -> list[float]:
    """Std of each per-depth c_i over resamples of whole realizations."""
    unique = np.unique(seeds)
    members = {s: np.nonzero(np.isin(points.run, np.nonzero(seeds == s)[0]))[0] for s in unique}
    per_depth = []
    for (picked,) in resamples(opts.n_bootstrap, opts.seed, unique):
        per_depth.append([p["c"] for p in per_depth_fits(points.subset(rows_of(members, picked)), n_depths)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: depths never reached
        return np.nanstd(np.array(per_depth, dtype=float).reshape(-1, n_depths), axis=0, ddof=1).tolist()


def paired_depth_changes(arm_runs, ref_runs) -> dict:
    """An arm's final depths against the same drops (bed, speed) of the reference: the mean relative change
    over beds at each speed [V_c], ± its standard error, and the largest |mean| over the speeds."""
    ref = {(r.config.bed.seed, r.config.drop.height): r.summary for r in ref_runs}
    by_speed: dict[float, list[float]] = {}
    for r in arm_runs:
        old = ref.get((r.config.bed.seed, r.config.drop.height))
        if old is not None and old.final_depth > 0:
            v = round(old.impact_speed / math.sqrt(r.config.bed.gravity * r.config.projectile.diameter), 2)
            by_speed.setdefault(v, []).append(r.summary.final_depth / old.final_depth - 1)
    changes = {v: (float(np.mean(x)), standard_error(x), len(x)) for v, x in sorted(by_speed.items())}
    worst = max((abs(m) for m, _, _ in changes.values()), default=math.nan)
    return {"by_speed": changes, "largest": worst}
