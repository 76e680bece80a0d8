"""Katsuragi & Durian (2007) in 2D, with a larger ensemble than `bed2d reproduce`'s default.

    python experiments/katsuragi_durian_2007.py [--out experiments/output/kd2007] [--seeds 1 2 3 4] [--heights 14] [--quick]

Same pipeline as the main job (beds, drops, analysis, Figs. 1-3, forcelaw.json,
summary.md, impact.gif), over more bed realizations and heights so that the
intervals on d1 and k/m shrink. Finished drops are kept: running it again only
adds what is missing. About 2.5 minutes per 10 drops on 2 cores in the default
16 D_b box (`bed2d reproduce`: 16 drops in about 4 minutes).
"""

import argparse
from pathlib import Path

from bed2d.analysis import AnalysisOptions
from bed2d.execution.pipelines import reproduce
from bed2d.execution.sweep import SweepSpec
from bed2d.progress import Progress
from bed2d.spec import quick_config
from bed2d.spec_toml import load_config


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/kd2007"))
    ap.add_argument("--config", help="TOML configuration (default: the embedded one)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--heights", type=int, default=14)
    ap.add_argument("--max-speed", type=float, default=7.0, help="in units of sqrt(g D_b)")
    ap.add_argument("--workers", type=int, help="worker processes (default: the cores; --quick: 1)")
    ap.add_argument("--quick", action="store_true", help="a small bed, 2 seeds x 5 heights, no GIF: seconds")
    args = ap.parse_args(argv)
    args.workers = args.workers or (1 if args.quick else None)  # quick drops cost less than a pool's start
    if args.quick:
        cfg, spec = quick_config(), SweepSpec(seeds=(1, 2), speeds=5, max_speed=args.max_speed)
        options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75))
    else:
        cfg = load_config(args.config)
        spec = SweepSpec(seeds=tuple(args.seeds), speeds=args.heights, max_speed=args.max_speed)
        options = AnalysisOptions(n_bootstrap=500)
    _, _, paths = reproduce(cfg, args.out, spec, workers=args.workers, progress=Progress(quiet=args.quick),
                            options=options, gif=not args.quick)
    print((args.out / "summary.md").read_text())
    for name, path in paths.items():
        print(f"{name:<14} {path}")


if __name__ == "__main__":
    main()
