"""Resolution: does the 2D impact converge as the grains get finer, and how far is the default from the limit.

    python experiments/studies/resolution/run.py [--ratios 5 8 12 16 24] [--sizes 5 12] [--seeds 1 2 3 4] [--speeds 6] [--plan]
        [--arms-at 16] [--arms iterations-x2 dt-half] [--skip SETTING ...] [--reuse DIR ...] [--merge docs] [--quick]
        [--set section.field=value ...] [--workers N | --scheduler ADDRESS] [--out experiments/output/resolution]

grains-R: D_b fixed, grains d = D_b/R; size-R: grains fixed, D_b = R d (the scaling study's size control).
Each setting is a resumable sweep of --seeds x --speeds impact speeds from 0 to 7 sqrt(g D_b) in the
scaling study's box (16 D_b wide, 2 D_b of grains below the deepest stop, deepened when a drop comes
nearer), iterations by the rule (solver.iterations = "auto"). At D_b/d = --arms-at, the drops at every
other speed (1.4, 4.2, 7) run again on the very same beds with twice the iterations and with dt halved
(--arms). A setting whose drops another study holds (--reuse experiments/output/scaling: its size-5,
size-12, gravity-1) runs there and computes nothing again. Writes in --out: resolution.csv (each setting's
numbers, errors over realizations), limits.csv (per quantity: power laws in both families, y = y_inf +
A (d/D_b)^p with y_inf's 95 % interval, the default's distance), resolution_arms.csv, resolution.md, .png. --merge
DIR adds DIR's rows (resolution.csv, resolution_arms.csv) of the settings and arms not run: one table from many runs.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

from resolution.study import (ARMS, ARMS_CSV, DEFAULT_DROP_SECONDS, GRAINS, SIZE, check_arguments, kept, plan_line,
                              run_arms, stored_in)
from resolution.report import write_report
from scaling.study import run_setting, setting_config, setting_name, write_csv

from bed2d import Config
from bed2d.analysis import AnalysisOptions
from bed2d.execution.sweep import SweepSpec
from bed2d.progress import Progress
from bed2d.spec import ConfigError, quick_config
from bed2d.spec_toml import with_overrides


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ratios", type=float, nargs="+", help=f"D_b/d at fixed D_b (default {GRAINS.values})")
    ap.add_argument("--sizes", type=float, nargs="+", help=f"D_b/d at fixed grains (default {SIZE.values})")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--speeds", type=int, default=6, help="impact speeds, 0 to 7 sqrt(g D_b)")
    ap.add_argument("--arms-at", type=float, help="D_b/d of the solver arms (16, else the finest; 0: none)")
    ap.add_argument("--arms", nargs="+", choices=list(ARMS), default=list(ARMS), help="which arms (default: both)")
    ap.add_argument("--skip", nargs="+", default=[], metavar="SETTING", help="settings to leave out (see --plan)")
    ap.add_argument("--reuse", type=Path, nargs="+", default=[], metavar="DIR", help="another study's --out")
    ap.add_argument("--merge", type=Path, metavar="DIR", help="keep DIR's rows of the settings not run")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--scheduler", help="a Dask scheduler address (instead of --workers)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/resolution"))
    ap.add_argument("--plan", action="store_true", help="print the settings and their estimated cost only")
    ap.add_argument("--quick", action="store_true", help="the small bed, 2 seeds, 3 speeds (seconds; not results)")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick drops cost less than a pool's start
    grains, sizes = (args.ratios or (GRAINS.quick_values if args.quick else GRAINS.values),
                     args.sizes or (SIZE.quick_values if args.quick else SIZE.values))
    arms_at = args.arms_at if args.arms_at is not None else (16.0 if 16.0 in grains else max(grains))
    try:
        check_arguments(grains, sizes, args.merge)
        base = with_overrides(quick_config() if args.quick else Config(), args.set)
        spec = SweepSpec(seeds=(1, 2) if args.quick else tuple(args.seeds), speeds=3 if args.quick else args.speeds)
        settings = [(c, v) for c, values in ((GRAINS, grains), (SIZE, sizes)) for v in values]
        if unknown := set(args.skip) - {setting_name(c, v) for c, v in settings}:
            raise ConfigError(f"--skip {' '.join(sorted(unknown))}: not a setting (see --plan)")
        configs = {setting_name(c, v): (c, v, setting_config(base, c, v, spec.max_speed, box_rules=not args.quick))
                   for c, v in settings if setting_name(c, v) not in args.skip}
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    def stored(name, cfg):  # the scaling study keeps the base (D_b/d = 8) under gravity-1
        return stored_in(cfg, spec, [d / n for d in args.reuse for n in (name, "gravity-1")])
    n_arms = {name: len(args.arms) if c is GRAINS and v == arms_at else 0 for name, (c, v, _) in configs.items()}
    lines, costs = zip(*(plan_line(name, cfg, spec, n_arms[name], stored(name, cfg))
                         for name, (c, v, cfg) in configs.items())) if configs else ((), ())
    print("\n".join(lines) + f"\nin all about {sum(costs):.4g} default drops, "
          f"{sum(costs) * DEFAULT_DROP_SECONDS / 3600:.0f} core-hours on pymunk")
    if args.plan:
        return 0
    options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75)) if args.quick else None
    sweep = {"workers": args.workers, "scheduler": args.scheduler, "progress": Progress(quiet=args.quick)}
    rows, arm_rows = kept(args.merge, [(c.name, v) for c, v, _ in configs.values()],
                          [(n, a) for n in configs if n_arms[n] for a in args.arms]) if args.merge else ([], [])
    for name, (control, value, cfg) in configs.items():
        row, runs = run_setting(cfg, spec, stored(name, cfg) or args.out / name, options, not args.quick, **sweep)
        rows.append({"family": control.name, "value": value, "d/D_b": 1 / value, **row})
        write_csv(args.out / "resolution.csv", rows)   # after every setting: nothing lost on a crash
        if n_arms[name] and runs:
            arm_rows += run_arms(name, runs, spec, args.out, args.arms, **sweep)
            write_csv(args.out / ARMS_CSV, arm_rows)
    command = " ".join(["python experiments/studies/resolution/run.py", *(argv or sys.argv[1:])])
    text = write_report(rows, arm_rows, args.out, command, base.projectile.diameter / base.bed.grain_diameter)
    print(f"{text}\nwrote {args.out / 'resolution.csv'}, limits.csv, resolution.md, resolution.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
