"""One drop into a settled bed, and its trajectory plotted: z, v and a + g against time since contact.

    python experiments/one_drop.py [--height 0.2] [--out experiments/output/one_drop] [--quick]

Writes trajectory.csv and run.json (the run) and trajectory.png. --quick uses
bed2d.spec.quick_config (a 6 cm box, seconds).
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import bed2d  # noqa: E402
from bed2d.spec import G, quick_config  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--height", type=float, default=0.2, help="free-fall height [m]")
    ap.add_argument("--out", type=Path, default=Path("experiments/output/one_drop"))
    ap.add_argument("--quick", action="store_true", help="a small bed that settles in seconds")
    args = ap.parse_args(argv)

    cfg = (quick_config() if args.quick else bed2d.Config()).replace(drop={"height": args.height})
    bed, source = bed2d.get_bed(cfg.bed, cfg.solver)  # settled once, then from the bed cache
    run = bed2d.drop(bed, cfg)
    run.save(args.out)
    s, traj = run.summary, run.trajectory
    print(f"bed ({source}): {bed.n_grains} grains; drop from {args.height} m: {run.status}")
    print(f"impact speed {s.impact_speed:.3f} m/s, final depth {s.final_depth * 100:.2f} cm "
          f"({s.dimensionless()['final_depth/D_b']:.2f} D_b), stop time {s.stop_time * 1e3:.1f} ms")

    after = traj.t >= 0
    t_ms = traj.t[after] * 1e3
    fig, ax = plt.subplots(3, 1, figsize=(6, 8), sharex=True)
    ax[0].plot(t_ms, traj.z[after] * 100)
    ax[0].set_ylabel("z [cm]")
    ax[1].plot(t_ms, traj.v[after])
    ax[1].set_ylabel("v [m/s]")
    ax[2].plot(t_ms, traj.a[after] + G, lw=0.3, color="0.7", label="per step")
    ax[2].plot(t_ms, traj.a_smooth[after] + G, label="smoothed")
    ax[2].set_ylabel("a + g [m/s$^2$]")
    ax[2].set_xlabel("time since contact [ms]")
    ax[2].legend()
    for a in ax:
        a.axvline(s.stop_time * 1e3, ls=":", color="k", lw=0.8)
    fig.tight_layout()
    fig.savefig(args.out / "trajectory.png", dpi=110)
    print(f"wrote {args.out / 'trajectory.png'}, {args.out / 'trajectory.csv'} and {args.out / 'run.json'}")


if __name__ == "__main__":
    main()
