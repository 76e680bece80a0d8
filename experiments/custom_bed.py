"""A custom bed: bidisperse grains in a box twice as wide, settled once, saved, and reused for drops.

    python experiments/custom_bed.py [--cache-dir DIR] [--heights 0.05 0.2] [--quick]

The bed is stored in the bed cache folder (--cache-dir, default
experiments/output/custom_bed/beds) under a key of its full spec: run the
script again and it loads the same grains in a fraction of a second instead of
settling them. Its configuration goes to custom_bed.toml, for the command line:
bed2d drop --config experiments/output/custom_bed/custom_bed.toml --height 0.1 --out DIR
"""

import argparse
from pathlib import Path

import bed2d
from bed2d.spec import quick_config


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/custom_bed"))
    ap.add_argument("--cache-dir", type=Path, help="where the settled bed is kept (default: OUT/beds)")
    ap.add_argument("--heights", type=float, nargs="+", default=[0.05, 0.2], help="drop heights [m]")
    ap.add_argument("--quick", action="store_true", help="a small box that settles in seconds")
    args = ap.parse_args(argv)

    base = quick_config() if args.quick else bed2d.Config()
    cfg = base.replace(bed={"size_distribution": "bidisperse", "size_ratio": 1.4, "large_fraction": 0.5,
                            "width": 2 * base.bed.width})
    cache = args.cache_dir or args.out / "beds"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "custom_bed.toml").write_text(cfg.to_toml())

    for attempt in ("first", "second"):
        bed, source = bed2d.get_bed(cfg.bed, cfg.solver, cache_dir=cache)
        print(f"{attempt} call: bed {source}, {bed.n_grains} grains, area fraction "
              f"{bed.stats['area_fraction']:.3f}, settled in {bed.stats['settle_wall_time']:.1f} s wall")
    small, large = sorted(set(bed.radius.round(12)))
    print(f"two sizes: {2 * small * 1e3:.2f} and {2 * large * 1e3:.2f} mm; the box {cfg.bed.width * 100:.1f} cm wide")

    for h in args.heights:
        run = bed2d.drop(bed, cfg.replace(drop={"height": h}))
        run.save(args.out / f"h{h:g}")
        s = run.summary
        print(f"h = {h:g} m: {run.status}, final depth {s.dimensionless()['final_depth/D_b']:.2f} D_b, "
              f"stop time {s.dimensionless()['stop_time/T_c']:.2f} T_c")
    print(f"wrote {args.out / 'custom_bed.toml'} and the runs h*/ in {args.out}; the bed is in {cache}")


if __name__ == "__main__":
    main()
