"""bed2d benchmarks on the default configuration. Timings are compared as ratios measured in one run.

    python benchmarks/bench.py                 # drop overhead, frame recording, GIF
    python benchmarks/bench.py --reproduce     # also `bed2d reproduce` end to end, fresh and cached beds

Writes benchmarks/results/bench.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bed2d.animation import render_gif
from bed2d.cache import get_bed
from bed2d.drop import drop, impact_setup
from bed2d.spec import Config
from bed2d.world import add_grains, add_projectile, make_space
from bed2d.writers import record_frames

RESULTS = Path(__file__).parent / "results"


def bare_steps(bed, cfg, steps: int) -> float:
    """Seconds for ``steps`` bare space.step calls on the same space drop() builds."""
    space = make_space(cfg.bed, cfg.solver)
    add_grains(space, cfg.bed, bed.radius, bed.position, bed.angle, bed.velocity, bed.angular_velocity)
    x0, _, bottom, speed = impact_setup(bed, cfg)
    add_projectile(space, cfg.bed, cfg.projectile, (x0, bottom + cfg.projectile.diameter / 2), (0.0, -speed))
    start = time.perf_counter()
    for _ in range(steps):
        space.step(cfg.solver.dt)
    return time.perf_counter() - start


def drop_overhead(bed, cfg) -> dict:
    run = drop(bed, cfg)
    bare = bare_steps(bed, cfg, run.steps)
    run2 = drop(bed, cfg)  # again, to see the noise between identical runs
    return {"steps": run.steps, "drop_s": run.wall_time, "drop_again_s": run2.wall_time, "bare_s": bare,
            "ms_per_step": 1e3 * run.wall_time / run.steps,
            "overhead_over_bare": min(run.wall_time, run2.wall_time) / bare - 1}


def frames_cost(bed, cfg) -> dict:
    plain = drop(bed, cfg)
    start = time.perf_counter()
    run, frames = record_frames(bed, cfg, interval=0.002)
    with_frames = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "x.gif"
        start = time.perf_counter()
        info = render_gif(frames, path, run.summary.stop_time, run.summary.final_depth)
        render = time.perf_counter() - start
        size = path.stat().st_size
    return {"drop_s": plain.wall_time, "drop_with_frames_s": with_frames,
            "frame_recording_overhead": with_frames / plain.wall_time - 1, "gif_render_s": render,
            "gif_frames": info["frames"], "gif_duration_s": info["duration_s"], "gif_MB": size / 1e6}


def reproduce_time(fresh: bool) -> dict:
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ)
        if fresh:
            env["BED2D_CACHE_DIR"] = str(Path(d) / "cache")
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "bed2d", "reproduce", "--out", str(Path(d) / "out"), "--quiet"],
                       check=True, env=env, stdout=subprocess.DEVNULL)
        return {"reproduce_s": time.perf_counter() - start, "fresh_beds": fresh}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reproduce", action="store_true", help="also time `bed2d reproduce` (about 3 minutes)")
    args = ap.parse_args()
    cfg = Config().replace(drop={"height": 0.2})
    bed, source = get_bed(cfg.bed, cfg.solver)
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
           "config": "default, h = 0.2 m", "grains": bed.n_grains, "bed_settle_wall_s": bed.settle_wall_time,
           "drop": drop_overhead(bed, cfg), "frames": frames_cost(bed, cfg)}
    if args.reproduce:
        out["reproduce_fresh"] = reproduce_time(fresh=True)
        out["reproduce_cached"] = reproduce_time(fresh=False)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
