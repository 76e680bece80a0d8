"""Fill-depth convergence at fixed packing: the default fill against a deeper one, both beds prepared to the
same area fraction under the impact point.

    python experiments/studies/convergence/fill_depth.py [--packing 0.803] [--factor 2] [--seeds 1 2 3 4 5 6 7 8]
        [--speed 7] [--workers 2] [--out experiments/output/fill_depth] [--plan] [--quick]

Each fill is a resumable sweep of one drop per bed at --speed sqrt(g D_b), every bed reaching
bed.packing_fraction = --packing within 0.002 by its own pour. Writes fill_depth.csv (one row
per drop: fill, seed, pour friction, pour drag [1/s], packing reached, final depth [m] and in D_b, stop time [s]) and
prints, per fill, the mean packing and final depth with standard errors over beds, and the deep fill's
final depth over the default's (independent beds: the error of the ratio combines both).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from bed2d import Config
from bed2d.analysis import standard_error
from bed2d.execution.sweep import height_for_speed, run_drops
from bed2d.progress import Progress
from bed2d.record import atomic_write
from bed2d.spec import ConfigError, quick_config


def configs(base: Config, fill: float, packing: float, seeds, speed: float) -> list[Config]:
    cfg = base.replace(bed={"fill_depth": round(fill, 9), "packing_fraction": packing})
    v0 = speed * math.sqrt(cfg.bed.gravity * cfg.projectile.diameter)
    return [cfg.replace(bed={"seed": s}, drop={"height": height_for_speed(v0, cfg.bed.gravity)}) for s in seeds]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--packing", type=float, help="area fraction under the impact point of both fills "
                    "(default: 0.803, the default pour's mean on 4 beds, docs/packing.md; --quick: 0.80)")
    ap.add_argument("--factor", type=float, default=2.0, help="the deep fill over the default's")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(1, 9)))
    ap.add_argument("--speed", type=float, default=7.0, help="impact speed [sqrt(g D_b)]")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/fill_depth"))
    ap.add_argument("--plan", action="store_true", help="print the two settings and run nothing")
    ap.add_argument("--quick", action="store_true", help="the small bed, 2 seeds, within 0.01 (seconds)")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick drops cost less than a pool's start
    base = quick_config(bed={"packing_tolerance": 0.01}) if args.quick else Config()  # the small bed's window is noisy
    seeds = [1, 2] if args.quick else args.seeds
    args.packing = args.packing or (0.80 if args.quick else 0.803)
    try:
        if not (args.factor > 1 and 0 < args.packing < 1 and args.speed >= 0):
            raise ConfigError("--factor must be > 1, --packing in (0, 1), --speed >= 0")
        fills = {"default": base.bed.fill_depth, f"x{args.factor:g}": args.factor * base.bed.fill_depth}
        sets = {name: configs(base, fill, args.packing, seeds, args.speed) for name, fill in fills.items()}
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for name, cfgs in sets.items():
        c = cfgs[0]
        print(f"fill {name}: {c.bed.fill_depth * 100:.1f} cm ({c.bed.fill_depth / c.projectile.diameter:.1f} D_b), "
              f"{c.drop_iterations} iterations, {len(cfgs)} beds, packing {args.packing:g} under the impact point")
    if args.plan:
        return 0
    rows, depth = [], {}
    for name, cfgs in sets.items():
        try:
            runs = [r for r in run_drops(cfgs, args.out / f"fill-{name}", workers=args.workers,
                                         progress=Progress(quiet=args.quick)).runs if r.ok]
        except ConfigError as exc:  # a target a bed cannot reach
            print(f"error: {exc}", file=sys.stderr)
            return 2
        d_b = cfgs[0].projectile.diameter
        for r in sorted(runs, key=lambda r: r.config.bed.seed):
            s = r.summary
            rows.append({"fill": name, "fill_depth": r.config.bed.fill_depth, "seed": r.config.bed.seed,
                         "pour_friction": r.config.bed.pour_friction, "pour_drag": r.config.bed.pour_drag,
                         "packing_fraction": r.bed_stats["packing_fraction"],
                         "final_depth": s.final_depth, "final_depth/D_b": s.final_depth / d_b, "stop_time": s.stop_time})
        phi = np.array([r["packing_fraction"] for r in rows if r["fill"] == name])
        depth[name] = np.array([r["final_depth/D_b"] for r in rows if r["fill"] == name])
        print(f"fill {name}: packing {phi.mean():.4f} +- {standard_error(phi):.4f}, final depth "
              f"{depth[name].mean():.3f} +- {standard_error(depth[name]):.3f} D_b ({len(runs)} beds)")
    (shallow, deep) = depth.values()
    ratio = deep.mean() / shallow.mean()
    se = ratio * math.hypot(standard_error(deep) / deep.mean(), standard_error(shallow) / shallow.mean())
    print(f"deep / default final depth: {ratio:.4f} +- {se:.4f}")
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out / "fill_depth.csv") as fh:
        fh.write(",".join(rows[0]) + "\n" + "".join(",".join(f"{v:.6g}" if isinstance(v, float) else str(v)
                                                              for v in r.values()) + "\n" for r in rows))
    print(f"wrote {args.out / 'fill_depth.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
