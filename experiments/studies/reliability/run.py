"""How many bed realizations the default needs for 10 % confidence intervals on d1 and k/m.

    python experiments/studies/reliability/run.py [--out experiments/output/ensembles] [--seeds 1 2 ... 32] [--heights 8]

Each seed is one bed realization with drops at --heights impact speeds (0 to
7 sqrt(g D_b)). Two answers, side by side:

* from the spread of single-realization fits (of D_b/d1 and k/m, the
  fitted parameters): an ensemble of n has the standard error sd_1 /
  sqrt(n), so a 95 % half-width of 10 % needs n = (1.96 sd_1 / (0.10 mean))^2;
* from resampling: n realizations drawn with replacement from those run,
  the pooled fit of each draw; the 2.5-97.5 % percentiles of those fits give
  the 95 % interval an ensemble of n would have. It needs no normal tails,
  and pools the drops as a user's analysis does. The realizations needed
  scale the half-width of all of them as 1/sqrt(n); the smaller n show how
  well that holds.

Writes ``ensembles.csv`` (one row per quantity and ensemble size) and
``ensembles.md`` in --out; finished drops are kept. The default's 256 drops
(32 realizations x 8 speeds) take about 25 minutes on 2 cores, and the beds
about 4 more.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from bed2d.analysis import AnalysisOptions, PooledFit, analyze, resamples
from bed2d.progress import Progress
from bed2d.record import atomic_write
from bed2d.spec import G
from bed2d.spec_toml import load_config
from bed2d.execution.sweep import SweepSpec, run_sweep

TARGET = 0.10
"""Wanted half-width of the 95 % interval, relative to the value."""

ENSEMBLE_SIZES = (2, 4, 6, 8, 16, 32)
N_RESAMPLES = 1000
QUANTITIES = ("d1/D_b", "(k/m)/(g/D_b)")


def half_widths(fits: np.ndarray, pooled: tuple[float, float]) -> dict[str, float]:
    """Relative 95 % half-widths of d1 and k/m from resampled (D_b/d1, (k/m)/(g/D_b)) fits.

    d1 = D_b / (D_b/d1): its interval is the reciprocal of D_b/d1's, unbounded (inf)
    where D_b/d1's reaches 0.
    """
    (c_lo, c_hi), (k_lo, k_hi) = np.percentile(fits, [2.5, 97.5], axis=0).T
    c, k = pooled
    d1 = (1 / c_lo - 1 / c_hi) / 2 * c if c_lo > 0 else math.inf
    return {"d1/D_b": float(d1), "(k/m)/(g/D_b)": float((k_hi - k_lo) / 2 / k)}


def by_ensemble_size(fit: PooledFit, sizes, n_resamples: int = N_RESAMPLES, seed: int = 0) -> dict[int, dict]:
    """For each n: relative 95 % half-widths of the pooled d1 and k/m over draws of n realizations."""
    pooled = fit(fit.seeds)
    return {n: half_widths(np.array([fit(p) for (p,) in resamples(n_resamples, seed, fit.seeds, size=n)]), pooled)
            for n in sizes}


def realizations_needed(width: float, n: int) -> int | None:
    """Realizations for a 95 % half-width of TARGET, from the half-width of n of them, scaled as 1/sqrt(n).

    None where the interval of n is unbounded.
    """
    return math.ceil(n * (width / TARGET) ** 2) if math.isfinite(width) else None


def single_fits(res) -> dict[str, np.ndarray]:
    """Each realization fitted alone, as fitted: D_b/d1 for d1 (linear in the data; one bed's d1 can blow up)."""
    return {"d1/D_b": np.array(res.realizations["c"]) * res.diameter,
            "(k/m)/(g/D_b)": np.array(res.realizations["k_over_m"]) * res.diameter / G}


def summarize(res, sizes=ENSEMBLE_SIZES, n_resamples: int = N_RESAMPLES) -> list[dict]:
    """One row per quantity and ensemble size n (sizes above the realizations run are left out)."""
    fit = PooledFit(res)
    c, k = fit(fit.seeds)
    pooled = {"d1/D_b": 1 / c, "(k/m)/(g/D_b)": k}
    single = single_fits(res)
    sizes = sorted({n for n in sizes if n < len(fit.seeds)} | {len(fit.seeds)})
    widths = by_ensemble_size(fit, sizes, n_resamples)
    rows = []
    for q in QUANTITIES:
        mean, sd = float(single[q].mean()), float(single[q].std(ddof=1))
        need = realizations_needed(widths[len(fit.seeds)][q], len(fit.seeds))
        rows += [{"quantity": q, "pooled": pooled[q], "n_realizations_run": len(fit.seeds),
                  "single_mean": mean, "single_sd": sd, "single_relative_sd": sd / mean,
                  "needed_from_single_sd": math.ceil((1.96 * sd / (TARGET * mean)) ** 2),
                  "ensemble_size": n, "ci95_half_width_rel": widths[n][q],
                  "needed_from_resampling": need} for n in sizes]
    return rows


def to_markdown(rows: list[dict], res, title: str, n_resamples: int = N_RESAMPLES) -> str:
    seeds = res.realizations["seed"]
    sizes = [r["ensemble_size"] for r in rows if r["quantity"] == QUANTITIES[0]]
    single = single_fits(res)
    lines = [f"# Ensemble size for 10 % intervals ({title})", "",
             f"{len(seeds)} realizations ({len(res.drops)} drops at rest). Single realizations "
             "(each bed fitted alone):", "",
             "| seed | " + " | ".join(str(s) for s in seeds) + " |", "|---|" + "---|" * len(seeds)]
    lines += [f"| {label} | " + " | ".join(f"{x:.2f}" for x in single[q]) + " |"
              for q, label in zip(QUANTITIES, ("D_b/d1", "(k/m)/(g/D_b)"))]
    lines += ["",
              f"Relative 95 % half-width of the pooled fit of n realizations ({n_resamples} draws of n "
              "with replacement):", "",
              "| quantity | pooled, all | single fits: mean, sd (D_b/d1 for d1) | "
              + " | ".join(f"n = {n}" for n in sizes) + " | n for 10 %: resampled | from the single fits' sd |",
              "|---|---|---|" + "---|" * len(sizes) + "---|---|"]
    for q in QUANTITIES:
        r = [x for x in rows if x["quantity"] == q]
        need = r[0]["needed_from_resampling"] or "unbounded"
        lines.append(f"| {q} | {r[0]['pooled']:.3f} | {r[0]['single_mean']:.2f}, {r[0]['single_sd']:.2f} "
                     f"({r[0]['single_relative_sd']:.0%}) | " + " | ".join(f"{x['ci95_half_width_rel']:.0%}" for x in r)
                     + f" | {need} | {r[0]['needed_from_single_sd']} |")
    lines += ["", f"Resampled: the half-width of all {sizes[-1]} scaled as 1/sqrt(n) (the columns show how well "
              "that scaling holds); from the single fits: (1.96 sd / (0.10 mean))^2."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/ensembles"))
    ap.add_argument("--config", help="TOML configuration (default: the embedded one)")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(1, 33)))
    ap.add_argument("--heights", type=int, default=8)
    ap.add_argument("--workers", type=int)
    args = ap.parse_args(argv)
    if len(set(args.seeds)) < 3:
        ap.error(f"--seeds {' '.join(map(str, args.seeds))}: need at least 3 different realizations")
    base = load_config(args.config)
    sweep = run_sweep(base, SweepSpec(seeds=tuple(args.seeds), speeds=args.heights), args.out,
                      workers=args.workers, progress=Progress())
    res = analyze([r for r in sweep.runs if r.ok], AnalysisOptions(n_bootstrap=100))
    rows = summarize(res)
    text = to_markdown(rows, res, args.config or "default configuration")
    with atomic_write(args.out / "ensembles.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with atomic_write(args.out / "ensembles.md") as fh:
        fh.write(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
