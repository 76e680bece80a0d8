"""The entry transient against the time step and the solver iterations, paired on the same beds.

    python experiments/studies/convergence/drop_solver.py --out DIR --seeds 1 2 3 --arms dt_5e-5 iterations_120
    python experiments/studies/convergence/entry_transient.py DIR [--arms dt_5e-5 iterations_120]

DIR is the output folder of drop_solver.py (its reference/ and one folder per
arm; every arm drops on the reference's beds). For each impact speed this
reads the transient of every drop (bed2d.analysis.transient: the speed ratio
|v|/v0 at its end, its duration and depth, and the peak a + g of one step)
and, for each arm, the change against the same drop in the reference (same
bed, same impact point, same speed): the mean relative change over the
realizations (a bed's impact points averaged first) with its standard error.
A property is within 5 % when the change's 95 % interval (2 standard errors)
lies within +-5 %, moves when that interval excludes 0, and is not resolved
otherwise (as experiments/studies/convergence/run.py judges). No simulation: it
reads the recorded drops. Writes entry_transient.csv and entry_transient.md in DIR.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from bed2d.analysis import drop_data
from bed2d.analysis.resampling import mean_over_realizations
from bed2d.analysis.transient import DEFINITION, entry_transient
from bed2d.record import atomic_write, load_runs

PROPERTIES = ("speed_ratio", "duration", "depth", "peak")
CONVERGED_REL = 0.05


def transients(folder: Path) -> dict[tuple[int, float, float], object]:
    """(seed, impact point, rounded impact speed) -> the entry transient of that drop, for every drop at
    rest in ``folder``."""
    out = {}
    for run in load_runs(folder):
        if run.ok:
            d = drop_data(run)
            out[(d.seed, d.x_offset, round(d.impact_speed, 6))] = entry_transient(d)
    return out


def paired_changes(ref: dict, arm: dict) -> list[dict]:
    """Per impact speed: the reference's mean of each property and the arm's mean relative change ± SE."""
    rows = []
    for v0 in sorted({k[2] for k in ref if k[2] > 0}):
        keys = [k for k in ref if k[2] == v0 and k in arm]
        if not keys:
            continue
        seeds = [k[0] for k in keys]
        row = {"impact_speed": v0, "n_pairs": len(keys), "n_realizations": len(set(seeds))}
        for p in PROPERTIES:
            base = np.array([getattr(ref[k], p) for k in keys])
            rel = np.array([getattr(arm[k], p) for k in keys]) / base - 1
            row[p] = mean_over_realizations(base, seeds)[0]
            row[f"{p}_change"], row[f"{p}_change_se"], _ = mean_over_realizations(rel, seeds)
        rows.append(row)
    return rows


def verdict(change: float, se: float) -> str:
    """'within 5 %', 'moves' or 'not resolved', from the change's interval of 2 standard errors."""
    if not (math.isfinite(change) and math.isfinite(se)):
        return "not resolved"
    lo, hi = change - 2 * se, change + 2 * se
    if -CONVERGED_REL <= lo and hi <= CONVERGED_REL:
        return "within 5 %"
    return "moves" if lo > 0 or hi < 0 else "not resolved"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path, help="drop_solver.py's --out folder")
    ap.add_argument("--arms", nargs="+", default=["dt_5e-5", "iterations_120"])
    args = ap.parse_args(argv)
    if not (args.dir / "reference").is_dir():
        ap.error(f"{args.dir}: no reference/ folder in it (run experiments/studies/convergence/drop_solver.py --out {args.dir})")
    ref = transients(args.dir / "reference")
    rows, lines = [], []
    first = next(iter(load_runs(args.dir / "reference"))).config
    diameter, g = first.projectile.diameter, first.bed.gravity
    vc = math.sqrt(g * diameter)
    for name in args.arms:
        if not (args.dir / name).is_dir():
            ap.error(f"{args.dir / name}: no such arm folder (run drop_solver.py with --arms {name})")
        changes = paired_changes(ref, transients(args.dir / name))
        rows += [{"arm": name, **r} for r in changes]
        lines += [f"## {name} against the reference", "",
                  "| v0/V_c | pairs | speed ratio | change | duration [ms] | change | depth / D_b | change | "
                  "peak a+g [g] | change |", "|---|---|---|---|---|---|---|---|---|---|"]
        for r in changes:
            cells = []
            for p, scale, fmt in (("speed_ratio", 1, "{:.3f}"), ("duration", 1e3, "{:.2f}"),
                                  ("depth", 1 / diameter, "{:.3f}"), ("peak", 1 / g, "{:.0f}")):
                ch, se = r[f"{p}_change"], r[f"{p}_change_se"]
                mark = {"within 5 %": "", "moves": " (moves)", "not resolved": " (not resolved)"}[verdict(ch, se)]
                cells.append(f"{fmt.format(r[p] * scale)} | {ch:+.1%} ± {se:.1%}{mark}")
            lines.append(f"| {r['impact_speed'] / vc:.1f} | {r['n_pairs']} | " + " | ".join(cells) + " |")
        lines.append("")
    header = ["# The entry transient against dt and iterations", "",
              f"Paired drop by drop on the same beds; change: mean relative change over realizations ± its "
              f"standard error; unmarked: its 2-standard-error interval within ±{CONVERGED_REL:.0%}; '(moves)': "
              f"that interval excludes 0; '(not resolved)': neither. Transient: {DEFINITION}.",
              ""]
    with atomic_write(args.dir / "entry_transient.md") as fh:
        fh.write("\n".join(header + lines) + "\n")
    with atomic_write(args.dir / "entry_transient.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["arm"])
        w.writeheader()
        w.writerows(rows)
    print("\n".join(header + lines))
    print(f"wrote {args.dir / 'entry_transient.md'} and {args.dir / 'entry_transient.csv'}")


if __name__ == "__main__":
    main()
