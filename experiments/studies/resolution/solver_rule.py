"""The drop solver's time step or iterations against the final depth on the very same beds: is the rule converged?

    python experiments/studies/resolution/solver_rule.py [--config FILE] [--set section.field=value ...]
        --vary dt 6.667e-5 3.333e-5 | --vary iterations auto 220 [--drop-set solver.dt=6.667e-5 ...]
        [--speeds 4.2 7] [--seeds 1 2 3 4] [--workers N] [--out experiments/output/solver_rule]

Every --vary value drops onto the beds the configuration's own solver settles (bed2d.sim.cache.share_beds),
so the drops differ in that one field of the drop phase alone; the first value is the reference. --drop-set
changes a solver field of every value's drops but not of the settling (iterations at another dt on the
same beds). For each other value and impact speed [sqrt(g D_b)]: the paired relative change of the final
depth over the beds with its standard error, and the projectile's travel per step at that speed, v dt / d
[grain diameters]. Finished drops are kept: a second call adds what is missing (speed by speed, so a
stopped call keeps whole pairs).
Writes solver_rule.csv (dt [s], iterations, speed [sqrt(g D_b)], v dt / d, final depth [D_b], change, its
standard error, beds) in --out and prints it as a table.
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
from bed2d.spec import AUTO, ConfigError
from bed2d.spec_toml import load_config, with_overrides

RULES = {"dt": "each > 0 [s]", "iterations": f"each an integer > 0 or {AUTO!r}"}


def solver_value(field: str, text: str):
    """A --vary value as the solver field takes it, or a ConfigError naming the rule."""
    try:
        value = (float(text) if field == "dt" else text if text == AUTO else int(text))
    except ValueError:
        value = None
    if value is None or (value != AUTO and value <= 0):
        raise ConfigError(f"--vary {field} {text}: {RULES[field]}")
    return value


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, help="a bed2d TOML (default: the embedded configuration)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--vary", nargs="+", required=True, metavar=("FIELD", "VALUE"),
                    help=f"a drop solver field ({', '.join(RULES)}) and its values; the first is the reference")
    ap.add_argument("--drop-set", action="append", default=[], metavar="solver.FIELD=VALUE",
                    help="a solver field of every value's drops, not of the settling")
    ap.add_argument("--speeds", type=float, nargs="+", default=[4.2, 7.0], help="impact speeds [sqrt(g D_b)]")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/solver_rule"))
    args = ap.parse_args(argv)
    field, texts = args.vary[0], args.vary[1:]
    try:
        base = load_config(args.config, args.set)
        if field not in RULES or len(texts) < 2:
            raise ConfigError(f"--vary {' '.join(args.vary)}: a field of {', '.join(RULES)}, then at least two values")
        values = [solver_value(field, t) for t in texts]
        if any(v <= 0 for v in args.speeds):
            raise ConfigError(f"--speeds {' '.join(map(str, args.speeds))}: each must be > 0 [sqrt(g D_b)]")
        if not_solver := [s for s in args.drop_set if not s.startswith("solver.")]:
            raise ConfigError(f"--drop-set {not_solver[0]}: only solver fields (solver.FIELD=VALUE)")
        drops = with_overrides(base, args.drop_set, option="--drop-set")
        configs = {v: drops.replace(solver={field: v}) for v in values}
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    v_c = math.sqrt(base.bed.gravity * base.projectile.diameter)
    rows = []
    for speed in args.speeds:
        spec = SweepSpec(seeds=tuple(args.seeds), heights=(height_for_speed(speed * v_c, base.bed.gravity),))
        runs = {}
        for value, cfg in configs.items():
            name = f"{field}-{value:g}" if field == "dt" else f"{field}-{value}"
            share_beds(spec.configs(cfg), base.solver, args.out / "beds" / name)
            sweep = run_sweep(cfg, spec, args.out / name, workers=args.workers, cache_dir=args.out / "beds" / name,
                              progress=Progress())
            runs[value] = [r for r in sweep.runs if r.ok]
        for value, cfg in configs.items():
            change = paired_depth_changes(runs[value], runs[values[0]])["by_speed"]
            m, se, n = next(iter(change.values()), (math.nan, math.nan, 0))
            depth = np.mean([r.summary.final_depth for r in runs[value]]) / base.projectile.diameter
            rows.append({"dt": cfg.solver.dt, "iterations": cfg.drop_iterations, "speed/V_c": speed,
                         "v dt/d": speed * v_c * cfg.solver.dt / base.bed.grain_diameter,
                         "final_depth/D_b": depth, "change": m, "change_se": se, "n_beds": n})
        with atomic_write(args.out / "solver_rule.csv") as fh:   # after every speed: nothing lost on a crash
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    print("| dt [s] | iterations | v0 [V_c] | v0 dt / d | final depth [D_b] | change against the first | beds |\n"
          "|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['dt']:.4g} | {r['iterations']} | {r['speed/V_c']:g} | {r['v dt/d']:.3f} | "
              f"{r['final_depth/D_b']:.3f} | {100 * r['change']:+.1f} ± {100 * r['change_se']:.1f} % | {r['n_beds']} |")
    print(f"wrote {args.out / 'solver_rule.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
