"""Is a prepared bed at rest at the drop's friction? Each bed settled again at bed.friction, measured before and after.

    python experiments/studies/packing/resettle.py [--set bed.pour_friction=2 --set bed.pour_drag=90] [--seeds 1 2]
        [--quick]

A packing made at a lower friction stays at rest at a higher one; one made at a higher friction did not
(poured at friction 2, a bed compacted by 0.013-0.019 at 0.5), so bed2d now settles such a bed again at
bed.friction (bed2d.spec.BedSpec.settled_again) and this script checks that it is at rest. Per bed this
prints the bulk area fraction, the coordination and the area fraction under the impact point as made and
after settling again at bed.friction (under the same criterion), the simulated time that took [ms] and the
largest grain displacement [grain diameters]. The beds as made come from the bed cache.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

from bed2d import Config, get_bed
from bed2d.progress import Progress
from bed2d.sim.bed import packing_under, settle, with_stats
from bed2d.sim.engine import make_engine
from bed2d.sim.packing import resolve_packing
from bed2d.spec import ConfigError, quick_config
from bed2d.spec_toml import with_overrides


def resettled(cfg: Config):
    """The bed of ``cfg`` as made (a packing target searched first), and settled again at cfg.bed.friction;
    (before, after, steps, settled)."""
    cfg = resolve_packing(cfg)
    bed, _ = get_bed(cfg.bed, cfg.solver)
    engine = make_engine(cfg.solver.settle_engine, cfg.bed, cfg.solver, bed.radius, bed.position, bed.angle,
                         settling=True)
    n_max = int(math.ceil(cfg.bed.max_settle_time / cfg.solver.dt))
    steps, settled = settle(engine, cfg.bed, cfg.solver.dt, n_max, 0.0, Progress(None, quiet=True))
    state = engine.read_grains()
    again = with_stats(dataclasses.replace(bed, **{k: state[k] for k in
                                                   ("position", "angle", "velocity", "angular_velocity")}))
    return bed, again, steps, settled


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2], help="bed realizations")
    ap.add_argument("--quick", action="store_true", help="bed2d.spec.quick_config: a small bed (seconds)")
    args = ap.parse_args(argv)
    try:
        base = with_overrides(quick_config() if args.quick else Config(), args.set)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("seed | bulk as made -> again | coordination | under the impact point | settling again [ms] | "
          "largest move [d]")
    for seed in args.seeds:
        cfg = base.replace(bed={"seed": seed})
        try:
            before, after, steps, settled = resettled(cfg)
        except ConfigError as exc:  # a packing target out of reach
            print(f"error: {exc}", file=sys.stderr)
            return 2
        x0, d_b = cfg.bed.width / 2 + cfg.projectile.x_offset, cfg.projectile.diameter
        under = [packing_under(b, x0, d_b)["packing_fraction"] for b in (before, after)]
        move = float(abs(after.position - before.position).max()) / cfg.bed.grain_diameter
        print(f"{seed} | {before.stats['area_fraction']:.4f} -> {after.stats['area_fraction']:.4f} | "
              f"{before.stats['coordination']:.3f} -> {after.stats['coordination']:.3f} | "
              f"{under[0]:.4f} -> {under[1]:.4f} | {steps * cfg.solver.dt * 1e3:.0f}"
              f"{'' if settled else ' (not settled)'} | {move:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
