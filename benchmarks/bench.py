"""bed2d benchmarks on the default configuration. Timings are compared as ratios measured in one run.

    python benchmarks/bench.py                 # drop overhead, frame recording, GIF
    python benchmarks/bench.py --reproduce     # also `bed2d reproduce` end to end, fresh and cached beds
    python benchmarks/bench.py --scaling       # step cost against grain count (about 1k, 4k, 16k), exponent;
                                               # cost per drop against the pile's depth in grain layers
    python benchmarks/bench.py --sweep         # drops per minute with 1 and 2 workers, Dask against the pool
    python benchmarks/bench.py --levers        # hash vs tree broadphase; freezing far grains: speed and physics
    python benchmarks/bench.py --wide          # freezing far grains in a box twice as wide: speed and physics
    python benchmarks/bench.py --solver        # 30 iterations, dt = 2e-4 s in the drop phase: speed and physics
    python benchmarks/bench.py --threads       # pymunk's threaded solver on 2 threads: speed and determinism
    python benchmarks/bench.py --memory        # peak RSS of settling and of a drop at about 1k, 4k, 16k, 64k grains;
                                               # RSS over a 100-drop sweep in one worker
    python benchmarks/bench.py --store         # the sweep store's cost per drop at 1k-10k drops (synthetic runs)
    python benchmarks/bench.py --engines       # Box2D against pymunk: a default drop on 1 and 2 threads (interleaved),
                                               # step cost at about 1k-64k grains, peak RSS of a default drop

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

import math
from dataclasses import replace

import numpy as np
import pymunk

from bed2d.output.animation import render_gif
from bed2d.sim.bed import Bed, with_stats
from bed2d.sim.cache import get_bed
from bed2d.sim.drop import drop, impact_setup
from bed2d.spec import Config
from bed2d.sim.projectile import add_projectile, sum_projectile_impulses
from bed2d.sim.world import add_grains, make_space
from bed2d.sim.drop import record_frames

RESULTS = Path(__file__).parent / "results"


def bare_steps(bed, cfg, steps: int) -> float:
    """Seconds to build the space drop() builds and make ``steps`` bare space.step calls on it
    (building included, as in drop()'s wall time)."""
    start = time.perf_counter()
    space = _build_space(bed, cfg)
    for _ in range(steps):
        space.step(cfg.solver.dt)
    return time.perf_counter() - start


def _build_space(bed, cfg):
    """The space drop() builds, projectile included."""
    space = make_space(cfg.bed, cfg.solver)
    add_grains(space, cfg.bed, bed.radius, bed.position, bed.angle, bed.velocity, bed.angular_velocity)
    x0, _, bottom, speed = impact_setup(bed, cfg)
    add_projectile(space, cfg.bed, cfg.projectile, (x0, bottom + cfg.projectile.diameter / 2), (0.0, -speed))
    return space


def loop_overhead(bed, cfg) -> dict:
    """Time drop() spends outside space.step (recording, stop and failure checks, building the
    trajectory), against the time inside it, counted within one drop (so machine noise cancels)."""
    inside, first = [0.0], []
    step = pymunk.Space.step

    def timed_step(space, dt):
        t = time.perf_counter()
        first or first.append(t)
        step(space, dt)
        inside[0] += time.perf_counter() - t

    pymunk.Space.step = timed_step
    try:
        run = drop(bed, cfg)
        end = time.perf_counter()
    finally:
        pymunk.Space.step = step
    return {"steps": run.steps, "in_step_s": inside[0], "outside_step_s": end - first[0] - inside[0],
            "overhead": (end - first[0] - inside[0]) / inside[0]}


def callback_overhead(bed, cfg, steps: int, builds_first: bool, block: int = 5) -> float:
    """Cost of drop()'s contact-force callback: twin spaces, one summing the projectile's impulses
    with drop()'s own callback, stepped in alternating blocks (their physics is the same);
    the median ratio of block times, less 1. The space built second runs about 3 % slower, so
    ``builds_first`` says which is built first and callers average both orders."""
    first, second = _build_space(bed, cfg), _build_space(bed, cfg)
    summed, plain = (first, second) if builds_first else (second, first)
    sum_projectile_impulses(summed)
    ratios = []
    for n in range(0, steps - block + 1, block):
        t = {}
        for space in (plain, summed) if n % (2 * block) else (summed, plain):
            start = time.thread_time()
            for _ in range(block):
                space.step(cfg.solver.dt)
            t[id(space)] = time.thread_time() - start
        ratios.append(t[id(summed)] / t[id(plain)])
    return float(np.median(ratios)) - 1


def drop_overhead(bed, cfg, repeats: int = 4) -> dict:
    """bed2d's overhead per step over bare space.step, in two parts each measured so that machine
    noise cancels: the loop outside the step (within one drop) and the force callback inside it
    (twin spaces, interleaved, CPU time of the thread). The whole drop against a bare run,
    interleaved, is kept as a coarse cross-check: on this shared machine it scatters by +-5 %,
    as much as the effect."""
    loop = [loop_overhead(bed, cfg) for _ in range(repeats)]
    steps = loop[0]["steps"]
    callback = [callback_overhead(bed, cfg, steps, builds_first=k % 2 == 0) for k in range(repeats)]
    drops, bares = [], []
    for _ in range(repeats):
        drops.append(drop(bed, cfg).wall_time)
        bares.append(bare_steps(bed, cfg, steps))
    outside = float(np.median([r["overhead"] for r in loop]))
    inside = float(np.mean(callback))
    return {"steps": steps, "loop": loop, "callback": callback,
            "outside_step_overhead": outside, "force_callback_overhead": inside,
            "overhead_over_bare": (1 + outside) * (1 + inside) - 1,
            "drop_s": drops, "bare_with_setup_s": bares,
            "whole_drop_over_bare_min": min(drops) / min(bares) - 1,
            "ms_per_step": 1e3 * min(drops) / steps}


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


def tiled_bed(bed: Bed, factor: float) -> Bed:
    """The settled bed repeated side by side (factor > 1) or cut (factor < 1): N grains ~ factor * N0."""
    w = bed.spec.width
    reps = max(1, math.ceil(factor))
    shift = np.repeat(np.arange(reps) * w, bed.n_grains)
    pos = np.tile(bed.position, (reps, 1)) + np.column_stack([shift, np.zeros_like(shift)])
    keep = pos[:, 0] + np.tile(bed.radius, reps) <= factor * w
    spec = replace(bed.spec, width=factor * w)
    return with_stats(Bed(spec=spec, solver=bed.solver, radius=np.tile(bed.radius, reps)[keep], position=pos[keep],
                          angle=np.tile(bed.angle, reps)[keep], velocity=np.tile(bed.velocity, (reps, 1))[keep],
                          angular_velocity=np.tile(bed.angular_velocity, reps)[keep],
                          settle_time=bed.settle_time, settle_wall_time=bed.settle_wall_time, settled=bed.settled))


FREEZE_REACH = 5.0
"""drop.freeze_beyond of the freezing lever [D_b]: the smallest tried whose final-depth change is under
2 % on both the default bed and one twice as wide (3 D_b gave -3.0 +- 1.2 % on the wide one)."""


def scaling(bed, cfg, factors=(0.42, 1.7, 6.8)) -> dict:
    """ms per step of the first 600 steps of a drop (h = 0.2 m) on beds of about 1k, 4k and 16k grains,
    without and with far grains frozen."""
    rows = []
    for f in (*factors[:1], 1.0, *factors[1:]):
        b = tiled_bed(bed, f) if f != 1.0 else bed
        c = cfg.replace(bed={"width": b.spec.width}, drop={"max_time": 600 * cfg.solver.dt})
        run = drop(b, c)
        bare = bare_steps(b, c, run.steps)
        frozen = drop(b, c.replace(drop={"freeze_beyond": FREEZE_REACH}))
        rows.append({"grains": b.n_grains, "steps": run.steps, "ms_per_step": 1e3 * run.wall_time / run.steps,
                     "bare_ms_per_step": 1e3 * bare / run.steps,
                     "frozen_ms_per_step": 1e3 * frozen.wall_time / frozen.steps})
    n = np.log([r["grains"] for r in rows])
    exponent = lambda key: float(np.polyfit(n, np.log([r[key] for r in rows]), 1)[0])
    return {"rows": rows, "exponent": exponent("ms_per_step"), "bare_exponent": exponent("bare_ms_per_step"),
            f"exponent_with_freeze_beyond_{FREEZE_REACH:g}": exponent("frozen_ms_per_step"),
            "note": "beds of other sizes are the settled default bed tiled side by side (or cut), same fill depth"}


DEPTH_FILLS = (0.036, 0.072, 0.108, 0.144)
"""Fill depths of the depth-scaling benchmark [m]: 18, 36, 54 and 72 grain layers of the default grains."""


def depth_scaling(cfg, fills=DEPTH_FILLS) -> dict:
    """Cost of a whole drop (h = 0.2 m, to rest, seed 1) against the pile's depth in grain layers, with
    the iterations the 'auto' rule gives each pile: the full cost law, grain count and iterations
    together. Exponents are fitted from the default's depth on, where the rule is linear."""
    from bed2d.spec import grain_layers
    rows = []
    for fill in fills:
        c = cfg.replace(bed={"fill_depth": fill})
        bed, _ = get_bed(c.bed, c.solver)
        run = drop(bed, c)
        rows.append({"fill_depth_m": fill, "layers": grain_layers(c.bed), "grains": bed.n_grains,
                     "iterations": run.iterations, "steps": run.steps, "drop_s": run.wall_time,
                     "ms_per_step": 1e3 * run.wall_time / run.steps,
                     "ms_per_step_per_iteration": 1e3 * run.wall_time / run.steps / run.iterations})
    deep = [r for r in rows if r["layers"] >= grain_layers(cfg.bed) - 1e-9]
    fit = lambda key: float(np.polyfit(np.log([r["layers"] for r in deep]), np.log([r[key] for r in deep]), 1)[0])
    return {"rows": rows, "drop_cost_exponent_in_layers": fit("drop_s"),
            "step_cost_exponent_in_layers": fit("ms_per_step"),
            "note": "default box width and grains; seed 1; the layers' exponent of the cost per drop holds the "
                    "grain count's (N ~ layers) and the iteration rule's (iterations ~ layers)"}


class _ThreadedSpaces:
    """Within this context every space bed2d builds is pymunk's threaded one with ``threads`` threads."""

    def __init__(self, threads: int):
        import bed2d.sim.world as world
        self.world, self.plain, self.threads = world, world.pymunk.Space, threads

    def __enter__(self):
        plain, threads = self.plain, self.threads

        class Threaded(plain):
            def __init__(self, threaded: bool = False):
                super().__init__(threaded=True)
                self.threads = threads

        self.world.pymunk.Space = Threaded

    def __exit__(self, *exc):
        self.world.pymunk.Space = self.plain


def threaded_solver(cfg, heights=(0.05, 0.2, 0.39), threads: int = 2) -> dict:
    """pymunk's threaded solver (Space(threaded=True), space.threads = 2) against the plain one on one
    bed, interleaved: speed-up per step, and whether two threaded drops from the same state agree."""
    bed, _ = get_bed(cfg.bed, cfg.solver)
    per_step, depth_change, repeat_differs = [], [], []
    for i, h in enumerate(heights):
        c = cfg.replace(drop={"height": h})
        runs = {}
        for arm in ("plain", "threaded") if i % 2 == 0 else ("threaded", "plain"):
            if arm == "plain":
                runs[arm] = drop(bed, c)
            else:
                with _ThreadedSpaces(threads):
                    runs[arm] = drop(bed, c)
        with _ThreadedSpaces(threads):
            again = drop(bed, c)
        a, b = runs["plain"], runs["threaded"]
        per_step.append((a.wall_time / a.steps) / (b.wall_time / b.steps))
        depth_change.append(b.summary.final_depth / a.summary.final_depth - 1)
        repeat_differs.append(again.summary.final_depth / b.summary.final_depth - 1)
    return {"threads": threads, "heights_m": list(heights), "speedup_per_step": float(np.median(per_step)),
            "speedup_per_step_range": [min(per_step), max(per_step)],
            "final_depth_change": depth_change, "threaded_repeat_final_depth_change": repeat_differs,
            "deterministic": all(x == 0 for x in repeat_differs)}


def _spin(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def machine_ceiling(n: int = 20_000_000) -> float:
    """Speed-up of 2 processes over 1 on pure Python work: what this machine allows at best."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context
    start = time.perf_counter()
    _spin(n), _spin(n)
    serial = time.perf_counter() - start
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        list(pool.map(_spin, [1, 1]))  # start the workers first
        start = time.perf_counter()
        list(pool.map(_spin, [n, n]))
        parallel = time.perf_counter() - start
    return serial / parallel


def sweep_throughput(cfg, heights=(0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4)) -> dict:
    """Drops per minute for the same 8 drops (cached bed) with 1 and 2 local workers and through Dask."""
    from bed2d.execution.sweep import SweepSpec, run_sweep
    spec = SweepSpec(seeds=(cfg.bed.seed,), heights=tuple(heights))
    out = {}

    def timed(name, **kwargs):
        with tempfile.TemporaryDirectory() as d:
            start = time.perf_counter()
            res = run_sweep(cfg, spec, d, **kwargs)
            sec = time.perf_counter() - start
        out[name] = {"seconds": sec, "drops": len(res.runs), "drops_per_minute": 60 * len(res.runs) / sec}

    out["machine_ceiling_2_over_1"] = machine_ceiling()
    timed("workers_1", workers=1)
    timed("workers_2", workers=2)
    try:
        from distributed import LocalCluster
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            timed("dask_2", scheduler=cluster.scheduler_address)
    except ImportError:
        out["dask_2"] = "dask not installed (pip install 'bed2d[dask]')"
    out["ratio_2_over_1"] = out["workers_2"]["drops_per_minute"] / out["workers_1"]["drops_per_minute"]
    if isinstance(out["dask_2"], dict):
        out["dask_overhead_over_pool"] = out["dask_2"]["seconds"] / out["workers_2"]["seconds"] - 1
    return out


def paired_drops(cfg, seeds=(1, 2), speeds=10, bed_from=None):
    """The default drop set (seeds x impact speeds) on 2 workers: wall time, steps, depths, d1, k/m.

    bed_from: take the beds settled with this configuration's solver (so that a
    drop-phase setting such as the broadphase is compared on the very same beds).
    """
    from bed2d.analysis import analyze
    from bed2d.sim.cache import share_beds
    from bed2d.execution.sweep import SweepSpec, run_sweep
    spec = SweepSpec(seeds=tuple(seeds), speeds=speeds)
    with tempfile.TemporaryDirectory() as d:
        cache = None
        if bed_from is not None:
            cache = Path(d) / "cache"
            share_beds(spec.configs(cfg), bed_from.solver, cache)
        runs = run_sweep(cfg, spec, Path(d) / "out", workers=2, cache_dir=cache).runs
    runs.sort(key=lambda r: (r.config.bed.seed, r.config.drop.height))
    j = analyze([r for r in runs if r.ok]).to_json()
    return {"wall_s": sum(r.wall_time for r in runs), "steps": sum(r.steps for r in runs),
            "depth": np.array([r.summary.final_depth for r in runs]),
            "t_stop": np.array([r.summary.stop_time for r in runs]),
            "d1/D_b": j["drag"]["d1/D_b"], "(k/m)/(g/D_b)": j["friction"]["(k/m)/(g/D_b)"],
            "ok": sum(r.ok for r in runs)}


def compare(ref: dict, m: dict) -> dict:
    """Speed-up and physics change of ``m`` against ``ref``, paired drop by drop."""
    moving = ref["depth"] > 0
    rel = m["depth"][moving] / ref["depth"][moving] - 1
    return {"ok": m["ok"],
            "speedup_per_step": (ref["wall_s"] / ref["steps"]) / (m["wall_s"] / m["steps"]),
            "speedup_per_drop": ref["wall_s"] / m["wall_s"],
            "final_depth_mean_change": float(rel.mean()),
            "final_depth_mean_change_sem": float(rel.std(ddof=1) / math.sqrt(len(rel))),
            "final_depth_rms_change": float(np.sqrt(np.mean(rel**2))),
            "t_stop_mean_change": float(np.nanmean(m["t_stop"] / ref["t_stop"] - 1)),
            "d1_change": m["d1/D_b"] / ref["d1/D_b"] - 1,
            "k_over_m_change": m["(k/m)/(g/D_b)"] / ref["(k/m)/(g/D_b)"] - 1}


def interleaved_speedup(cfg, lever, seed: int = 1, heights=(0.05, 0.2, 0.39)) -> dict:
    """Speed-up of ``lever`` over ``cfg``: drops on one bed (settled with cfg's solver) run in this
    process in alternating order, so that the shared machine's slow drifts cancel; medians and ranges
    over the pairs. (The sweeps of paired_drops run the arms minutes apart: their wall-time ratios
    scatter by tens of per cent.)"""
    cfg, lever = cfg.replace(bed={"seed": seed}), lever.replace(bed={"seed": seed})
    ref_bed, _ = get_bed(cfg.bed, cfg.solver)
    beds = {"ref": (cfg, ref_bed), "lever": (lever, replace(ref_bed, solver=lever.solver))}
    per_step, per_drop = [], []
    for i, h in enumerate(heights):
        runs = {}
        for arm in ("ref", "lever") if i % 2 == 0 else ("lever", "ref"):
            c, bed = beds[arm]
            runs[arm] = drop(bed, c.replace(drop={"height": h}))
        a, b = runs["ref"], runs["lever"]
        per_drop.append(a.wall_time / b.wall_time)
        per_step.append((a.wall_time / a.steps) / (b.wall_time / b.steps))
    return {"heights_m": list(heights), "seed": seed,
            "per_step": float(np.median(per_step)), "per_step_range": [min(per_step), max(per_step)],
            "per_drop": float(np.median(per_drop)), "per_drop_range": [min(per_drop), max(per_drop)]}


def lever_effect(cfg, ref: dict, lever, same_beds: bool = False) -> dict:
    """Physics of ``lever`` against the reference drop set ``ref`` (paired), and its interleaved speed-up.

    same_beds: the lever changes the solver, so take the beds settled with cfg's.
    """
    physics = compare(ref, paired_drops(lever, bed_from=cfg if same_beds else None))
    return {**physics, "interleaved_speedup": interleaved_speedup(cfg, lever)}


def drop_phase_levers(cfg, reaches=(2.0, 3.0, FREEZE_REACH)) -> dict:
    """The default drop set with far grains frozen, and with pymunk's tree, against the default.

    Paired by (seed, height) on the same beds.
    """
    ref = paired_drops(cfg)
    out = {"reference": {k: v for k, v in ref.items() if k not in ("depth", "t_stop")}, "freeze": []}
    for reach in reaches:
        out["freeze"].append({"freeze_beyond_D_b": reach,
                              **lever_effect(cfg, ref, cfg.replace(drop={"freeze_beyond": reach}))})
    out["tree"] = lever_effect(cfg, ref, cfg.replace(solver={"broadphase": "tree"}), same_beds=True)
    return out


def solver_levers(cfg) -> dict:
    """Fewer iterations and a longer time step, for the drop phase only (the same settled beds), paired."""
    ref = paired_drops(cfg)
    out = {"reference": {k: v for k, v in ref.items() if k not in ("depth", "t_stop")}}
    for name, change in (("iterations_30", {"iterations": 30}), ("dt_2e-4", {"dt": 2e-4})):
        out[name] = lever_effect(cfg, ref, cfg.replace(solver=change), same_beds=True)
    return out


def wide_freeze_lever(cfg, factor: float = 2.0, reaches=(3.0, FREEZE_REACH)) -> dict:
    """Freezing where it pays most: the default drop set in a box ``factor`` times as wide, paired."""
    wide = cfg.replace(bed={"width": cfg.bed.width * factor})
    ref = paired_drops(wide)
    return {"width_m": wide.bed.width,
            "reference": {k: v for k, v in ref.items() if k not in ("depth", "t_stop")},
            "freeze": [{"freeze_beyond_D_b": reach,
                        **lever_effect(wide, ref, wide.replace(drop={"freeze_beyond": reach}))}
                       for reach in reaches]}


ENGINE_FACTORS = (0.21, 0.84, 3.4, 13.4)
"""Widths of the engines' step-cost beds, in default boxes: about 1k, 4k, 16k and 64k grains."""


def engine_step_cost(bed, cfg, factors=ENGINE_FACTORS, steps: int = 300) -> dict:
    """ms per step of the first ``steps`` steps of a drop (h = 0.2 m) on the default bed tiled or cut to
    about 1k-64k grains, pymunk (its iteration rule) and Box2D on the same beds, with fitted N^x."""
    rows = []
    for f in factors:
        b = tiled_bed(bed, f)
        row = {"grains": b.n_grains}
        for engine in ("pymunk", "box2d"):
            c = cfg.replace(bed={"width": b.spec.width}, drop={"max_time": steps * cfg.solver.dt})
            if engine == "box2d":
                c = c.replace(solver={"engine": "box2d", "bed_engine": "pymunk"})
            run = drop(replace(b, spec=c.bed, solver=c.solver), c)
            row[f"{engine}_ms_per_step"] = 1e3 * run.wall_time / run.steps
        rows.append(row)
    n = np.log([r["grains"] for r in rows])
    fit = lambda key: float(np.polyfit(n, np.log([r[key] for r in rows]), 1)[0])
    return {"rows": rows, "pymunk_exponent": fit("pymunk_ms_per_step"), "box2d_exponent": fit("box2d_ms_per_step"),
            "note": f"{steps} steps of a drop from h = 0.2 m; beds: the settled default bed tiled side by side"}


def drop_peak_rss(engine: str) -> float:
    """Peak RSS [MB] of `bed2d drop --height 0.2` on the default bed (cached) on ``engine``, CLI imports included."""
    with tempfile.TemporaryDirectory() as d:
        proc = subprocess.run(["/usr/bin/time", "-f", "%M", sys.executable, "-m", "bed2d", "drop", "--height", "0.2",
                               "--set", f"solver.engine={engine}", "--set", "solver.bed_engine=pymunk",
                               "--out", d, "--quiet"], capture_output=True, text=True, check=True)
        return int(proc.stderr.strip().splitlines()[-1]) / 1024


def engines(bed, cfg) -> dict:
    """Box2D against pymunk on the default bed: the wall time of a drop (interleaved, 3 heights), Box2D's
    own pool of 2 threads against 1, the step cost against grains, peak RSS."""
    fast = cfg.replace(solver={"engine": "box2d", "bed_engine": "pymunk"})
    return {"box2d_over_pymunk": interleaved_speedup(cfg, fast),
            "box2d_2_threads_over_1": interleaved_speedup(fast, fast.replace(solver={"threads": 2})),
            "step_cost": engine_step_cost(bed, cfg),
            "peak_rss_mb": {e: drop_peak_rss(e) for e in ("pymunk", "box2d")},
            "box2d": {"substeps": fast.solver.substeps, "contact_hertz": fast.solver.contact_hertz_for()}}


STORE_SIZES = (1000, 2500, 10000)


def store_scaling(sizes=STORE_SIZES) -> dict:
    """The sweep store's own cost against the number of drops: opening a store of N configurations, storing
    N finished runs one by one (each a run folder renamed into place and its row in runs.csv) and
    listing them; synthetic 50-row runs, no simulation. Linear means the time per drop stays flat."""
    from bed2d.execution.sweep import Store, drop_configs
    from bed2d.record import Run, Trajectory, load_runs
    from bed2d.spec import quick_config
    t = np.linspace(0.0, 0.01, 50)
    rows = []
    for n in sizes:
        configs = drop_configs(quick_config(), np.linspace(0.0, 0.3, n), [1])
        with tempfile.TemporaryDirectory() as d:
            start = time.perf_counter()
            store = Store(Path(d), configs, ["drop.height"])
            opened = time.perf_counter()
            for key, c in store.by_key.items():
                traj = Trajectory(t=t, z=-t, v=-np.ones(50), a=np.zeros(50), f_contact=np.zeros(50),
                                  x=np.zeros(50), mass=1.0, diameter=c.projectile.diameter, height=c.drop.height,
                                  rest_speed=0.02, smoothing_time=0.004)
                store.put(key, Run(config=c, trajectory=traj))
            store.write_table()
            stored = time.perf_counter()
            assert len(load_runs(d)) == n
            listed = time.perf_counter()
        rows.append({"drops": n, "open_ms_per_drop": (opened - start) / n * 1e3,
                     "store_ms_per_drop": (stored - opened) / n * 1e3, "load_ms_per_drop": (listed - stored) / n * 1e3})
    total = [r["open_ms_per_drop"] + r["store_ms_per_drop"] + r["load_ms_per_drop"] for r in rows]
    slope = float(np.polyfit(np.log(sizes), np.log(np.array(total) * np.array(sizes)), 1)[0])
    return {"rows": rows, "total_time_exponent": slope,
            "largest_over_smallest_per_drop": total[-1] / total[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reproduce", action="store_true", help="also time `bed2d reproduce`, fresh and cached (about 8 minutes)")
    ap.add_argument("--scaling", action="store_true", help="step cost against grain count (about 2 minutes)")
    ap.add_argument("--sweep", action="store_true", help="sweep throughput, 1 and 2 workers and Dask (2 minutes)")
    ap.add_argument("--levers", action="store_true", help="hash vs tree, freezing far grains (about 9 minutes)")
    ap.add_argument("--solver", action="store_true", help="30 iterations and dt = 2e-4 s in the drop phase (about 10 minutes)")
    ap.add_argument("--wide", action="store_true", help="freezing far grains in a box twice as wide (about 7 minutes)")
    ap.add_argument("--threads", action="store_true", help="pymunk's threaded solver: speed-up, determinism (2 minutes)")
    ap.add_argument("--memory", action="store_true", help="peak RSS at 1k-64k grains, a 100-drop sweep (about 20 minutes)")
    ap.add_argument("--store", action="store_true", help="the sweep store's cost per drop at 1k-10k drops (about 2 minutes)")
    ap.add_argument("--engines", action="store_true", help="Box2D against pymunk: speed, threads, step cost, RSS (about 15 minutes)")
    ap.add_argument("--only", action="store_true", help="skip the default drop and frame benchmarks")
    args = ap.parse_args()
    physics = ("scaling", "sweep", "levers", "solver", "wide", "threads", "memory", "reproduce", "engines")
    if args.only and not any(getattr(args, k) for k in physics):  # the store alone needs no bed
        out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
               "store": store_scaling()}
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "bench-store.json").write_text(json.dumps(out, indent=2) + "\n")
        print(json.dumps(out, indent=2))
        return
    cfg = Config().replace(drop={"height": 0.2})
    bed, source = get_bed(cfg.bed, cfg.solver)
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
           "config": "default, h = 0.2 m", "grains": bed.n_grains, "bed_settle_wall_s": bed.settle_wall_time,
           "T_c_steps": math.sqrt(cfg.projectile.diameter / 9.81) / cfg.solver.dt}
    if not args.only:
        out["drop"] = drop_overhead(bed, cfg)
        out["drop"]["s_per_T_c"] = out["drop"]["ms_per_step"] * out["T_c_steps"] / 1e3
        out["frames"] = frames_cost(bed, cfg)
    if args.scaling:
        out["scaling"] = scaling(bed, cfg)
        out["depth_scaling"] = depth_scaling(cfg)
    if args.threads:
        out["threaded_solver"] = threaded_solver(cfg)
    if args.sweep:
        out["sweep"] = sweep_throughput(cfg)
    if args.levers:
        out["drop_phase_levers"] = drop_phase_levers(Config())
    if args.solver:
        out["solver_levers"] = solver_levers(Config())
    if args.wide:
        out["wide_freeze_lever"] = wide_freeze_lever(Config())
    if args.memory:
        from memory import memory  # its fresh processes import the simulator alone, as a sweep worker does
        out["memory"] = memory()
    if args.store:
        out["store"] = store_scaling()
    if args.engines:
        out["engines"] = engines(bed, cfg)
    if args.reproduce:
        out["reproduce_fresh"] = reproduce_time(fresh=True)
        out["reproduce_cached"] = reproduce_time(fresh=False)
    RESULTS.mkdir(exist_ok=True)
    name = "bench.json" if not args.only else "bench-" + "-".join(
        k for k in (*physics, "store") if getattr(args, k)) + ".json"
    (RESULTS / name).write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
