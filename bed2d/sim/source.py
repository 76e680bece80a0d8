"""Digests of the simulator's own source, so that stored beds and drops are recomputed when it changes.

The bed cache and the sweep store key their entries by the configuration and the versions of what
computes them; an unreleased bed2d keeps one version number through every edit, so the keys also hold
a hash of the modules whose change can change a settled bed or a recorded drop.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent
BED_MODULES = ("sim/world.py", "sim/geometry.py", "sim/bed.py", "sim/engine.py", "sim/engines/pymunk_engine.py",
               "sim/engines/box2d_engine.py")
"""What a settled bed depends on beyond its spec: the world, the pour and the settling. (bed2d/spec.py is
not here: what it decides reaches a bed or a drop only through the spec's values, which the keys hold.)"""
DROP_MODULES = BED_MODULES + ("sim/projectile.py", "shapes.py", "sim/drop.py", "record/trajectory.py")
"""What a recorded drop and its summary depend on: the bed's modules, the projectile and its shape, the drop
loop, the summary."""


def source_digest(modules: tuple[str, ...], root: Path = PACKAGE) -> str:
    """sha256 of the named modules' bytes (paths relative to the package ``root``), in order."""
    h = hashlib.sha256()
    for name in modules:
        h.update(name.encode() + b"\0" + (root / name).read_bytes() + b"\0")
    return h.hexdigest()[:16]


@cache
def bed_source() -> str:
    """Digest of :data:`BED_MODULES` of this installation."""
    return source_digest(BED_MODULES)


@cache
def drop_source() -> str:
    """Digest of :data:`DROP_MODULES` of this installation."""
    return source_digest(DROP_MODULES)
