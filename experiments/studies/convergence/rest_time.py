"""What a shorter drop.rest_time would change, read off drops already recorded: no simulation.

    python experiments/studies/convergence/rest_time.py DIR [--rest-times 0.01 0.005]

A drop ends once the projectile has been slower than drop.rest_speed for
rest_time; with a shorter rest_time the same drop ends earlier and is, up to
there, the same drop (the simulation is deterministic). So each recorded
drop below DIR is cut where the shorter rule would have ended it, and
summarized and analysed again. Its speed is |(v_x, v)|, v_x from the
recorded lateral positions; pymunk moves a body by its velocity plus the
overlap-correction bias, so the cut can miss the simulated end by a step or
two: the first row (the recorded rest_time) says in how many drops it does.
Prints, per rest_time: the steps kept, the change of the final depth and of
the stop time (mean, standard error, largest), and the ratios of D_b/d1 and
k/m of the pooled fit.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bed2d.analysis import analyze, standard_error
from bed2d.record import load_runs
from bed2d.record.trajectory import summarize


def cut(run, rest_time: float):
    """The run's trajectory up to where a rest of ``rest_time`` ends it, and that length in samples."""
    tr, dt = run.trajectory, run.config.solver.dt
    need = int(math.ceil(rest_time / dt))
    vx = np.diff(tr.x, prepend=tr.x[0]) / dt
    resting = (tr.t > 0) & (np.hypot(tr.v, vx) < tr.rest_speed)
    count, end = 0, len(tr.t)
    for i, r in enumerate(resting):
        count = count + 1 if r else 0
        if count >= need:
            end = i + 1
            break
    k = slice(0, end)
    return replace(tr, t=tr.t[k], z=tr.z[k], v=tr.v[k], a=tr.a[k], f_contact=tr.f_contact[k], x=tr.x[k],
                   a_smooth=None), end


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path, help="a folder with recorded runs (e.g. out/check)")
    ap.add_argument("--rest-times", type=float, nargs="+", default=[0.01, 0.005], metavar="S")
    args = ap.parse_args()
    try:
        runs = [r for r in load_runs(args.dir) if r.ok]
    except FileNotFoundError as exc:
        ap.error(f"dir: {exc}")
    if len(runs) < 3:
        ap.error(f"dir: need at least 3 drops at rest below {args.dir}, found {len(runs)}")
    recorded = sorted({r.config.drop.rest_time for r in runs})
    if any(t >= min(recorded) for t in args.rest_times):
        ap.error(f"--rest-times: must be shorter than the recorded rest_time ({min(recorded):g} s)")
    base = analyze(runs)
    print(f"{len(runs)} drops at rest, recorded with rest_time {', '.join(f'{t:g}' for t in recorded)} s")
    for rest_time in [min(recorded), *args.rest_times]:
        depth, stop, kept, missed, cut_runs = [], [], [], 0, []
        for r in runs:
            traj, end = cut(r, rest_time)
            s0, s = r.summary, summarize(traj)
            depth.append(s.final_depth / s0.final_depth - 1)
            stop.append(s.stop_time / s0.stop_time - 1)
            kept.append(end / len(r.trajectory.t))
            missed += end != len(r.trajectory.t)
            cut_runs.append(replace(r, trajectory=traj))
        res = analyze(cut_runs)
        depth, stop = np.array(depth), np.array(stop)
        print(f"rest_time {rest_time:g} s: steps kept {np.mean(kept):.1%} | final depth {depth.mean():+.2%} "
              f"+- {standard_error(depth):.2%} (largest {depth[np.argmax(np.abs(depth))]:+.1%}) | stop time "
              f"{stop.mean():+.2%} +- {standard_error(stop):.2%} | D_b/d1 x {res.c / base.c:.3f}, k/m x "
              f"{res.k_over_m / base.k_over_m:.3f}"
              + (f" | the cut misses the recorded end in {missed} of {len(runs)}" if rest_time in recorded else ""))


if __name__ == "__main__":
    main()
