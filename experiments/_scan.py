"""Shared by the scan scripts: a sweep over one field, the force law fitted at each value, a table and a plot."""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bed2d import Config  # noqa: E402
from bed2d.analysis import AnalysisError, AnalysisOptions, analyze  # noqa: E402
from bed2d.execution.sweep import SweepSpec, group_key, run_sweep  # noqa: E402
from bed2d.progress import Progress  # noqa: E402
from bed2d.spec import G, quick_config  # noqa: E402


def scan(field: str, values, quick_values, doc: str, argv=None) -> list[tuple]:
    """Parse the command line, run the sweep of ``field`` and print and plot d1 and k/m against it."""
    name = field.split(".")[1]
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="bed realizations")
    ap.add_argument("--speeds", type=int, default=8, help="impact speeds from 0 to 7 sqrt(g D_b)")
    ap.add_argument("--out", type=Path, default=Path(f"experiments/output/{name}_scan"))
    ap.add_argument("--quick", action="store_true", help="a small bed, 2 values, 2 seeds: seconds")
    args = ap.parse_args(argv)
    base, values = (quick_config(), quick_values) if args.quick else (Config(), values)
    seeds = (1, 2) if args.quick else tuple(args.seeds)
    spec = SweepSpec(seeds=seeds, speeds=5 if args.quick else args.speeds, axes={field: tuple(values)})
    # the quick bed's projectile is 3 grains across and stops within 1.5 D_b: fit shallower depths
    options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75)) if args.quick else None
    sweep = run_sweep(base, spec, args.out, workers=1 if args.quick else None, progress=Progress(quiet=args.quick))
    rows = []
    for value in values:
        runs = [r for r in sweep.runs if group_key(r.config, spec) == (value,) and r.ok]
        try:
            res = analyze(runs, options)
        except AnalysisError as exc:
            print(f"{name} = {value}: {exc}")
            continue
        scale = res.diameter / G  # (k/m) in units of g/D_b
        rows.append((value, res.drag_length / res.diameter, res.k_over_m * scale,
                     tuple(x * scale for x in res.k_over_m_ci68), len(runs)))
    print(f"| {name} | d1/D_b | (k/m)/(g/D_b) [68 %] | drops |\n|---|---|---|---|")
    for value, d1, k, (lo, hi), n in rows:
        print(f"| {value:g} | {d1:.2f} | {k:.2f} [{lo:.2f}, {hi:.2f}] | {n} |")
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].plot([r[0] for r in rows], [r[1] for r in rows], "o-")
    ax[1].plot([r[0] for r in rows], [r[2] for r in rows], "o-")
    ax[0].set_ylabel("d1 / D_b"), ax[1].set_ylabel("(k/m) / (g/D_b)")
    for a in ax:
        a.set_xlabel(field)
    fig.tight_layout()
    fig.savefig(args.out / f"{name}_scan.png", dpi=110)
    print(f"wrote {args.out / f'{name}_scan.png'} (drops in {args.out / 'runs'})")
    return rows
