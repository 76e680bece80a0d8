"""Memory of bed2d against the grain count: peak RSS of settling and of a drop, and RSS over a long sweep.

Run through ``python benchmarks/bench.py --memory``. Each measurement runs in a fresh process that
imports what a sweep worker imports (the simulator, not matplotlib), so a peak is what one worker holds.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bed2d.sim.cache import cache_path, get_bed, save_bed
from bed2d.sim.drop import drop
from bed2d.spec import Config

GRAIN_COUNTS = (1_000, 4_000, 16_000, 64_000)
"""Grain counts of the memory benchmark, besides the default bed's: boxes of the default's fill depth,
as wide as these counts need."""


def _peak_rss_mb() -> float:
    """Peak resident set size of this process so far [MB]: VmHWM, the high-water mark of its own memory.
    (ru_maxrss would do elsewhere, but Linux carries the parent's peak into it across fork and exec.)"""
    try:
        with open("/proc/self/status") as fh:
            return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:")) / 1024  # kB
    except (OSError, StopIteration):
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _rss_mb() -> float:
    """Resident set size of this process now [MB]."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _memory_task(task: str, factor: float, cache: str, base: Config) -> dict:
    """In a fresh process: settle the bed ``factor`` times as wide as ``base``'s (and cache it), or drop
    on it (h = 0.2 m, to rest). Peak RSS before the task (the imports) and after it; wall time."""
    cfg = base.replace(drop={"height": 0.2})
    cfg = cfg.replace(bed={"width": round(cfg.bed.width * factor, 6)})
    before = _peak_rss_mb()
    start = time.perf_counter()
    if task == "settle":
        bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=Path(cache), use_cache=False)
        save_bed(bed, cache_path(bed.spec, bed.solver, Path(cache)))
        steps = round(bed.settle_time / cfg.solver.dt)
    else:
        bed, source = get_bed(cfg.bed, cfg.solver, cache_dir=Path(cache))
        assert source == "cache"
        steps = drop(bed, cfg).steps
    return {"task": task, "grains": bed.n_grains, "width_m": cfg.bed.width, "steps": steps,
            "wall_s": time.perf_counter() - start, "iterations": cfg.drop_iterations if task == "drop"
            else cfg.solver.settle_iterations, "imports_peak_rss_MB": before, "peak_rss_MB": _peak_rss_mb()}


class _RSSAfterEachDrop:
    """A quiet Progress that samples this process's RSS each time a drop is stored."""

    def __init__(self):
        self.rss: list[float] = []
        self.unit = None

    def start(self, label, total, unit="it"):
        self.unit = unit

    def update(self, n=1):
        if self.unit == "drop":
            self.rss.append(_rss_mb())

    def close(self):
        pass

    def message(self, text):
        pass


def _sweep_rss(n_drops: int, max_time: float, cache: str, base: Config) -> dict:
    """In a fresh process: ``n_drops`` drops (heights spread over 0.05-0.4 m, one cached bed) through
    run_drops with one worker (in process, as a worker runs them), RSS after each."""
    from bed2d.execution.sweep import SweepSpec, run_sweep
    cfg = base.replace(drop={"max_time": max_time})
    spec = SweepSpec(seeds=(cfg.bed.seed,), heights=tuple(np.linspace(0.05, 0.4, n_drops).round(6)))
    probe = _RSSAfterEachDrop()
    with tempfile.TemporaryDirectory() as d:
        run_sweep(cfg, spec, d, workers=1, progress=probe, cache_dir=Path(cache))
    rss = np.array(probe.rss)
    half = len(rss) // 2
    slope = float(np.polyfit(np.arange(half, len(rss)), rss[half:], 1)[0])
    return {"drops": len(rss), "max_time_s": max_time, "rss_after_first_MB": float(rss[0]),
            "rss_after_last_MB": float(rss[-1]), "rss_max_MB": float(rss.max()),
            "growth_per_drop_second_half_MB": slope, "peak_rss_MB": _peak_rss_mb()}


def _in_fresh_process(fn, *args):
    """fn(*args) in a new interpreter that imports this module alone (multiprocessing's spawn would
    import the calling script too, and with bench.py, matplotlib)."""
    with tempfile.TemporaryDirectory() as d:
        task, result = Path(d) / "task.pkl", Path(d) / "result.pkl"
        task.write_bytes(pickle.dumps((fn.__name__, args)))
        code = ("import pickle, sys; sys.path.insert(0, sys.argv[1]); import memory; "
                "name, args = pickle.loads(open(sys.argv[2], 'rb').read()); "
                "open(sys.argv[3], 'wb').write(pickle.dumps(getattr(memory, name)(*args)))")
        subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), str(task), str(result)], check=True)
        return pickle.loads(result.read_bytes())


def memory(base: Config | None = None, grains=GRAIN_COUNTS, sweep_drops: int = 100,
           sweep_max_time: float = 0.03) -> dict:
    """Peak RSS and wall time of settling and of a drop (each in a fresh process) on ``base``'s bed and on
    beds of about ``grains`` grains, and RSS over a sweep of ``sweep_drops`` drops in one worker.
    Beds are settled here, not taken from the user's cache."""
    from bed2d.sim.geometry import expected_grains
    base = base or Config()
    n0 = expected_grains(base.bed)
    factors = sorted({1.0, *(n / n0 for n in grains)})
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        for f in factors:
            settle = _in_fresh_process(_memory_task, "settle", f, cache, base)
            drop_row = _in_fresh_process(_memory_task, "drop", f, cache, base)
            rows.append({"grains": settle["grains"], "default_bed": f == 1.0, "settle": settle, "drop": drop_row})
            print(f"memory: {settle['grains']} grains: settling {settle['wall_s']:.0f} s, "
                  f"{settle['peak_rss_MB']:.0f} MB; drop {drop_row['wall_s']:.0f} s, {drop_row['peak_rss_MB']:.0f} MB",
                  file=sys.stderr, flush=True)
        sweep = _in_fresh_process(_sweep_rss, sweep_drops, sweep_max_time, cache, base)
    n = np.log([r["grains"] for r in rows])

    def exponent(task, value):
        y = np.array([value(r[task]) for r in rows])
        return float(np.polyfit(n, np.log(y), 1)[0]) if (y > 0).all() else float("nan")  # nan: too small to see

    return {"rows": rows, "sweep": sweep,
            "drop_ms_per_step_exponent": exponent("drop", lambda x: x["wall_s"] / x["steps"]),
            "settle_ms_per_step_exponent": exponent("settle", lambda x: x["wall_s"] / x["steps"]),
            "drop_rss_over_imports_exponent": exponent("drop", lambda x: x["peak_rss_MB"] - x["imports_peak_rss_MB"]),
            "note": "peak RSS of a fresh process (imports included: see imports_peak_rss_MB); exponents of "
                    "the cost and the memory above the imports against the grain count, at fixed iterations"}
