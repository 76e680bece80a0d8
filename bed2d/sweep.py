"""A set of drops: the product of heights and bed seeds, run in a process pool, stored so nothing is lost.

Layout of an output folder::

    DIR/runs/<run key>/trajectory.csv, run.json   one folder per drop, each file written atomically
    DIR/runs.csv                                   one row per drop, rewritten after every finished drop

The run key is a hash of the drop's full configuration: a changed spec gets a new
key and never overwrites an old result, and running the same sweep again only
computes what is missing.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from .progress import Progress
from .record import RUN_FILE, Run, atomic_write
from .spec import G, Config

RUNS_DIR = "runs"
RUNS_TABLE = "runs.csv"
TABLE_FIELDS = ("key", "height", "seed", "x_offset", "status", "impact_speed", "final_depth", "stop_time",
                "accel_jump", "peak_decel", "wall_time")


def run_key(cfg: Config) -> str:
    """Stable hash of a drop's full configuration."""
    return hashlib.sha256(json.dumps(cfg.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def heights_for_speeds(diameter: float, max_speed_over_vc: float, n: int) -> list[float]:
    """n free-fall heights [m] with impact speeds evenly spaced from 0 to max_speed_over_vc * sqrt(g D_b)."""
    vmax = max_speed_over_vc * math.sqrt(G * diameter)
    return [float(v**2 / (2 * G)) for v in np.linspace(0.0, vmax, n)]


def drop_configs(base: Config, heights, seeds) -> list[Config]:
    """One configuration per (seed, height)."""
    return [base.replace(bed={"seed": int(s)}, drop={"height": float(h)}) for s in seeds for h in heights]


@dataclass
class SweepResult:
    runs: list[Run]
    failed: list[tuple[str, str]]  # (run key, reason)
    computed: int
    reused: int


def run_drops(configs: list[Config], out: str | Path, workers: int | None = None,
              cache_dir: Path | None = None, progress: Progress | None = None) -> SweepResult:
    """Run every configuration not already stored in ``out``; return all runs, stored and new."""
    out = Path(out)
    (out / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    progress = progress or Progress(quiet=True)
    keys = [run_key(c) for c in configs]
    todo = [(k, c) for k, c in zip(keys, configs) if not (out / RUNS_DIR / k / RUN_FILE).exists()]
    workers = max(1, min(workers or os.cpu_count() or 1, max(1, len(todo))))
    failed: list[tuple[str, str]] = []
    if todo:
        prepare_beds([c for _, c in todo], workers, cache_dir, progress)
        progress.start(f"drops ({workers} worker{'s' if workers > 1 else ''})", total=len(todo), unit="drop")
        if workers == 1:
            for key, cfg in todo:
                _record(_run_one(key, cfg, out, cache_dir), failed, progress)
                write_table(out, configs, keys)
        else:
            with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
                futures = [pool.submit(_run_one, key, cfg, out, cache_dir) for key, cfg in todo]
                for fut in as_completed(futures):
                    _record(fut.result(), failed, progress)
                    write_table(out, configs, keys)
        progress.close()
    runs = [Run.load(out / RUNS_DIR / k) for k in keys if (out / RUNS_DIR / k / RUN_FILE).exists()]
    write_table(out, configs, keys)
    return SweepResult(runs=runs, failed=failed, computed=len(todo), reused=len(configs) - len(todo))


def _record(result: tuple[str, str], failed: list, progress: Progress) -> None:
    key, status = result
    if status != "ok" and status != "time_limit":
        failed.append((key, status))
        progress.message(f"drop {key}: {status}")
    progress.update(1)


def prepare_beds(configs: list[Config], workers: int, cache_dir, progress: Progress) -> None:
    """Settle each distinct bed once (in parallel), so that drops only load it from the cache."""
    from .cache import cache_path
    beds = {}
    for c in configs:
        beds.setdefault(cache_path(c.bed, c.solver, cache_dir), c)
    missing = [c for p, c in beds.items() if not p.exists()]
    if not missing:
        return
    progress.start(f"settling {len(missing)} bed(s)", total=len(missing), unit="bed")
    if workers == 1 or len(missing) == 1:
        for c in missing:
            _settle(c, cache_dir)
            progress.update(1)
    else:
        with ProcessPoolExecutor(min(workers, len(missing)), mp_context=get_context("spawn")) as pool:
            for fut in as_completed([pool.submit(_settle, c, cache_dir) for c in missing]):
                fut.result()
                progress.update(1)
    progress.close()


def _settle(cfg: Config, cache_dir) -> None:
    from .cache import get_bed
    get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir)


def _run_one(key: str, cfg: Config, out: Path, cache_dir) -> tuple[str, str]:
    """Run one drop in a worker and store it; an exception becomes a failed run with its reason."""
    from .cache import get_bed
    from .drop import drop
    try:
        bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir)
        run = drop(bed, cfg)
    except Exception as exc:  # a failed drop is data: record it and go on
        reason = f"failed: {type(exc).__name__}: {exc}"
        directory = out / RUNS_DIR / f".failed-{key}"
        directory.mkdir(parents=True, exist_ok=True)
        with atomic_write(directory / "error.txt") as fh:
            fh.write(reason + "\n" + traceback.format_exc())
        return key, reason
    tmp = out / RUNS_DIR / f".{key}.partial"
    run.save(tmp)
    final = out / RUNS_DIR / key
    if final.exists():  # an earlier, interrupted attempt: replace it whole
        import shutil
        shutil.rmtree(final)
    os.replace(tmp, final)  # a run folder appears complete or not at all
    return key, run.status


def write_table(out: Path, configs: list[Config], keys: list[str]) -> None:
    """runs.csv: one row per stored drop (SI units), written atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_FIELDS)
    writer.writeheader()
    for key, cfg in zip(keys, configs):
        path = out / RUNS_DIR / key / RUN_FILE
        if not path.exists():
            continue
        meta = json.loads(path.read_text())
        writer.writerow({"key": key, "height": cfg.drop.height, "seed": cfg.bed.seed,
                         "x_offset": cfg.projectile.x_offset, "status": meta["status"],
                         **{f: meta.get(f) for f in TABLE_FIELDS[5:]}})
    with atomic_write(out / RUNS_TABLE) as fh:
        fh.write(buf.getvalue())
