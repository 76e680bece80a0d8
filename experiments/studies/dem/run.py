"""The same bed and the same drops in LAMMPS (soft-sphere DEM) and in bed2d (rigid contacts), side by side.

    pip install -e '.[dem]'
    python experiments/studies/dem/run.py [--config FILE] [--set bed.friction=0.3 ...] [--seeds 1 2 3 4]
        [--speeds 1 3 5 7] [--stiffness 1] [--kt 0.29] [--restitution 0.1] [--jobs 2 --ranks 1] [--out experiments/output/dem_crosscheck] [--quick]

Both engines drop onto the same grains: bed2d's settled bed for each seed, which the DEM reads, with
each grain made smaller by the least that removes the rigid contacts' overlaps, and settles again
under the same criterion (or, with --preparation pour, the DEM pours the same grains from bed2d's
starting grid itself). The contact law (experiments/studies/dem/soft_sphere.py): a Hookean normal spring
stiff enough for a --overlap of the mean grain diameter at --overlap-speed, times --stiffness, damped
to a --restitution; a tangential spring (2/7 of it) capped by each pair's configured friction. Writes
in --out: the runs (bed2d/, lammps.../, readable by `bed2d analyze`), dem_crosscheck.csv (engine, seed,
impact_speed [m/s], final_depth [m], stop_time [s], peak_decel [m/s^2], wall_time [s]), dem_beds.csv,
dem_crosscheck.md and dem_crosscheck.png (a status column; runs that never came to rest are counted and
left out of the comparison). Runs go to folders named by a hash of their whole setup (configuration,
soft model, preparation, ranks): a second call adds what is missing, another setting into the same --out
is computed in folders of its own, and the tables show the runs of this call's configuration (with
every soft-model variant run on it). Same seeds, settings and --ranks: same numbers (1 rank by default).
"""

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/studies: a study folder is a package

from dem.soft_sphere import (BOX2D, DEFAULT_MODEL, ENGINE, PREPARATIONS, SoftModel, engine_folder, lammps_binary,
                             run_crosscheck, seed_configs)
from dem.report import write_tables

from bed2d.spec import ConfigError, quick_config

from bed2d.spec_toml import load_config, with_overrides


def check_args(args) -> None:
    """One-line errors for the arguments that no configuration rule covers."""
    rules = [("--overlap", args.overlap, 0 < args.overlap < 0.2, "must be in (0, 0.2)"),
             ("--overlap-speed", args.overlap_speed, args.overlap_speed > 0, "must be > 0 [sqrt(g D_b)]"),
             ("--stiffness", args.stiffness, args.stiffness > 0, "must be > 0"),
             ("--kt", args.kt, args.kt > 0, "must be > 0"),
             ("--restitution", args.restitution, 0 < args.restitution <= 1, "must be in (0, 1] (LAMMPS refuses 0)"),
             ("--jobs", args.jobs, args.jobs >= 1, "must be >= 1"), ("--ranks", args.ranks, args.ranks >= 1, "must be >= 1"),
             ("--speeds", args.speeds, all(0 <= s <= 20 for s in args.speeds), "each must be in [0, 20] [sqrt(g D_b)]"),
             ("--seeds", args.seeds, all(s >= 0 for s in args.seeds), "each must be >= 0")]
    for name, value, ok, rule in rules:
        if not ok:
            raise ConfigError(f"{name} = {value!r}: {rule}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, help="a bed2d TOML (default: bed2d's default configuration)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field")
    ap.add_argument("--quick", action="store_true", help="bed2d.spec.quick_config: a 6 cm box, seconds (not results)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="bed realizations")
    ap.add_argument("--speeds", type=float, nargs="+", default=[1.0, 3.0, 5.0, 7.0], help="impact speeds [sqrt(g D_b)]")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/dem_crosscheck"))
    ap.add_argument("--overlap", type=float, default=0.01, help="largest overlap [mean grain diameters]")
    ap.add_argument("--overlap-speed", type=float, default=7.0, help="impact speed of that overlap [sqrt(g D_b)]")
    ap.add_argument("--stiffness", type=float, default=1.0, help="kn times the --overlap value, for its convergence")
    ap.add_argument("--kt", type=float, default=DEFAULT_MODEL["kt"], help="tangential stiffness / kn")
    ap.add_argument("--restitution", type=float, default=0.1, help="the DEM's normal restitution")
    ap.add_argument("--preparation", choices=PREPARATIONS, default="bed2d",
                    help="the DEM settles bed2d's bed (default), or pours the same grains itself")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once")
    ap.add_argument("--ranks", type=int, default=1,
                    help="MPI ranks of each LAMMPS run (the DEM's digits depend on it: 1 by default, so that "
                         "the plain command gives the same numbers on any machine)")
    ap.add_argument("--engines", nargs="+", choices=("bed2d", ENGINE, BOX2D), default=["bed2d", ENGINE],
                    help="bed2d (pymunk), lammps, and box2d (bed2d on Box2D, into pymunk's beds)")
    args = ap.parse_args(argv)
    args.seeds, args.speeds = (args.seeds[:1], args.speeds[:1]) if args.quick else (args.seeds, args.speeds)
    try:
        check_args(args)
        base = (with_overrides(quick_config(), args.set) if args.quick and not args.config
                else load_config(args.config, args.set))
        if ENGINE in args.engines:
            lammps_binary(base.projectile)
        beds = seed_configs(base, args.seeds, args.preparation)  # a packing target: one search a bed
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model = SoftModel.for_config(base, args.overlap, args.overlap_speed * math.sqrt(base.bed.gravity * base.projectile.diameter),
                                 args.stiffness, args.restitution, args.kt)
    print(f"DEM: kn = {model.kn:.4g} N/m, kt = {model.kt:.4g} N/m, restitution {model.restitution:g}, dt = "
          f"{model.dt:.4g} s ({model.record_every} steps a record); {len(args.seeds)} beds x {len(args.speeds)} speeds",
          flush=True)
    dem = engine_folder(args.preparation, args.ranks, stiffness=args.stiffness, kt=args.kt,
                        restitution=args.restitution)
    failures = run_crosscheck(base, model, beds, args.speeds, args.engines, args.out, dem, args.jobs, args.ranks,
                              args.preparation)
    write_tables(args.out, base)
    for line in failures:
        print(f"error: {line}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
