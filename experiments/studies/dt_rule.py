"""The time step against the final depth on the very same beds: is a step in proportion to the grain converged?

    python experiments/studies/dt_rule.py [--config FILE] [--set section.field=value ...] --dts 6.667e-5 3.333e-5
        [--speeds 4.2 7] [--seeds 1 2 3 4] [--workers N] [--out experiments/output/dt_rule]

Every --dts value drops onto the beds the configuration's own solver settles (bed2d.sim.cache.share_beds),
so the drops differ in the drop phase's time step alone; the first value is the reference. For each
other value and impact speed [sqrt(g D_b)]: the paired relative change of the final depth over the beds
with its standard error, and the projectile's travel per step at that speed, v dt / d [grain diameters].
Finished drops are kept: a second call adds what is missing (speed by speed, so a stopped call keeps whole
pairs).
Writes dt_rule.csv (dt [s], speed [sqrt(g D_b)], v dt / d, final depth [D_b], change, its standard error,
beds) in --out and prints it as a table.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from bed2d.analysis import paired_depth_changes
from bed2d.execution.sweep import SweepSpec, height_for_speed, run_sweep
from bed2d.progress import Progress
from bed2d.record import atomic_write
from bed2d.sim.cache import share_beds
from bed2d.spec import ConfigError, load_config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, help="a bed2d TOML (default: the embedded configuration)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--dts", type=float, nargs="+", required=True,
                    help="drop time steps [s]; the first is the reference")
    ap.add_argument("--speeds", type=float, nargs="+", default=[4.2, 7.0], help="impact speeds [sqrt(g D_b)]")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/dt_rule"))
    args = ap.parse_args(argv)
    try:
        base = load_config(args.config, args.set)
        if len(args.dts) < 2 or any(dt <= 0 for dt in args.dts):
            raise ConfigError(f"--dts {' '.join(map(str, args.dts))}: at least two, each > 0 [s]")
        if any(v <= 0 for v in args.speeds):
            raise ConfigError(f"--speeds {' '.join(map(str, args.speeds))}: each must be > 0 [sqrt(g D_b)]")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    v_c = math.sqrt(base.bed.gravity * base.projectile.diameter)
    rows = []
    for speed in args.speeds:
        spec = SweepSpec(seeds=tuple(args.seeds), heights=(height_for_speed(speed * v_c, base.bed.gravity),))
        runs = {}
        for dt in args.dts:
            cfg = base.replace(solver={"dt": dt})
            beds = args.out / "beds" / f"dt-{dt:g}"
            share_beds(spec.configs(cfg), base.solver, beds)
            sweep = run_sweep(cfg, spec, args.out / f"dt-{dt:g}", workers=args.workers, cache_dir=beds,
                              progress=Progress())
            runs[dt] = [r for r in sweep.runs if r.ok]
        for dt in args.dts:
            change = paired_depth_changes(runs[dt], runs[args.dts[0]])["by_speed"]
            m, se, n = next(iter(change.values()), (math.nan, math.nan, 0))
            depth = np.mean([r.summary.final_depth for r in runs[dt]]) / base.projectile.diameter
            rows.append({"dt": dt, "speed/V_c": speed, "v dt/d": speed * v_c * dt / base.bed.grain_diameter,
                         "final_depth/D_b": depth, "change": m, "change_se": se, "n_beds": n})
        with atomic_write(args.out / "dt_rule.csv") as fh:   # after every speed: nothing lost on a crash
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    print("| dt [s] | v0 [V_c] | v0 dt / d | final depth [D_b] | change against the first | beds |\n"
          "|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['dt']:.4g} | {r['speed/V_c']:g} | {r['v dt/d']:.3f} | {r['final_depth/D_b']:.3f} | "
              f"{100 * r['change']:+.1f} ± {100 * r['change_se']:.1f} % | {r['n_beds']} |")
    print(f"wrote {args.out / 'dt_rule.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
