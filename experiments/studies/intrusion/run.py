"""Driven intrusion: the force law read directly, F(z, v) on a grid of beds x constant speeds x depths.

    python experiments/studies/intrusion/run.py [--seeds 1 2 3 4] [--speeds 0.05 0.1 ... 7] [--depth 2.5]
        [--bin 0.25] [--surface 1] [--set section.field=value ...] [--workers N] [--out DIR] [--plan] [--quick]
        [--drop-set solver.FIELD=VALUE ... --compare REFERENCE_DIR] [--free-fall RUNS_DIR]

The default's disk is driven down (drop.drive = "constant_speed") at each --speeds [sqrt(g D_b)] to --depth
D_b on each seed's bed: a resumable sweep (the same command computes only what is missing). The force on
it is averaged over depth bins of --bin D_b, then over bed realizations (bed2d.analysis.intrusion): the
map F(z, v), the slowest speed's slope k past --surface D_b, and F - F_slowest against v^2 at each depth:
C'(z) = m/d1 and the speed's exponent; each speed's entry transient (its peak, where it halves) and the
depth and time at which the quasi-static branch overtakes the speed's part (the crossover of Roth, Han &
Jaeger). Writes in --out: intrusion.csv (the map, SI and in V_c, D_b, m g), intrusion_drag.csv (C'(z), the
exponent), intrusion_fits.csv, intrusion_entry.csv, intrusion.md and intrusion.png.
--plan prints each speed's steps and the cost, runs nothing. --drop-set changes a solver field of the drive
but not of the settling (its runs start from the very beds of the reference), and --compare REFERENCE_DIR
(the same study without it) writes intrusion_solver.csv: each speed's paired change of the mean force below
--surface, of the entry peak (the largest force within 0.5 D_b) and of the force's slope below --surface,
mean over beds with its error (one speed is enough).
--free-fall RUNS_DIR (free-fall drops of the same configuration, e.g. `bed2d reproduce`'s or `bed2d check`'s)
integrates the map's law from their impact speeds and writes intrusion_free_fall.csv beside the final depths
and stop times of those on the map's beds; and, on 3 or more beds that both have, intrusion_cost.csv: the
beds and core-minutes each protocol needs to pin its friction and its drag to 10 % (95 %).
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

from intrusion.cost import cost_rows  # noqa: E402
from intrusion.report import drag_rows, figure, map_rows, markdown  # noqa: E402
from scaling.study import write_csv  # noqa: E402
from intrusion.study import (QUICK_SPEEDS, SPEEDS, entry_rows, fits,  # noqa: E402
                             free_fall_rows, paired_force_changes, plan, run)

from bed2d import Config  # noqa: E402
from bed2d.progress import Progress  # noqa: E402
from bed2d.record import load_runs  # noqa: E402
from bed2d.spec import ConfigError, quick_config  # noqa: E402
from bed2d.spec_toml import with_overrides  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--speeds", type=float, nargs="+", help=f"drive speeds [sqrt(g D_b)] (default {SPEEDS})")
    ap.add_argument("--depth", type=float, default=2.5, help="depth to drive to [D_b]")
    ap.add_argument("--bin", type=float, default=0.25, help="depth bins [D_b]")
    ap.add_argument("--surface", type=float, default=1.0, help="the slow branch's slope is fitted below this [D_b]")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--drop-set", action="append", default=[], metavar="solver.FIELD=VALUE",
                    help="a solver field of the drive, not of the settling")
    ap.add_argument("--compare", type=Path, metavar="DIR", help="the reference study's --out (with --drop-set)")
    ap.add_argument("--free-fall", type=Path, metavar="RUNS_DIR", help="free-fall drops to predict from the map")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/intrusion"))
    ap.add_argument("--plan", action="store_true", help="print each speed's steps and the cost only")
    ap.add_argument("--quick", action="store_true", help="the small bed, 2 seeds, 3 speeds (seconds; not results)")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick runs cost less than a pool's start
    speeds = args.speeds or (QUICK_SPEEDS if args.quick else SPEEDS)
    try:
        if min(speeds) <= 0 or len(set(speeds)) < (1 if args.compare else 2):
            raise ConfigError(f"--speeds {' '.join(f'{v:g}' for v in speeds)}: each > 0, at least two "
                              "(one with --compare)")
        if not (args.depth > 0 and 0 < args.bin <= args.depth and 0 <= args.surface < args.depth):
            raise ConfigError("--depth must be > 0, --bin in (0, --depth], --surface in [0, --depth)")
        base = with_overrides(quick_config() if args.quick else Config(), args.set)
        p = plan(base, [1, 2] if args.quick else args.seeds, tuple(sorted(speeds)), 1.5 if args.quick else args.depth)
        if not_solver := [s for s in args.drop_set if not s.startswith("solver.")]:
            raise ConfigError(f"--drop-set {not_solver[0]}: only solver fields (solver.FIELD=VALUE)")
        drop_set = with_overrides(p.base, args.drop_set, option="--drop-set") if args.drop_set else None
        if args.compare and not (drop_set and (args.compare / "runs.csv").is_file()):
            raise ConfigError(f"--compare {args.compare}: needs --drop-set and a study's --out (its runs.csv)")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    steps = p.steps()
    for v, n in zip(p.speeds_vc, steps):
        print(f"{v:g} V_c: {n} steps a run, {len(p.spec.seeds)} beds")
    print(f"in all {sum(steps) * len(p.spec.seeds)} steps, about {p.core_minutes():.0f} core-minutes on the default "
          "bed (and a settle a bed)")
    if args.plan:
        return 0
    runs = run(p, args.out, drop_set, workers=args.workers, progress=Progress(quiet=args.quick))
    if args.compare:
        reference = run(p, args.compare, workers=args.workers, progress=Progress(quiet=True))  # stored: reused
        rows = paired_force_changes(runs, reference, 0.5 if args.quick else args.surface)
        write_csv(args.out / "intrusion_solver.csv", [{"change": " ".join(args.drop_set), **r} for r in rows])
        for r in rows:
            print(f"{' '.join(args.drop_set)} at {r['speed/V_c']:.3g} V_c: mean force {r['mean force change']:+.1%} "
                  f"+- {r['mean force change_se']:.1%}, entry peak {r['entry peak change']:+.1%} "
                  f"+- {r['entry peak change_se']:.1%}, slope {r['slope change']:+.1%} +- {r['slope change_se']:.1%} "
                  f"({r['n_beds']} beds)")
        if len(p.speeds_vc) < 2:  # one speed: the comparison is all there is
            return 0
    failed = [r for r in runs if not r.ok]
    if failed:
        print(f"{len(failed)} runs did not reach their depth: {sorted({r.status for r in failed})}")
    try:
        fmap, numbers, drag = fits([r for r in runs if r.ok], args.bin, 0.5 if args.quick else args.surface)
    except ValueError as exc:  # too few bins for the fits: say which, in one line
        print(f"error: {exc}", file=sys.stderr)
        return 2
    g = p.base.bed.gravity
    entry = entry_rows([r for r in runs if r.ok])
    free_fall = []
    if args.free_fall:
        try:
            free_fall = free_fall_rows(fmap, load_runs(args.free_fall), g, p.spec.seeds)
        except FileNotFoundError:
            pass
        if not free_fall:
            print(f"error: --free-fall {args.free_fall}: no free-fall drops at rest on the beds of --seeds",
                  file=sys.stderr)
            return 2
        write_csv(args.out / "intrusion_free_fall.csv", free_fall)
        try:
            cost = cost_rows([r for r in runs if r.ok], [r for r in load_runs(args.free_fall) if r.ok and
                                                        r.config.drop.drive == "free"], args.surface)
        except ValueError as exc:  # fewer than 3 beds with both: no errors to scale
            print(f"no cost table: {exc}")
        else:
            write_csv(args.out / "intrusion_cost.csv", cost)
            for r in cost:
                print(f"{r['protocol']} {r['quantity']}: {r['value']:.4g}, jackknife se {r['jackknife se / value']:.1%} "
                      f"on {r['beds']} beds; {r['beds for 10 % (95 %)']} beds for 10 % (95 %), "
                      f"{r['core-minutes for 10 % (95 %)']:.0f} core-minutes")
        for r in free_fall:
            print(f"free fall at {r['impact_speed/V_c']:.3g} V_c: measured {r['final_depth/D_b']:.3f} +- "
                  f"{r['final_depth/D_b_se']:.3f} D_b, the map's law {r['predicted/D_b']:.3f} "
                  f"[{r['predicted/D_b_ci68_low']:.3f}, {r['predicted/D_b_ci68_high']:.3f}] D_b ({r['n_beds']} beds)")
    write_csv(args.out / "intrusion.csv", map_rows(fmap, g))
    write_csv(args.out / "intrusion_drag.csv", drag_rows(drag))
    write_csv(args.out / "intrusion_fits.csv", [numbers])
    write_csv(args.out / "intrusion_entry.csv", entry)
    command = "python experiments/studies/intrusion/run.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = markdown(fmap, numbers, drag, entry, g, command.strip())
    (args.out / "intrusion.md").write_text(text)
    figure(fmap, drag, g, args.out / "intrusion.png", free_fall)
    print(text)
    print(f"wrote {args.out / 'intrusion.csv'}, intrusion_drag.csv, intrusion_fits.csv, intrusion_entry.csv, "
          "intrusion.md and intrusion.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
