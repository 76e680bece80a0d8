"""2D scaling laws: d1, k and the final depth against projectile size, density ratio, grain friction and gravity.

    python experiments/studies/scaling/run.py [--controls size density friction] [--seeds 1 2 3 4] [--speeds 6]
        [--skip SETTING ...] [--workers N | --scheduler ADDRESS] [--out experiments/output/scaling] [--plan] [--quick]

One control at a time around the default (experiments/studies/scaling/study.py lists the values and the
3D claims), each setting a resumable `bed2d sweep` of --seeds x --speeds impact speeds from 0 to 7
sqrt(g D_b), in a box at least 16 D_b wide and deep enough for its deepest impact. Writes in --out:
one sweep folder per setting, scaling.csv (every setting's fitted terms, final depth, stop time, C and
kappa, with standard errors over realizations), exponents.csv and scaling.md (power laws with 95 %
intervals beside the 3D exponents), scaling.png, collapse.png. --plan prints each setting's box and cost, runs nothing.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

from scaling.report import figures, markdown, write_markdown
from scaling.study import (CONTROLS, box_line, check_controls, exponents, relative_cost, run_setting, setting_config,
                                setting_name, write_csv)

from bed2d import Config
from bed2d.analysis import AnalysisOptions
from bed2d.execution.sweep import SweepSpec
from bed2d.progress import Progress
from bed2d.spec import ConfigError, quick_config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controls", nargs="+", help=f"of {', '.join(CONTROLS)} (default: all; --quick: density)")
    ap.add_argument("--skip", nargs="+", default=[], metavar="SETTING", help="settings to leave out, by the names "
                    "--plan prints (e.g. friction-0.1)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--speeds", type=int, default=6, help="impact speeds from 0 to 7 sqrt(g D_b)")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--scheduler", help="a Dask scheduler address")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/scaling"))
    ap.add_argument("--plan", action="store_true", help="print the settings and their estimated cost only")
    ap.add_argument("--quick", action="store_true",
                    help="the small bed as it is (no box rules), 3 seeds, 4 speeds: about 20 s a control")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick drops cost less than a pool's start
    try:
        controls = check_controls(args.controls or (["density"] if args.quick else list(CONTROLS)))
        spec = SweepSpec(seeds=(1, 2, 3) if args.quick else tuple(args.seeds), speeds=4 if args.quick else args.speeds)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    base = quick_config() if args.quick else Config()
    # the quick bed's projectile is 3 grains across and stops within 1.5 D_b: fit shallower depths
    options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75)) if args.quick else None
    settings = [(c, v) for c in controls for v in (c.quick_values if args.quick else c.values)]
    unknown = set(args.skip) - {setting_name(c, v) for c, v in settings}
    if unknown:
        print(f"error: --skip {' '.join(sorted(unknown))}: not a setting of these controls (see --plan)",
              file=sys.stderr)
        return 2
    settings = [(c, v) for c, v in settings if setting_name(c, v) not in args.skip]
    total, planned = 0.0, {}
    for control, value in settings:
        cfg = setting_config(base, control, value, spec.max_speed, box_rules=not args.quick)
        name = setting_name(control, value)
        if cfg in planned:
            print(f"{name}: the configuration of {planned[cfg]}, its drops reused")
            continue
        planned[cfg] = name
        cost = relative_cost(cfg, base) * len(spec.configs(cfg))
        total += cost
        print(f"{name}: {box_line(cfg)}, {len(spec.configs(cfg))} drops, about {cost:.0f} default drops")
    print(f"in all about {total:.0f} default drops")
    if args.plan:
        return 0
    rows, runs_by_setting, done = [], {}, {}  # done: the base sits in every control, so it runs once
    for control, value in settings:
        cfg = setting_config(base, control, value, spec.max_speed, box_rules=not args.quick)
        if cfg in done:
            row, runs = done[cfg]
        else:
            out = args.out / setting_name(control, value)
            row, runs = done[cfg] = run_setting(cfg, spec, out, options, not args.quick, workers=args.workers,
                                                scheduler=args.scheduler, progress=Progress(quiet=args.quick))
        rows.append({"control": control.name, "value": value, **row})
        runs_by_setting[(control.name, value)] = runs
        write_csv(args.out / "scaling.csv", rows)  # after every setting: nothing lost on a crash
    fits = exponents(rows)
    write_csv(args.out / "exponents.csv", fits)
    text = markdown(rows, fits, runs_by_setting, "python experiments/studies/scaling/run.py " + " ".join(argv or sys.argv[1:]))
    write_markdown(args.out / "scaling.md", text)
    paths = figures(rows, fits, runs_by_setting, args.out)
    print(text)
    print(f"wrote {args.out / 'scaling.csv'}, exponents.csv, scaling.md, {', '.join(p.name for p in paths)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
