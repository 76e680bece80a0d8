"""What it costs to know the law: the beds, and so the core-minutes, that each protocol needs to pin its
friction and its drag to a given precision, from the jackknife over the beds that both protocols share."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from bed2d.analysis import drop_data
from bed2d.analysis.closure import fit_law
from bed2d.analysis.resampling import jackknife
from bed2d.analysis.intrusion import drag_coefficients, force_map, intrusion_records, quasi_static_slope
from bed2d.analysis.laws import FORMS

PRECISION = 0.10
"""The 95 % half-width to reach, relative to the estimate."""
FREE_FALL_FORM = "paper_entry"
"""The free fall's law: F0 + k s, one d1 and an entry loss, fitted on every bed's drops at once (the
closure's best form on 32 beds, docs/validation.md section 7)."""


def beds_needed(value: float, se: float, n_measured: int, precision: float = PRECISION) -> int:
    """The fewest beds n at which the estimate's 95 % half-width (Student's t with n - 1 degrees of
    freedom, the standard error scaled from ``n_measured`` beds as 1/sqrt(n)) is within ``precision``."""
    n = 2
    while stats.t.isf(0.025, n - 1) * se * math.sqrt(n_measured / n) > precision * abs(value):
        n += 1
    return n


def fastest_excess(fmap, surface: float) -> float:
    """C' [N s^2/m^2] from the map's fastest speed alone: its excess over the slowest, averaged over the
    bins past ``surface`` [m], over v_fast^2 - v_slow^2 (a design of two speeds a bed)."""
    past = fmap.depth >= surface
    excess = np.nanmean(fmap.force[-1, past] - fmap.force[0, past])
    return float(excess / (fmap.speeds[-1] ** 2 - fmap.speeds[0] ** 2))


def cost_rows(driven_runs, free_runs, surface_db: float) -> list[dict]:
    """For the driven map's k (its slowest speed, past ``surface_db`` D_b) and its v^2 coefficient C' (the
    joint fit past the surface, and the fastest speed alone), and the free fall's k/m and c = 1/d1 (the paper's fixed depths,
    and FREE_FALL_FORM on energy): the estimate on the beds that both have, its jackknife error over them,
    the beds that pin it to PRECISION (95 %), and their core-minutes at the runs' own wall times (each
    protocol's runs of a bed, mean over beds)."""
    from bed2d.analysis import AnalysisOptions, analyze
    recs = intrusion_records(driven_runs)
    seeds = sorted({r.seed for r in recs} & {r.config.bed.seed for r in free_runs})
    if len(seeds) < 3:
        raise ValueError(f"cost_rows: {len(seeds)} beds with both driven and free-fall runs; needs 3")
    d_b = recs[0].diameter
    slowest, fastest = min(r.speed for r in recs), max(r.speed for r in recs)

    def driven_map(beds):
        return force_map([r for r in recs if r.seed in beds], bin_width=0.25 * d_b)
    form = {f.name: f for f in FORMS}[FREE_FALL_FORM]
    drops = {s: [drop_data(r) for r in free_runs if r.config.bed.seed == s] for s in seeds}

    def free_law(beds):
        return fit_law([d for s in beds for d in drops[s]], form).parameters(d_b)

    def fixed_depths(beds):
        return analyze([d for s in beds for d in drops[s]], AnalysisOptions(n_bootstrap=10))

    def per_bed_core_min(runs, only=lambda r: True):
        walls = [sum(r.wall_time for r in runs if r.config.bed.seed == s and only(r)) for s in seeds]
        return float(np.mean(walls)) / 60
    slow = per_bed_core_min(driven_runs, lambda r: r.config.drop.drive_speed == slowest)
    two = per_bed_core_min(driven_runs, lambda r: r.config.drop.drive_speed in (slowest, fastest))
    every, falls = per_bed_core_min(driven_runs), per_bed_core_min(free_runs)
    arms = [("driven", "k [N/m]: the slowest speed's slope",
             lambda b: quasi_static_slope(driven_map(b), surface_db * d_b).slope, slow, "the slowest speed"),
            ("driven", "C' [N s^2/m^2]: one v^2 coefficient past the surface, every speed",
             lambda b: drag_coefficients(driven_map(b), surface=surface_db * d_b).joint, every, "every speed"),
            ("driven", "C' [N s^2/m^2]: the fastest speed's excess", lambda b: fastest_excess(driven_map(b),
             surface_db * d_b), two, "the slowest and the fastest speed"),
            ("free fall", "k/m [1/s^2]: the paper's fixed depths and collapse", lambda b: fixed_depths(b).k_over_m,
             falls, "every height"),
            ("free fall", "c = 1/d1 [1/m]: the paper's fixed depths", lambda b: fixed_depths(b).c, falls,
             "every height"),
            ("free fall", f"k/m [1/s^2]: {FREE_FALL_FORM} on energy", lambda b: free_law(b)["k_over_m"], falls,
             "every height"),
            ("free fall", f"c = 1/d1 [1/m]: {FREE_FALL_FORM} on energy", lambda b: free_law(b)["c"], falls,
             "every height")]
    rows = []
    for protocol, quantity, estimate, core_min, runs in arms:
        value, se = jackknife(estimate, seeds)
        n = beds_needed(value, se, len(seeds))
        rows.append({"protocol": protocol, "quantity": quantity, "beds": len(seeds), "value": value,
                     "jackknife se / value": se / abs(value), "beds for 10 % (95 %)": n, "runs a bed": runs,
                     "core-minutes a bed": core_min, "core-minutes for 10 % (95 %)": n * core_min})
    return rows
