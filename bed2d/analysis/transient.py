"""The entry transient: the burst of deceleration in the first milliseconds after contact.

With rigid contacts the projectile meets the grains at the surface in a few
collisions whose peak force is set by the time step (a contact resolves in
one step), while the momentum they take is set by the grains' masses and
speeds. The transient is measured on each drop as:

* its **peak**: the largest a + g of one step in the first PEAK_DEPTH D_b;
* its **end**: the first time after the peak that a + g, smoothed over
  SMOOTHING (1 ms, a fixed time, so that it means the same at every dt), falls
  below END_FRACTION of its smoothed peak;
* what it takes: the **speed ratio** |v(end)| / v0, the duration and the depth
  at its end.

Krizou & Clark (PRL 124, 178002, 2020) and Clark et al. (PRL 114, 144502,
2015) find early-stage forces that exceed any Poncelet law and scale with the
grains' stiffness; here the stiffness is infinite and the time step stands in
for the collision time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..record.trajectory import smooth
from .drops import DropData
from .resampling import mean_over_realizations

PEAK_DEPTH = 0.5
"""The peak is looked for above this depth [D_b]: below it the drag of the law takes over (section 2)."""
SMOOTHING = 1e-3
"""Window [s] of the smoothed a + g that marks the transient's end."""
END_FRACTION = 0.2
"""The transient ends when the smoothed a + g falls below this fraction of its smoothed peak."""
DEFINITION = (f"peak: the largest a + g of one step above {PEAK_DEPTH:g} D_b; end: the first time after it "
              f"that a + g smoothed over {SMOOTHING * 1e3:g} ms falls below {END_FRACTION:g} of its smoothed "
              "peak; speed_ratio: |v| at the end over v0; duration and depth: at the end")


@dataclass(frozen=True)
class EntryTransient:
    """One drop's entry transient (SI units; NaN for a drop released at rest)."""

    impact_speed: float   # v0 [m/s]
    peak: float           # largest a + g of one step above PEAK_DEPTH [m/s^2]
    peak_smoothed: float  # the same, smoothed over SMOOTHING [m/s^2]
    duration: float       # from contact to the end [s]
    depth: float          # -z at the end [m]
    speed_ratio: float    # |v| at the end over v0


def entry_transient(d: DropData) -> EntryTransient:
    """The entry transient of drop ``d`` (see the module)."""
    nan = float("nan")
    if d.impact_speed <= 0:
        return EntryTransient(d.impact_speed, nan, nan, nan, nan, nan)
    m = (d.t >= 0) & (d.t <= d.stop_time) if math.isfinite(d.stop_time) else d.t >= 0
    t, z, v, f = d.t[m], d.z[m], d.v[m], d.a[m] + d.gravity
    if len(t) < 5:
        return EntryTransient(d.impact_speed, nan, nan, nan, nan, nan)
    dt = float(t[1] - t[0])
    fs = smooth(f, dt, SMOOTHING)
    near = -z <= PEAK_DEPTH * d.diameter
    near[0] = True
    i_peak = int(np.argmax(np.where(near, fs, -np.inf)))
    below = np.nonzero(fs[i_peak:] < END_FRACTION * fs[i_peak])[0]
    i_end = i_peak + int(below[0]) if len(below) else len(t) - 1
    return EntryTransient(impact_speed=d.impact_speed, peak=float(np.max(f[near])),
                          peak_smoothed=float(fs[i_peak]), duration=float(t[i_end]),
                          depth=float(-z[i_end]), speed_ratio=float(abs(v[i_end]) / d.impact_speed))


def transient_table(drops: list[DropData]) -> list[dict]:
    """Per impact speed: the mean of each property over bed realizations, with its standard error over
    them (drops on one bed, at several impact points, are averaged first: they share its grains); SI units."""
    rows = []
    speeds = np.array([d.impact_speed for d in drops])
    for v0 in np.unique(np.round(speeds, 9)):
        mine = [(entry_transient(d), d.seed) for d, s in zip(drops, speeds) if abs(s - v0) < 1e-9]
        seeds = [seed for _, seed in mine]
        row = {"impact_speed": float(v0), "n_drops": len(mine), "n_realizations": len(set(seeds))}
        for key in ("peak", "peak_smoothed", "duration", "depth", "speed_ratio"):
            row[key], row[f"{key}_se"], _ = mean_over_realizations([getattr(e, key) for e, _ in mine], seeds)
        rows.append(row)
    return rows
