"""Three intruders into one bed at equal width and mass per width: a disk, a 30-degree nose and a plate.

    python experiments/three_shapes.py [--height 0.2] [--tilt 5] [--out experiments/output/three_shapes]
        [--quick]

Each is W = D_b wide with the disk's mass (projectile.mass = 'disk'), free to turn, the nose released
tilted by --tilt degrees. Writes each run (trajectory.csv with the angle, run.json) in its own folder
and three_shapes.png: depth, speed and turn against time since contact, side by side. --quick uses
bed2d.spec.quick_config (a 6 cm box, seconds).
"""

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import bed2d  # noqa: E402
from bed2d.spec import quick_config  # noqa: E402

SHAPES = {"disk": {}, "nose": {"shape": "nose", "half_angle": 30.0}, "plate": {"shape": "plate", "aspect": 0.25}}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--height", type=float, default=0.2, help="free-fall height [m]")
    ap.add_argument("--tilt", type=float, default=5.0, help="the nose's angle at release [deg]")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/three_shapes"))
    ap.add_argument("--quick", action="store_true", help="a small bed that settles in seconds")
    args = ap.parse_args(argv)

    base = (quick_config() if args.quick else bed2d.Config()).replace(drop={"height": args.height})
    bed, source = bed2d.get_bed(base.bed, base.solver)  # one bed for all three
    print(f"bed ({source}): {bed.n_grains} grains; drops from {args.height} m")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    w = base.projectile.diameter
    for k, (name, shape) in enumerate(SHAPES.items()):
        cfg = base.replace(projectile={**shape, **({"angle": args.tilt} if name == "nose" else {})})
        run = bed2d.drop(bed, cfg)
        run.save(args.out / name)
        s, traj = run.summary, run.trajectory
        after = traj.t >= 0
        t_ms = traj.t[after] * 1e3
        turn = np.degrees(traj.angle[after] - traj.angle[np.argmax(after)])
        axes[0].plot(t_ms, traj.z[after] / w, color=f"C{k}", label=name)
        axes[1].plot(t_ms, traj.v[after], color=f"C{k}")
        axes[2].plot(t_ms, turn, color=f"C{k}")
        print(f"{name:6s} {run.status}: final depth {s.final_depth / w:.2f} W, stop time {s.stop_time * 1e3:.1f} ms, "
              f"turned {math.degrees(s.rotation):+.1f} deg, drifted {s.drift / w:+.2f} W")
    for ax, label in zip(axes, ("z [W]", "v [m/s]", "turn since contact [deg]")):
        ax.set_xlabel("time since contact [ms]"), ax.set_ylabel(label)
    axes[0].legend()
    fig.suptitle(f"W = {w * 100:g} cm, equal mass per width, from h = {args.height} m", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out / "three_shapes.png", dpi=110)
    print(f"wrote {args.out / 'three_shapes.png'} and a run folder for each shape in {args.out}")


if __name__ == "__main__":
    main()
