"""A sweep on a Dask cluster: here a LocalCluster of 2 worker processes; give --scheduler for a real one.

    python experiments/dask_sweep.py [--scheduler tcp://HOST:8786] [--out DIR] [--quick]

Needs the extra: pip install 'bed2d[dask]'. The beds are settled once and
scattered to every worker; each finished drop is stored in --out as it
arrives, so an interrupted sweep resumes where it stopped. The same sweep on
the command line: bed2d sweep --config FILE.toml --out DIR --scheduler ADDRESS.
"""

import argparse
import logging
from pathlib import Path

from bed2d import Config
from bed2d.execution.sweep import SweepSpec, run_sweep
from bed2d.progress import Progress
from bed2d.spec import quick_config


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheduler", help="address of a running Dask scheduler (default: start a LocalCluster)")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/dask_sweep"))
    ap.add_argument("--quick", action="store_true", help="a small bed and 4 drops: seconds")
    args = ap.parse_args(argv)

    base = quick_config() if args.quick else Config()
    spec = SweepSpec(seeds=(1, 2), speeds=2 if args.quick else 6, axes={"projectile.density": (3750.0, 7800.0)})
    if args.scheduler:
        address, cluster = args.scheduler, None
    else:
        from distributed import LocalCluster
        # A worker's failure reaches the sweep as its task's exception (a failed drop, counted below); its
        # logs are silenced, or a known shutdown race (dask/distributed#7192) prints a heartbeat traceback.
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.CRITICAL)
        address = cluster.scheduler_address
    try:
        sweep = run_sweep(base, spec, args.out, scheduler=address, progress=Progress(quiet=args.quick))
    finally:
        if cluster is not None:
            cluster.close()
    print(f"{len(sweep.runs)} drops on {sweep.backend}: {sweep.computed} computed, {sweep.reused} reused, "
          f"{len(sweep.failed)} failed")
    for run in sorted(sweep.runs, key=lambda r: (r.config.projectile.density, r.config.drop.height)):
        s = run.summary
        print(f"density {run.config.projectile.density:6.0f} kg/m^3, seed {run.config.bed.seed}, "
              f"v0 {s.impact_speed:.2f} m/s: d = {s.dimensionless()['final_depth/D_b']:.2f} D_b")
    print(f"runs.csv: {args.out / 'runs.csv'}")


if __name__ == "__main__":
    main()
