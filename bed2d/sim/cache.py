"""On-disk cache of settled beds, keyed by the full bed and solver spec, the pymunk and numpy versions
and a digest of the simulator's own source (:mod:`bed2d.sim.source`).

An entry is one ``.npz`` file written atomically. An entry that cannot be read,
whose stored key does not match, or whose arrays are malformed, is rebuilt with
a warning: never trusted, never a crash.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import warnings
from dataclasses import asdict, replace
from importlib import metadata
from pathlib import Path

import numpy as np

from .bed import Bed, build_bed, settling_fields, with_stats
from .source import bed_source, engine_versions
from ..progress import Progress
from ..record import atomic_write
from ..spec import BedSpec, SolverSpec

CACHE_FORMAT = 1
"""Bumped whenever the way a bed is built or stored changes, so old entries are not reused."""

ARRAYS = ("radius", "position", "angle", "velocity", "angular_velocity")


def default_cache_dir() -> Path:
    """$BED2D_CACHE_DIR, else $XDG_CACHE_HOME/bed2d, else ~/.cache/bed2d."""
    if os.environ.get("BED2D_CACHE_DIR"):
        return Path(os.environ["BED2D_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "bed2d"


def cache_key(spec: BedSpec, solver: SolverSpec) -> str:
    """Hash of everything that shapes a settled bed (of the solver: :func:`bed2d.sim.bed.settling_fields`):
    the specs, pymunk's version, numpy's (its generators draw the grains), the simulator's source and the
    settling engine's module and bindings."""
    engine = solver.settle_engine
    ident = {"bed": asdict(spec), "solver": settling_fields(solver), "pymunk": metadata.version("pymunk"),
             "numpy": metadata.version("numpy"), "source": bed_source(engine), "format": CACHE_FORMAT,
             **engine_versions(engine)}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()


def cache_path(spec: BedSpec, solver: SolverSpec, cache_dir: Path | None = None) -> Path:
    return Path(cache_dir or default_cache_dir()) / f"bed-{cache_key(spec, solver)[:24]}.npz"


class CacheEntryInvalid(Exception):
    pass


def load_bed(path: Path, spec: BedSpec, solver: SolverSpec) -> Bed:
    """Read a cached bed; raises CacheEntryInvalid if it is not exactly what spec and solver make."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: np.array(data[name], dtype=float) for name in ARRAYS}
    except Exception as exc:  # any unreadable file is treated the same way: rebuilt
        raise CacheEntryInvalid(f"unreadable ({type(exc).__name__}: {exc})") from None
    if meta.get("key") != cache_key(spec, solver):
        raise CacheEntryInvalid("stale (built from another spec, solver, pymunk or numpy version, or simulator source)")
    n = len(arrays["radius"])
    shapes = {"radius": (n,), "position": (n, 2), "angle": (n,), "velocity": (n, 2), "angular_velocity": (n,)}
    for name, shape in shapes.items():
        if arrays[name].shape != shape or not np.isfinite(arrays[name]).all():
            raise CacheEntryInvalid(f"malformed array {name}")
    if n == 0 or (arrays["radius"] <= 0).any():
        raise CacheEntryInvalid("no grains or non-positive radii")
    bed = Bed(spec=spec, solver=solver, settle_time=float(meta["settle_time"]),
              settle_wall_time=float(meta["settle_wall_time"]), settled=bool(meta["settled"]), **arrays)
    return with_stats(bed)


def save_bed(bed: Bed, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"key": cache_key(bed.spec, bed.solver), "settle_time": bed.settle_time,
            "settle_wall_time": bed.settle_wall_time, "settled": bed.settled,
            "spec": asdict(bed.spec), "solver": asdict(bed.solver)}
    with atomic_write(path, "wb") as fh:
        np.savez(fh, meta=json.dumps(meta), **{name: getattr(bed, name) for name in ARRAYS})


def cached_bed(spec: BedSpec, solver: SolverSpec, cache_dir: Path | None = None) -> Bed | None:
    """The cached bed for spec and solver, or None if there is none; a bad entry warns and gives None.

    Every path that reads the cache goes through here, so a corrupt entry is never rebuilt silently.
    """
    path = cache_path(spec, solver, cache_dir)
    if not path.exists():
        return None
    start = time.perf_counter()
    try:
        bed = load_bed(path, spec, solver)
    except CacheEntryInvalid as exc:
        warnings.warn(f"bed cache entry {path} is {exc}; rebuilding it", stacklevel=2)
        return None
    bed.stats["load_wall_time"] = time.perf_counter() - start
    return bed


def get_bed(spec: BedSpec, solver: SolverSpec, cache_dir: Path | None = None, use_cache: bool = True,
            progress: Progress | None = None) -> tuple[Bed, str]:
    """The settled bed for spec and solver, and where it came from ("cache" or "built").

    Building stores the bed in the cache; a bad cache entry is rebuilt with a warning.
    """
    path = cache_path(spec, solver, cache_dir)
    if use_cache:
        bed = cached_bed(spec, solver, cache_dir)
        if bed is not None:
            return bed, "cache"
    bed = build_bed(spec, solver, progress)
    if use_cache:
        try:
            save_bed(bed, path)
        except OSError as exc:
            warnings.warn(f"could not write bed cache {path}: {exc}", stacklevel=2)
    return bed, "built"


def share_beds(configs, settled_with: SolverSpec, into: Path, cache_dir: Path | None = None) -> None:
    """Put into the cache folder ``into`` the beds that ``settled_with`` settles, under each config's solver.

    Drops of ``configs`` run with ``cache_dir=into`` then start from the very same
    grains as drops with ``settled_with``: what differs is the drop phase alone
    (its time step or iterations), not the bed realization. The entries claim a
    solver that did not settle them, so ``into`` must be a folder of its own,
    never the default cache.
    """
    into = Path(into)
    if into.resolve() == Path(cache_dir or default_cache_dir()).resolve():
        raise ValueError(f"into = {str(into)!r}: must not be the bed cache itself")
    for cfg in configs:
        target = cache_path(cfg.bed, cfg.solver, into)
        if not target.exists():
            bed, _ = get_bed(cfg.bed, settled_with, cache_dir)
            save_bed(replace(bed, solver=cfg.solver), target)
