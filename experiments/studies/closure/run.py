"""The tabulated closed law's smoothness, chosen by cross-validation over beds, and its closure before and after.

    python experiments/studies/closure/run.py --runs DIR [--candidates 0 0.01 ... 10] [--out DIR]

--runs holds free-fall drops on 3 or more bed realizations (`bed2d check --out DIR`'s DIR: 6 beds x 8
heights; `bed2d reproduce --seeds ...`'s DIR/runs). For each smoothness weight (bed2d.analysis.laws.
TabulatedLaw: the curvature of F/(m g) and of c D_b penalized) the law is fitted leaving one bed out and
integrated onto it (bed2d.analysis.closure.smoothness_cv); the weight is the one with the smallest median
error out of sample. The closure after is nested (nested_closure: each bed's weight chosen on the other
beds alone), so that the weight's choice is out of sample too. Writes closure_smoothness.csv (each weight's
closure) and closure_profile.csv (F(s)/(m g) and c(s) D_b with their 68 % bands over beds, unpenalized and
at bed2d's default weight, and whether c swings from each knot to the next by more than their bands are
wide) in --out. On beds the default was not chosen on, this is its out-of-sample check.
"""

import argparse
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

import numpy as np

from scaling.study import write_csv  # noqa: E402

from bed2d.analysis import AnalysisError, drop_data  # noqa: E402
from bed2d.analysis.closure import (SMOOTHNESS_CANDIDATES, chosen_smoothness, closure, nested_closure,  # noqa: E402
                                    smoothness_cv)
from bed2d.analysis.laws import FORMS, SMOOTHNESS  # noqa: E402
from bed2d.record import load_runs  # noqa: E402


def swings(c: np.ndarray, band: np.ndarray) -> np.ndarray:
    """Knot j to j+1 swings where c changes by more than the narrower of the two knots' 68 % bands (rows
    low, high) is wide: a step that the beds' scatter does not cover."""
    width = band[1] - band[0]
    return np.abs(np.diff(c)) > np.minimum(width[:-1], width[1:])


def profile_rows(drops, weights: dict[str, float]) -> tuple[list[dict], dict]:
    """F/(m g) and c D_b on the grid with their 68 % bands over beds, one column set per named weight; how
    many knot-to-knot steps of c swing beyond the bands at each."""
    d_b, g = drops[0].diameter, drops[0].gravity
    rows, n_swings = None, {}
    for name, lam in weights.items():
        c = closure(drops, replace(FORMS[0], smoothness=lam), n_resamples=100)
        grid, band = c.law.grid, np.array(c.profile_ci68["c"])
        n_swings[name] = int(swings(c.law.c_coef, band).sum())
        rows = rows or [{"depth/D_b": s / d_b} for s in grid]
        for j, r in enumerate(rows):
            r.update({f"F/(m g) {name}": c.law.F_coef[j] / g, f"c D_b {name}": c.law.c_coef[j] * d_b,
                      f"c D_b {name} low": band[0, j] * d_b, f"c D_b {name} high": band[1, j] * d_b,
                      f"c swings to the next {name}": bool(j < len(grid) - 1 and swings(c.law.c_coef, band)[j])})
    return rows, n_swings


def write_tables(drops, rows: list[dict], chosen: float, out: Path) -> dict:
    """closure_smoothness.csv and closure_profile.csv in ``out``; the swings of c unpenalized and at bed2d's
    default weight (bed2d.analysis.laws.SMOOTHNESS)."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "closure_smoothness.csv", [{**r, "chosen": r["smoothness"] == chosen} for r in rows])
    profile, n_swings = profile_rows(drops, {"unpenalized": 0.0, "default": SMOOTHNESS})
    write_csv(out / "closure_profile.csv", profile)
    return n_swings


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="free-fall drops on 3 or more beds")
    ap.add_argument("--candidates", type=float, nargs="+", default=list(SMOOTHNESS_CANDIDATES),
                    help=f"smoothness weights to try (default {' '.join(f'{x:g}' for x in SMOOTHNESS_CANDIDATES)})")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/closure"))
    args = ap.parse_args(argv)
    try:
        if min(args.candidates) < 0:
            raise AnalysisError(f"--candidates: each >= 0, not {min(args.candidates):g}")
        runs = [r for r in load_runs(args.runs) if r.ok and r.config.drop.drive == "free"]
        drops = [drop_data(r) for r in runs]
        if len({d.seed for d in drops}) < 3:
            raise AnalysisError(f"--runs {args.runs}: drops at rest on {len({d.seed for d in drops})} beds; needs 3")
        rows = smoothness_cv(drops, args.candidates)
        chosen = chosen_smoothness(rows)
        nested = nested_closure(drops, args.candidates)
    except (AnalysisError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    n_swings = write_tables(drops, rows, chosen, args.out)
    before = next(r for r in rows if r["smoothness"] == 0.0) if 0.0 in args.candidates else None
    print(f"{len(drops)} drops on {len({d.seed for d in drops})} beds; the tabulated law's smoothness, leaving one "
          f"bed out (median, worst |final depth error|):")
    for r in rows:
        print(f"  {r['smoothness']:g}: {r['out_of_sample_median']:.1%}, {r['out_of_sample_max']:.1%}"
              f"{'  <- chosen' if r['smoothness'] == chosen else ''}")
    if before:
        print(f"before (unpenalized): {before['out_of_sample_median']:.1%} median, {before['out_of_sample_max']:.1%} "
              "worst out of sample")
    print(f"after (nested: each bed's weight chosen without it, {sorted(set(nested['chosen'].values()))}): "
          f"{nested['median']:.1%} median, {nested['max']:.1%} worst out of sample")
    print(f"knot-to-knot steps of c wider than the knots' 68 % bands: {n_swings['unpenalized']} unpenalized, "
          f"{n_swings['default']} at bed2d's default weight, {SMOOTHNESS:g}")
    print(f"wrote {args.out / 'closure_smoothness.csv'} and closure_profile.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
