"""Bed preparation as a control: what the protocols reach, and the impact against the packing fraction.

    python experiments/packing.py [--range] [--packings 0.79 0.81 0.83 0.84] [--seeds 1 2 3 4 5 6]
        [--speeds 8] [--workers N] [--out experiments/output/packing] [--plan] [--quick]

--range settles each seed's bed under every protocol of RANGE and writes range.csv: per bed, the area
fraction under the impact point (+-3 D_b, 0.25-2.25 D_b deep), the bulk's, coordination and rattlers.
The study runs, at each target (bed.packing_fraction, reached on each bed within 0.002 by its pour
friction), a resumable sweep of --seeds x --speeds impact speeds, 0-7 sqrt(g D_b), in a box by the
scaling study's rules, and writes packing.csv: the packing reached, final depth and stop time at the top
speed, d1, k/m, C, kappa, the closed law's terms, with standard errors over bed realizations.
"""

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from scaling_laws.study import Control, relative_cost, run_setting, setting_config, write_csv

from bed2d import Config, get_bed
from bed2d.analysis import AnalysisOptions, mean_over_realizations
from bed2d.execution.sweep import SweepSpec
from bed2d.sim.bed import packing_under
from bed2d.spec import quick_config

RANGE = {**{f"pour_friction-{mu:g}": {"pour_friction": mu} for mu in (0.0, 0.1, 0.2, 0.5, 1.0, 2.0)},
         "tap-10x2g": {"preparation": "tap", "taps": 10, "tap_amplitude": 2.0}}
PACKING = Control("packing", "phi", (0.79, 0.81, 0.83, 0.84), (0.77, 0.80),
                  lambda cfg, x: cfg.replace(bed={"packing_fraction": x}), {})


def measure(name: str, cfg: Config) -> dict:
    """One bed of the range: its packing under the impact point and in the bulk."""
    bed, _ = get_bed(cfg.bed, cfg.solver)
    p = packing_under(bed, cfg.bed.width / 2 + cfg.projectile.x_offset, cfg.projectile.diameter)
    return {"protocol": name, "seed": cfg.bed.seed, "packing_fraction": p["packing_fraction"],
            "bulk_area_fraction": bed.stats["area_fraction"],
            **{k: bed.stats[k] for k in ("coordination", "rattler_fraction", "settle_time", "settled")}}


def reach(base: Config, seeds, workers: int, out: Path) -> int:
    jobs = [(name, base.replace(bed={**change, "seed": s})) for name, change in RANGE.items() for s in seeds]
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(measure, *zip(*jobs)))
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "range.csv", rows)
    for name in RANGE:
        mine = [r for r in rows if r["protocol"] == name]
        phi, se, n = mean_over_realizations([r["packing_fraction"] for r in mine], [r["seed"] for r in mine])
        print(f"{name:18s} under the impact point {phi:.4f} +- {se:.4f} ({n} beds), bulk "
              f"{sum(r['bulk_area_fraction'] for r in mine) / len(mine):.4f}")
    print(f"wrote {out / 'range.csv'}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--range", action="store_true", help="what the protocols reach, per bed; no drops")
    ap.add_argument("--packings", type=float, nargs="+", help="target area fractions under the impact point")
    ap.add_argument("--seeds", type=int, nargs="+", help="bed realizations (default: 1-6; --range 1-4)")
    ap.add_argument("--speeds", type=int, default=8, help="impact speeds, 0 to 7 sqrt(g D_b)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/packing"))
    ap.add_argument("--plan", action="store_true", help="print the settings and their estimated cost only")
    ap.add_argument("--quick", action="store_true", help="the small bed, 2 packings, 2 seeds, 3 speeds (seconds)")
    args = ap.parse_args(argv)
    base = quick_config() if args.quick else Config()
    if args.range:
        return reach(base, args.seeds or ([1, 2] if args.quick else [1, 2, 3, 4]), args.workers, args.out)
    packings = args.packings or (PACKING.quick_values if args.quick else PACKING.values)
    if any(not 0 < p < 1 for p in packings):
        print(f"error: --packings {' '.join(map(str, packings))}: each must be in (0, 1)", file=sys.stderr)
        return 2
    spec = SweepSpec(seeds=tuple(args.seeds or ((1, 2) if args.quick else range(1, 7))),
                     speeds=3 if args.quick else args.speeds)
    options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75)) if args.quick else None
    rows = []
    for phi in packings:
        cfg = setting_config(base, PACKING, phi, spec.max_speed, box_rules=not args.quick)
        cost = relative_cost(cfg, base) * len(spec.configs(cfg))
        print(f"packing-{phi:g}: box {cfg.bed.width * 100:.1f} x {cfg.bed.fill_depth * 100:.1f} cm, "
              f"{len(spec.configs(cfg))} drops, about {cost:.0f} default drops (and each bed's search)")
        if args.plan:
            continue
        row, runs = run_setting(cfg, spec, args.out / f"packing-{phi:g}", options, box_rules=not args.quick,
                                workers=args.workers)
        phi_reached, phi_se, _ = mean_over_realizations([r.bed_stats["packing_fraction"] for r in runs],
                                                        [r.config.bed.seed for r in runs])
        rows.append({"target": phi, "packing_fraction": phi_reached, "packing_fraction_se": phi_se, **row})
    if rows:
        write_csv(args.out / "packing.csv", rows)
        print(f"wrote {args.out / 'packing.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
