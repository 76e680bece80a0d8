"""Sweeps: many drops (heights x seeds x impact points x any other field), run anywhere, stored so nothing is lost.

Layout of an output folder::

    DIR/runs/<run key>/trajectory.csv, run.json   one folder per finished drop, renamed into place whole
    DIR/failed/<run key>.txt                      a drop that raised: its reason and traceback
    DIR/runs.csv                                  one row per drop of the sweep, rewritten atomically

Only this process writes to DIR; workers return what they computed. The run key
is a hash of a drop's full configuration: a changed spec gets a new key and never
overwrites an old result, and running the same sweep again computes only what is
missing (drops that raised are tried again).

>>> spec = SweepSpec.from_dict({"seeds": [1, 2], "speeds": 3, "axes": {"bed.friction": [0.3, 0.5]}})
>>> len(spec.configs(Config()))
12
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import shutil
import traceback
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .executors import BackendError, InlineExecutor, default_workers, open_backend
from ..progress import Progress
from ..record import RUN_FILE, STORE_RUNS, STORE_TABLE, Run, atomic_write
from ..sim.source import drop_versions
from ..spec import G, TOP_SPEED, Config, ConfigError
from ..spec_fields import did_you_mean
from ..spec_toml import read_toml, with_overrides

RUNS_DIR = STORE_RUNS
FAILED_DIR = "failed"
RUNS_TABLE = STORE_TABLE
RESULT_FIELDS = ("status", "impact_speed", "final_depth", "stop_time", "accel_jump", "peak_decel", "wall_time")
OWN_AXES = {"bed.seed": "seeds", "drop.height": "heights", "projectile.x_offset": "x_offsets"}


def run_key(cfg: Config) -> str:
    """Stable hash of a drop's full configuration (with 'auto' settings resolved) and of
    :func:`bed2d.sim.source.drop_versions`, what run.json records.

    A store written by another version, or by an edited simulator, is therefore not reused: its drops
    get other keys and are computed again (and the old ones left where they are, unlisted).
    """
    ident = {"config": cfg.to_dict(), "drop_iterations": cfg.drop_iterations, "versions": drop_versions(cfg.solver)}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


def height_for_speed(speed: float, gravity: float) -> float:
    """The free-fall height [m] that gives an impact speed ``speed`` [m/s]: v^2 / (2 g)."""
    return float(speed ** 2 / (2 * gravity))


def heights_for_speeds(diameter: float, max_speed_over_vc: float, n: int, gravity: float = G) -> list[float]:
    """n free-fall heights [m] with impact speeds evenly spaced from 0 to max_speed_over_vc * sqrt(g D_b)."""
    vmax = max_speed_over_vc * math.sqrt(gravity * diameter)
    return [height_for_speed(v, gravity) for v in np.linspace(0.0, vmax, n)]


def drop_configs(base: Config, heights, seeds, x_offsets=(None,)) -> list[Config]:
    """One configuration per (seed, impact point, height)."""
    out = []
    for s, x, h in itertools.product(seeds, x_offsets, heights):
        c = base.replace(bed={"seed": int(s)}, drop={"height": float(h)})
        out.append(c if x is None else c.replace(projectile={"x_offset": float(x)}))
    return out


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep varies. The ``[sweep]`` table of a configuration file.

    seeds: bed realizations. speeds, max_speed: that many impact speeds evenly
    from 0 to max_speed sqrt(g D_b) (of each projectile); or heights [m], given
    explicitly, instead. x_offsets: impact points [m] from the centre line.
    axes: any other configuration field, "section.field" = [values]; the sweep
    is the product of all of them.
    """

    seeds: tuple[int, ...] = (1, 2)
    speeds: int = 8
    max_speed: float = TOP_SPEED
    heights: tuple[float, ...] = ()
    x_offsets: tuple[float, ...] = ()
    axes: dict[str, tuple] = field(default_factory=dict)

    def __post_init__(self):
        if not self.seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in self.seeds):
            raise ConfigError(f"sweep.seeds = {list(self.seeds)!r}: must be a non-empty list of integers >= 0")
        if not (isinstance(self.speeds, int) and not isinstance(self.speeds, bool) and self.speeds >= 1):
            raise ConfigError(f"sweep.speeds = {self.speeds!r}: must be an integer >= 1")
        if not (_is_number(self.max_speed) and 0 < self.max_speed <= 12):
            raise ConfigError(f"sweep.max_speed = {self.max_speed!r}: must be in (0, 12] (units of sqrt(g D_b))")
        if not all(_is_number(h) and h >= 0 for h in self.heights):
            raise ConfigError(f"sweep.heights = {list(self.heights)!r}: must be finite numbers >= 0 [m]")
        if not all(_is_number(x) for x in self.x_offsets):
            raise ConfigError(f"sweep.x_offsets = {list(self.x_offsets)!r}: must be finite numbers [m]")
        known = {f"{s}.{f.name}" for s, cls in _sections().items() for f in fields(cls)}
        for name, values in self.axes.items():
            if name in OWN_AXES:
                raise ConfigError(f"sweep.axes.{name}: use sweep.{OWN_AXES[name]} for this field")
            if name not in known:
                raise ConfigError(f"sweep.axes.{name}: unknown field{did_you_mean(name, sorted(known))}")
            if not isinstance(values, (list, tuple)) or not values:
                raise ConfigError(f"sweep.axes.{name} = {values!r}: must be a non-empty list of values")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SweepSpec":
        if not isinstance(data, dict):
            raise ConfigError("sweep: must be a table of fields")
        known = [f.name for f in fields(cls)]
        for key in data:
            if key not in known:
                raise ConfigError(f"sweep.{key}: unknown field{did_you_mean(key, known)}")
        kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k != "axes"}
        axes = data.get("axes", {})
        if not isinstance(axes, dict):
            raise ConfigError("sweep.axes: must be a table of \"section.field\" = [values]")
        return cls(**kwargs, axes={k: tuple(v) if isinstance(v, list) else v for k, v in _flatten(axes).items()})

    def configs(self, base: Config) -> list[Config]:
        """Every drop of the sweep, axes outermost, heights innermost. Bad axis values raise ConfigError."""
        out = []
        names = list(self.axes)
        for values in itertools.product(*self.axes.values()):
            cfg = base
            for name, value in zip(names, values):
                section, key = name.split(".")
                try:
                    cfg = cfg.replace(**{section: {key: value}})
                except ConfigError as exc:
                    raise ConfigError(f"sweep.axes: {exc}") from None
                except TypeError:
                    raise ConfigError(f"sweep.axes.{name} = {value!r}: wrong type") from None
            heights = self.heights or heights_for_speeds(cfg.projectile.diameter, self.max_speed, self.speeds,
                                                              cfg.bed.gravity)
            if cfg.drop.drive == "constant_speed":  # a driven run falls from no height: drop.drive_speed is its axis
                heights = [cfg.drop.height]
            out += drop_configs(cfg, heights, self.seeds, self.x_offsets or (None,))
        return out

    def varied(self) -> list[str]:
        """The configuration fields that differ between drops: the columns of runs.csv."""
        return [*self.axes, "bed.seed", "projectile.x_offset", "drop.height"]


def load_sweep(path: str | Path | None, overrides: list[str] | None = None) -> tuple[Config, SweepSpec]:
    """The base configuration and the ``[sweep]`` table of a TOML file (defaults where absent)."""
    data = read_toml(path) if path is not None else {}
    spec = SweepSpec.from_dict(data.pop("sweep", {}))
    return with_overrides(Config.from_dict(data), overrides or []), spec


def run_sweep(base: Config, spec: SweepSpec, out: str | Path, **kwargs) -> SweepResult:
    """Every drop of ``spec`` on ``base`` (see :func:`run_drops` for the keyword arguments)."""
    return run_drops(spec.configs(base), out, varied=spec.varied(), **kwargs)


def group_key(cfg: Config, spec: SweepSpec) -> tuple:
    """The values of the sweep's own axes: drops with the same key form one force-law analysis."""
    return tuple(_get(cfg, name) for name in spec.axes)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _sections() -> dict:
    return {f.name: f.default_factory for f in fields(Config)}


def _flatten(axes: dict, prefix: str = "") -> dict:
    """Accept both ``"bed.friction" = [...]`` and ``[sweep.axes.bed] friction = [...]``."""
    out = {}
    for k, v in axes.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


CHECK_SET = SweepSpec(seeds=(1, 2, 3, 4, 5, 6), speeds=8)
"""``bed2d check``'s drops: 6 realizations x 8 speeds, the smallest set that resolves trend (e),
the jump at stoppage, at about 2 standard errors on the default bed (docs/validation.md)."""


# --- running -------------------------------------------------------------------

@dataclass
class SweepResult:
    runs: list[Run]
    failed: list[tuple[str, str]]  # (run key, reason), for the drops of this sweep
    computed: int
    reused: int
    backend: str = ""


def run_drops(configs: list[Config], out: str | Path, workers: int | None = None, scheduler: str | None = None,
              cache_dir: Path | None = None, progress: Progress | None = None,
              varied: list[str] | None = None, use_cache: bool = True) -> SweepResult:
    """Run every configuration not already stored in ``out``; return all of them, stored and new.

    workers: local processes (default: all cores; 1 runs in this process).
    scheduler: address of a Dask scheduler; then the cluster's workers run the drops.
    varied: "section.field" names written as columns of runs.csv (default: seed, x_offset, height).
    use_cache: take settled beds from the bed cache and store new ones there.
    """
    out = Path(out)
    store = Store(out, configs, varied or ["bed.seed", "projectile.x_offset", "drop.height"])
    progress = progress or Progress(quiet=True)
    todo = {k: c for k, c in store.by_key.items() if not store.finished(k)}
    failed: list[tuple[str, str]] = []
    backend_name = "nothing to compute"
    if todo:
        local = min(workers or default_workers(), len(todo))  # no more processes than drops
        with open_backend(None if scheduler else local, scheduler) as backend:
            backend_name = backend.name
            todo = resolve_targets(todo, backend, cache_dir, progress)
            beds = prepare_beds(list(todo.values()), backend, cache_dir, progress, use_cache)
            progress.start(f"drops ({backend.name})", total=len(todo), unit="drop")
            tasks = {key: (simulate, cfg, beds[_bed_id(cfg)]) for key, cfg in todo.items()}
            try:
                for key, fut in completed(backend.executor, tasks):
                    status = store.put(key, _result(fut))
                    if not (status == "ok" or status == "time_limit"):
                        failed.append((key, status))
                        progress.message(f"drop {key}: {status}")
                    progress.update(1)
            except BrokenProcessPool:
                raise BackendError("a worker process died (out of memory?); finished drops are stored in "
                                   f"{out}, run the same sweep again to do the rest") from None
            finally:
                store.write_table()  # sweep order again
                progress.close()
    failed += [(k, store.rows[k]["status"]) for k in store.by_key
               if k not in todo and store.rows.get(k, {}).get("status", "").startswith("failed")]
    runs = [Run.load(store.run_dir(k)) for k in store.by_key if store.finished(k)]
    return SweepResult(runs=runs, failed=failed, computed=len(todo), reused=len(store.by_key) - len(todo),
                       backend=backend_name)


def completed(executor, tasks: dict):
    """(key, future) for each task ``key: (fn, *args)``, in the order they finish.

    An in-process executor runs a task when it is submitted, so its tasks are submitted one at a
    time: each result is stored before the next task starts, as with a pool.
    """
    if isinstance(executor, InlineExecutor):
        for key, (fn, *args) in tasks.items():
            yield key, executor.submit(fn, *args)
        return
    futures = {executor.submit(fn, *args): key for key, (fn, *args) in tasks.items()}
    for fut in as_completed(futures):
        yield futures[fut], fut


def _result(fut) -> Run | str:
    """A task's run, or why it has none: a task lost with its worker (Dask gave up) is a failed drop too."""
    try:
        return fut.result()
    except BrokenProcessPool:
        raise
    except Exception as exc:
        return f"failed: {type(exc).__name__}: {exc}"


def simulate(cfg: Config, bed) -> Run | str:
    """One drop, in a worker: the run, or the reason it raised (a failed drop is data, not a crash)."""
    from ..sim.drop import drop
    try:
        return drop(bed, cfg)
    except Exception as exc:
        return f"failed: {type(exc).__name__}: {exc}\n{traceback.format_exc()}"


def _bed_id(cfg: Config) -> str:
    from ..sim.cache import cache_key
    return cache_key(cfg.bed, cfg.solver)


def resolve_targets(todo: dict, backend, cache_dir, progress: Progress) -> dict:
    """The configurations with each packing target resolved (bed2d.sim.packing), one search per bed and
    impact point, run by the workers; the run keys stay those of the targets."""
    from ..sim.packing import resolve_packing, search_key
    pending = {c for c in todo.values() if c.bed.packing_fraction != "none" and c.bed.pour_friction == "same"}
    if not pending:
        return todo
    window = {c: search_key(c, c.bed.width / 2 + c.projectile.x_offset, c.projectile.diameter) for c in pending}
    searches = {window[c]: c for c in pending}
    progress.start(f"reaching bed.packing_fraction on {len(searches)} bed(s)", total=len(searches), unit="bed")
    found = {}
    for sk, fut in completed(backend.executor, {sk: (resolve_packing, c, cache_dir) for sk, c in searches.items()}):
        resolved = fut.result().bed
        found[sk] = {"pour_friction": resolved.pour_friction, "pour_drag": resolved.pour_drag}
        progress.update(1)
    progress.close()
    return {k: c.replace(bed=found[window[c]]) if c in pending else c for k, c in todo.items()}


def prepare_beds(configs: list[Config], backend, cache_dir, progress: Progress, use_cache: bool = True) -> dict:
    """Each distinct bed once: from the cache, or settled by the workers (and then cached here).

    Returns {bed id: what a drop task receives}, i.e. the bed shared to the workers.
    """
    from ..sim.bed import build_bed
    from ..sim.cache import cache_path, cached_bed, save_bed
    needed = {_bed_id(c): c for c in configs}
    beds, missing = {}, {}
    for bid, c in needed.items():
        beds[bid] = cached_bed(c.bed, c.solver, cache_dir) if use_cache else None  # warns on a bad entry
        if beds[bid] is None:
            missing[bid] = c
    if missing:
        progress.start(f"settling {len(missing)} bed(s)", total=len(missing), unit="bed")
        for bid, fut in completed(backend.executor, {b: (build_bed, c.bed, c.solver) for b, c in missing.items()}):
            bed = fut.result()
            beds[bid] = bed
            try:
                if use_cache:
                    save_bed(bed, cache_path(bed.spec, bed.solver, cache_dir))
            except OSError as exc:
                progress.message(f"could not write the bed cache: {exc}")
            progress.update(1)
        progress.close()
    return {bid: backend.share(bed) for bid, bed in beds.items()}


class Store:
    """The output folder of a sweep. Every write is a rename of a complete file or folder."""

    def __init__(self, out: Path, configs: list[Config], varied: list[str]):
        self.out = out
        (out / RUNS_DIR).mkdir(parents=True, exist_ok=True)
        self.varied = varied
        self.by_key = {run_key(c): c for c in configs}  # in sweep order; duplicates run once
        self._remove_leftovers()
        self.rows = {}
        for key in self.by_key:
            if self.finished(key):
                self.rows[key] = _result_row(json.loads((self.run_dir(key) / RUN_FILE).read_text()))
            elif (out / FAILED_DIR / f"{key}.txt").exists():
                self.rows[key] = {"status": (out / FAILED_DIR / f"{key}.txt").read_text().splitlines()[0]}
        self.write_table()

    def run_dir(self, key: str) -> Path:
        return self.out / RUNS_DIR / key

    def finished(self, key: str) -> bool:
        return (self.run_dir(key) / RUN_FILE).exists()

    def _remove_leftovers(self) -> None:
        """Temporary files and folders of a sweep that was killed: never read, removed."""
        for path in self.out.glob(f"{RUNS_DIR}/.*.partial"):
            shutil.rmtree(path, ignore_errors=True)
        for path in [*self.out.glob(".*.tmp"), *self.out.glob(f"{FAILED_DIR}/.*.tmp")]:
            path.unlink(missing_ok=True)

    def put(self, key: str, result: Run | str) -> str:
        """Store one finished drop (a run, or the reason it raised); returns its status."""
        error = self.out / FAILED_DIR / f"{key}.txt"
        if isinstance(result, str):
            error.parent.mkdir(exist_ok=True)
            with atomic_write(error) as fh:
                fh.write(result)
            self.rows[key] = {"status": result.splitlines()[0]}
        else:
            tmp = self.out / RUNS_DIR / f".{key}.partial"
            result.save(tmp)
            if self.run_dir(key).exists():  # a folder without run.json: never complete, replace it
                shutil.rmtree(self.run_dir(key))
            tmp.rename(self.run_dir(key))  # the run appears complete or not at all
            error.unlink(missing_ok=True)
            self.rows[key] = _result_row(result.to_json())
        if key in self.tabled:
            self.write_table()  # a drop tried again: its old row goes (rare, so the whole table)
        else:
            self._append_row(key)
        return self.rows[key]["status"]

    def _row_text(self, keys) -> str:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=["key", *self.varied, *RESULT_FIELDS])
        for key in keys:
            cfg = self.by_key[key]
            writer.writerow({"key": key, **{name: _get(cfg, name) for name in self.varied},
                             **{f: self.rows[key].get(f) for f in RESULT_FIELDS}})
        return buf.getvalue()

    def write_table(self) -> None:
        """runs.csv, rewritten whole and atomically: the varied fields and the results of every drop stored
        so far (SI units), in sweep order. Done when the store opens and when a sweep ends; in between
        each finished drop appends its row (one write, so a sweep of N drops costs O(N), not O(N^2))."""
        header = ",".join(["key", *self.varied, *RESULT_FIELDS]) + "\r\n"  # csv's own line ending
        keys = [k for k in self.by_key if k in self.rows]
        with atomic_write(self.out / RUNS_TABLE, newline="") as fh:
            fh.write(header + self._row_text(keys))
        self.tabled = set(keys)

    def _append_row(self, key: str) -> None:
        with open(self.out / RUNS_TABLE, "a", newline="") as fh:
            fh.write(self._row_text([key]))
        self.tabled.add(key)


def _get(cfg: Config, name: str):
    section, key = name.split(".")
    return getattr(getattr(cfg, section), key)


def _result_row(meta: dict) -> dict:
    return {f: meta.get(f) for f in RESULT_FIELDS}
