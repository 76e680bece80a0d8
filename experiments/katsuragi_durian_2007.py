"""Katsuragi & Durian (2007) in 2D, with a larger ensemble than `bed2d reproduce`'s default.

    python experiments/katsuragi_durian_2007.py [--out experiments/output/kd2007] [--seeds 1 2 3 4] [--heights 14]

Same pipeline as the main job (beds, drops, analysis, Figs. 1-3, forcelaw.json,
summary.md), over more bed realizations and heights so that the intervals on d1
and k/m shrink. Finished drops are kept: running it again only adds what is
missing. Takes about 1 minute per 10 drops on 2 cores at the default 60 iterations
(measured on `bed2d reproduce`: 20 drops in 94 s).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bed2d.analysis import AnalysisOptions
from bed2d.progress import Progress
from bed2d.output.report import reproduce
from bed2d.spec import load_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/kd2007"))
    ap.add_argument("--config", help="TOML configuration (default: the embedded one)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--heights", type=int, default=14)
    ap.add_argument("--max-speed", type=float, default=7.0, help="in units of sqrt(g D_b)")
    ap.add_argument("--workers", type=int)
    args = ap.parse_args()
    cfg = load_config(args.config)
    sweep, res, paths = reproduce(cfg, args.out, seeds=args.seeds, n_heights=args.heights,
                                  max_speed_over_vc=args.max_speed, workers=args.workers,
                                  progress=Progress(), options=AnalysisOptions(n_bootstrap=500))
    print((args.out / "summary.md").read_text())
    for name, path in paths.items():
        print(f"{name:<14} {path}")


if __name__ == "__main__":
    main()
