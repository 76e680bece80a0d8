"""Intruder shape: the drag and the friction a disk, noses, a square and a plate feel, and whether they turn.

    python experiments/studies/shapes/run.py [--settings disk nose-30 ...] [--seeds 1 2 3 4] [--speeds 6]
        [--set section.field=value ...] [--workers N | --scheduler ADDRESS] [--out experiments/output/shapes]
        [--merge DIR] [--plan] [--quick]

Every shape W = D_b wide with the disk's mass per width (projectile.mass = 'disk'). First rotation fixed:
the disk, noses of half-angle 15, 30, 45 and 60 degrees, a square and a plate of aspect 0.25; then the noses
free to turn, released upright and tilted by 5 degrees (in the pile their fixed sibling needed, where
deeper). Each setting is a resumable sweep of --seeds x --speeds impact speeds from 0 to 7 sqrt(g W) in the
scaling study's box. Writes in --out shapes.csv (each setting's final depth, stop time, d1, k/m, C, kappa,
the closed law's terms and its out-of-sample closure, with errors over bed realizations; for the free ones
the turn (unsigned, signed) and drift at the top speed, the fraction of drops that turned past 10 degrees and
where they did, and the fraction of the moving ones that turned counter-clockwise, the tilt's way)
and shapes.png (the numbers against shape, and the free noses' turn against depth at the top speed).
--plan prints each setting's cost. --merge DIR adds DIR's shapes.csv rows of the settings not run: one
table from many runs.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

from scaling.study import write_csv
from shapes.study import QUICK, SETTINGS, as_deep_as_fixed, figure, in_order, kept, plan_line, run, setting

from bed2d import Config
from bed2d.analysis import AnalysisOptions
from bed2d.execution.sweep import SweepSpec
from bed2d.progress import Progress
from bed2d.spec import ConfigError, quick_config
from bed2d.spec_toml import with_overrides


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="+", help=f"of {', '.join(SETTINGS)} (default: all; --quick: "
                    f"{', '.join(QUICK)})")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--speeds", type=int, default=6, help="impact speeds, 0 to 7 sqrt(g W)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--scheduler", help="a Dask scheduler address (instead of --workers)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/shapes"))
    ap.add_argument("--merge", type=Path, metavar="DIR", help="keep DIR's rows of the settings not run")
    ap.add_argument("--plan", action="store_true", help="print the settings and their estimated cost only")
    ap.add_argument("--quick", action="store_true", help="the small bed, 4 shapes, 2 seeds, 3 speeds (not results)")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick drops cost less than a pool's start
    names = args.settings or (list(QUICK) if args.quick else list(SETTINGS))
    try:
        if unknown := [n for n in names if n not in SETTINGS]:
            raise ConfigError(f"--settings {' '.join(unknown)}: unknown (known: {', '.join(SETTINGS)})")
        if args.merge and not (args.merge / "shapes.csv").is_file():
            raise ConfigError(f"--merge {args.merge}: must hold shapes.csv")
        base = with_overrides(quick_config() if args.quick else Config(), args.set)
        spec = SweepSpec(seeds=(1, 2) if args.quick else tuple(args.seeds), speeds=3 if args.quick else args.speeds)
        rows = kept(args.merge, names) if args.merge else []
        configs = {n: setting(base, n, spec.max_speed, box_rules=not args.quick) for n in names}
        configs = configs if args.quick else {n: as_deep_as_fixed(c, n, rows) for n, c in configs.items()}
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    lines, costs = zip(*(plan_line(n, cfg, spec) for n, cfg in configs.items()))
    print("\n".join(lines) + f"\nin all about {sum(costs):.4g} default drops")
    if args.plan:
        return 0
    options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75)) if args.quick else None
    sweep = {"workers": args.workers, "scheduler": args.scheduler, "progress": Progress(quiet=args.quick)}
    runs_by_setting = {}
    for name, cfg in configs.items():
        cfg = cfg if args.quick else as_deep_as_fixed(cfg, name, rows)  # a sibling run in this call counts too
        row, runs_by_setting[name] = run(name, cfg, spec, args.out, options, not args.quick, **sweep)
        rows = in_order([*rows, row])
        write_csv(args.out / "shapes.csv", rows)   # after every setting: nothing lost on a crash
    path = figure(rows, {n: r for n, r in runs_by_setting.items() if r}, args.out)
    for r in rows:
        print(f"{r['setting']:22s} d/W at {r.get('top_speed/V_c', float('nan')):.1f} V_c: "
              f"{r.get('final_depth/D_b', float('nan')):.3f} +- {r.get('final_depth/D_b_se', float('nan')):.3f}, "
              f"turn {r.get('rotation/deg', float('nan')):.1f} deg")
    print(f"wrote {args.out / 'shapes.csv'}, {path.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
