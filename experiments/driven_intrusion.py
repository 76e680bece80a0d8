"""A disk driven down at three constant speeds into one bed: the force it feels against depth.

    python experiments/driven_intrusion.py [--speeds 0.1 0.5 1.5] [--depth 2] [--out DIR] [--quick]

At constant speed the contact force is the bed's force itself (no m a to subtract): the slow branch is
the depth-dependent friction F_qs(z), the faster ones add the speed-dependent drag. Each run goes to
its own folder (trajectory.csv with the force columns, run.json); intrusion.png shows F(z) averaged over
depth bins of a quarter D_b, in units of the disk's weight m g. One bed is one realization: the map with
errors over beds is bed2d.analysis.intrusion's (force_map over several seeds).
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import bed2d  # noqa: E402
from bed2d.analysis.intrusion import force_map, intrusion_records  # noqa: E402
from bed2d.spec import quick_config  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=float, nargs=3, default=[0.1, 0.5, 1.5], help="drive speeds [m/s]")
    ap.add_argument("--depth", type=float, default=2.0, help="depth to drive to [D_b]")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/driven_intrusion"))
    ap.add_argument("--quick", action="store_true", help="a small bed that settles in seconds")
    args = ap.parse_args(argv)
    if min(args.speeds) <= 0 or args.depth <= 0:
        ap.error("--speeds and --depth must be > 0")

    base = quick_config() if args.quick else bed2d.Config()
    bed, source = bed2d.get_bed(base.bed, base.solver)  # settled once, then from the bed cache
    d_b = base.projectile.diameter
    runs = []
    for speed in args.speeds:
        cfg = base.replace(drop={"drive": "constant_speed", "drive_speed": speed, "drive_depth": args.depth * d_b})
        run = bed2d.drop(bed, cfg)
        run.save(args.out / f"v{speed:g}")
        runs.append(run)
        print(f"v = {speed:g} m/s: {run.status}, {run.steps} steps, {run.wall_time:.1f} s wall")

    fmap = force_map(intrusion_records(runs), bin_width=d_b / 4)
    weight = runs[0].trajectory.mass * base.bed.gravity
    print(f"bed ({source}): {bed.n_grains} grains; force / (m g) in bins of D_b/4:")
    print("| z/D_b | " + " | ".join(f"v = {v:g} m/s" for v in fmap.speeds) + " |")
    for j, z in enumerate(fmap.depth):
        print(f"| {z / d_b:.3f} | " + " | ".join(f"{f / weight:.2f}" for f in fmap.force[:, j]) + " |")

    fig, ax = plt.subplots(figsize=(6, 4))
    for i, v in enumerate(fmap.speeds):
        ax.plot(fmap.depth / d_b, fmap.force[i] / weight, "o-", label=f"v = {v:g} m/s")
    ax.set_xlabel("depth of the disk's bottom / D$_b$")
    ax.set_ylabel("contact force / m g")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "intrusion.png", dpi=110)
    print(f"wrote {args.out / 'intrusion.png'} and the runs in {args.out}")


if __name__ == "__main__":
    main()
