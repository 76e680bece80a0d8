"""Bed preparation as a control: what the protocols reach, and the impact against the packing fraction.

    python experiments/studies/packing/run.py [--range] [--packings 0.79 0.81 0.83 0.84 | --protocols NAME ...]
        [--seeds 1 2 3 4 5 6] [--speeds 8] [--workers N] [--out experiments/output/packing] [--merge docs]
        [--plan] [--quick]

--range settles each seed's bed under every protocol of RANGE (or --protocols) and writes range.csv:
per bed, the area fraction under the impact point (+-3 D_b, 0.25-2.25 D_b deep), the bulk's,
coordination and rattlers.
The study: at each target (bed.packing_fraction, reached on each bed within 0.002 by its pour)
a resumable sweep of --seeds x --speeds, 0-7 sqrt(g D_b), in the scaling study's box; packing.csv: the
packing reached, final depth and stop time at the top speed, d1, k/m, C, kappa and the closed law's
terms, with standard errors over bed realizations. With --protocols (without --range) the settings are
preparations instead (`default`, or a name of RANGE; none named: PREPARATIONS, loosest to densest),
each bed one pour, the packing it reaches measured, not searched for. --merge DIR adds DIR's rows (its
packing.csv and packing_drops.csv) of the other preparations of PREPARATIONS: one arm rerun alone.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

from packing.study import PACKING, PREPARATIONS, PROTOCOL, PROTOCOLS, reach, study
from packing.report import drop_rows, figure, markdown, merged
from scaling.report import write_markdown
from scaling.study import write_csv

from bed2d import Config
from bed2d.execution.sweep import SweepSpec
from bed2d.spec import ConfigError, quick_config

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--range", action="store_true", help="what the protocols reach, per bed; no drops")
    ap.add_argument("--protocols", nargs="*", choices=list(PROTOCOLS),
                    help="--range: these only (default: all); else the study at these preparations "
                         f"(none named: {' '.join(PREPARATIONS)})")
    ap.add_argument("--packings", type=float, nargs="+", help="target area fractions under the impact point")
    ap.add_argument("--seeds", type=int, nargs="+", help="bed realizations (default: 1-6; --range 1-4)")
    ap.add_argument("--speeds", type=int, default=8, help="impact speeds, 0 to 7 sqrt(g D_b)")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/packing"))
    ap.add_argument("--merge", type=Path, metavar="DIR", help="keep DIR's rows of the other preparations")
    ap.add_argument("--plan", action="store_true", help="print the settings and their estimated cost only")
    ap.add_argument("--quick", action="store_true", help="the small bed, 2 packings, 2 seeds, 3 speeds (seconds)")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick drops cost less than a pool's start
    if args.merge and not all((args.merge / f).is_file() for f in ("packing.csv", "packing_drops.csv")):
        print(f"error: --merge {args.merge}: must hold packing.csv and packing_drops.csv", file=sys.stderr)
        return 2
    base = quick_config(bed={"packing_tolerance": 0.01}) if args.quick else Config()  # a small, noisy window
    if args.range:
        return reach(base, args.seeds or ([1, 2] if args.quick else [1, 2, 3, 4]), args.workers, args.out,
                     args.protocols)
    by_protocol = args.protocols is not None and not args.packings
    control = PROTOCOL if by_protocol else PACKING
    if by_protocol:
        settings = args.protocols or (PROTOCOL.quick_values if args.quick else PREPARATIONS)
    else:
        settings = args.packings or (PACKING.quick_values if args.quick else PACKING.values)
    spec = SweepSpec(seeds=tuple(args.seeds or ((1, 2) if args.quick else range(1, 7))),
                     speeds=3 if args.quick else args.speeds)
    try:
        if not by_protocol and any(not 0 < p < 1 for p in settings):
            raise ConfigError(f"--packings {' '.join(map(str, settings))}: each must be in (0, 1)")
        rows, runs_by_setting = study(base, settings, spec, args, control)
    except ConfigError as exc:  # a bad argument, or a target a bed cannot reach
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if rows:
        drops = drop_rows(runs_by_setting)
        if args.merge:
            rows, drops = merged(rows, drops, args.merge, PREPARATIONS)
        write_csv(args.out / "packing.csv", rows)
        write_csv(args.out / "packing_drops.csv", drops)
        command = "python experiments/studies/packing/run.py " + " ".join(argv if argv is not None else sys.argv[1:])
        write_markdown(args.out / "packing.md", markdown(rows, drops, command))
        figure(rows, drops, args.out)
        print(f"wrote {args.out / 'packing.csv'}, packing_drops.csv, packing.md and packing.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
