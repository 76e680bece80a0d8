"""Whether t_stop/T_c's drift with gravity is the stop-time rule's SI constants, read off recorded drops.

    python experiments/studies/scaling/stop_time_units.py DIR [DIR ...] [--min-speed 3.5]

The stop time is a line fitted to the last 4 ms of descent above twice drop.rest_speed (2 cm/s),
extrapolated to v = 0 (bed2d.record.trajectory.summarize): both are SI, so against T_c = sqrt(D_b/g)
and V_c = sqrt(g D_b) they change with g. Each drop below each DIR (e.g. the scaling study's gravity-0.5,
gravity-1, gravity-2 folders) is summarized again with the window and the speed scaled to its own T_c
and V_c, as they stand for the default (2 mm grains, D_b = 1.6 cm, g0 = 9.81 m/s^2). Prints per folder,
for the drops at or above --min-speed sqrt(g D_b): t_stop/T_c as recorded and in those units, and the
time of rest, each with its standard error over drops.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bed2d import Config
from bed2d.analysis import standard_error
from bed2d.record import load_runs
from bed2d.record.trajectory import STOP_FIT_WINDOW, rest_index, summarize


def default_scales() -> tuple[float, float]:
    """T_c [s] and V_c [m/s] of the default configuration, where the rule's SI constants are as they are."""
    default = Config()
    d_b, g = default.projectile.diameter, default.bed.gravity
    return math.sqrt(d_b / g), math.sqrt(d_b * g)


def stop_times(run, t_c0: float, v_c0: float) -> tuple[float, float, float]:
    """t_stop/T_c as recorded, with the rule's window and speed in T_c and V_c, and the rest time/T_c."""
    tr = run.trajectory
    t_c, v_c = math.sqrt(tr.diameter / tr.gravity), math.sqrt(tr.diameter * tr.gravity)
    scaled = replace(tr, rest_speed=tr.rest_speed * v_c / v_c0)
    i = rest_index(scaled)
    return (summarize(tr).stop_time / t_c, summarize(scaled, STOP_FIT_WINDOW * t_c / t_c0).stop_time / t_c,
            (scaled.t[i] if i is not None else math.nan) / t_c)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", type=Path, nargs="+", metavar="DIR", help="folders of recorded runs")
    ap.add_argument("--min-speed", type=float, default=3.5, help="the slowest impact kept [sqrt(g D_b)]")
    args = ap.parse_args()
    t_c0, v_c0 = default_scales()
    for folder in args.dirs:
        try:
            runs = [r for r in load_runs(folder) if r.ok]
        except FileNotFoundError as exc:
            ap.error(f"DIR: {exc}")
        fast = [r for r in runs
                if r.summary.impact_speed >= args.min_speed * math.sqrt(r.config.bed.gravity * r.config.projectile.diameter)]
        if len(fast) < 2:
            ap.error(f"DIR: {folder} has {len(fast)} drop(s) at rest from {args.min_speed:g} sqrt(g D_b) up; need 2")
        t = np.array([stop_times(r, t_c0, v_c0) for r in fast])
        g = fast[0].config.bed.gravity
        cells = [f"{np.nanmean(c):.3f} ± {standard_error(c[np.isfinite(c)]):.3f}" for c in t.T]
        print(f"{folder}: g = {g:g} m/s^2, {len(fast)} drops | t_stop/T_c recorded {cells[0]} | in T_c and V_c "
              f"{cells[1]} | rest {cells[2]}")


if __name__ == "__main__":
    main()
