"""Digests of the simulator's own source, so that stored beds and drops are recomputed when it changes.

The bed cache and the sweep store key their entries by the configuration and the versions of what
computes them; an unreleased bed2d keeps one version number through every edit, so the keys also hold
a hash of the modules whose change can change a settled bed or a recorded drop. Each engine's module
counts only for the beds and drops it computes: an edit to Box2D's leaves pymunk's stores valid.
"""

from __future__ import annotations

import hashlib
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

from ..record.run import versions

if TYPE_CHECKING:
    from ..spec import SolverSpec

PACKAGE = Path(__file__).resolve().parent.parent
ENGINE_MODULES = {"pymunk": "sim/engines/pymunk_engine.py", "box2d": "sim/engines/box2d_engine.py"}
BED_MODULES = ("sim/world.py", "sim/geometry.py", "sim/bed.py", "sim/engine.py")
"""What a settled bed depends on beyond its spec and its engine's module: the world, the pour and the
settling. (bed2d/spec.py is not here: what it decides reaches a bed or a drop only through the spec's
values, which the keys hold.)"""
DROP_MODULES = BED_MODULES + ("sim/projectile.py", "shapes.py", "sim/drop.py", "record/trajectory.py")
"""What a recorded drop and its summary depend on beyond the modules of the engines that settled the bed and
run the drop: the bed's modules, the projectile and its shape, the drop loop, the summary."""


def source_digest(modules: tuple[str, ...], root: Path = PACKAGE) -> str:
    """sha256 of the named modules' bytes (paths relative to the package ``root``), in order."""
    h = hashlib.sha256()
    for name in modules:
        h.update(name.encode() + b"\0" + (root / name).read_bytes() + b"\0")
    return h.hexdigest()[:16]


def engine_modules(*engines: str) -> tuple[str, ...]:
    """The modules of these engines (one each, in a fixed order)."""
    return tuple(ENGINE_MODULES[e] for e in sorted(set(engines)))


@cache
def bed_source(engine: str = "pymunk") -> str:
    """Digest of :data:`BED_MODULES` and the module of the ``engine`` that settles the bed."""
    return source_digest(BED_MODULES + engine_modules(engine))


@cache
def drop_source(engine: str = "pymunk", bed_engine: str | None = None) -> str:
    """Digest of :data:`DROP_MODULES` and the modules of the drop's ``engine`` and of its ``bed_engine``
    (None: the same)."""
    return source_digest(DROP_MODULES + engine_modules(engine, bed_engine or engine))


def drop_versions(solver: SolverSpec | None = None) -> dict[str, str]:
    """What a drop under ``solver`` (None: a pymunk drop) is computed with, as run.json records it and the sweep
    store keys it: bed2d's, pymunk's, numpy's and Python's versions, the digest of the simulator's source
    (an edit to the drop loop is a new version) and the bindings of its engines (pyb2d3's for Box2D)."""
    engines = solver.engines if solver is not None else ("pymunk",)
    return {**versions(), "simulator_source": drop_source(*engines), **engine_versions(*engines)}


def engine_versions(*engines: str) -> dict[str, str]:
    """The versions of the bindings behind these engines beyond pymunk's, which every key holds: pyb2d3's
    where Box2D settles or drops."""
    if "box2d" not in engines:
        return {}
    try:
        return {"pyb2d3": metadata.version("pyb2d3")}
    except metadata.PackageNotFoundError:  # the engine says so in one line when it is asked to run
        return {"pyb2d3": "not installed"}
