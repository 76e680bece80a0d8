"""Reaching a packing fraction: the pour friction that gives a target area fraction under the impact point.

``bed.packing_fraction = phi`` asks for a bed whose area fraction under the impact point (the window of
:data:`bed2d.sim.bed.IMPACT_WINDOW`) is phi within :data:`PACKING_TOLERANCE`. The pour friction sets it
(lower packs denser): :func:`resolve_packing` searches it for each bed realization, by regula falsi
between the ends of :data:`POUR_FRICTION_RANGE`, each try a bed settled and cached like any other, and
writes the answer into the configuration (``bed.pour_friction``), so that the configuration says how its
bed was made. The answers are kept beside the bed cache (``packing-<key>.json``, with every try), so a
second call settles nothing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from ..progress import Progress
from ..record import atomic_write
from ..spec import Config, ConfigError
from .bed import packing_under
from .cache import cache_key, default_cache_dir, get_bed
from .source import source_digest

PACKING_TOLERANCE = 0.002
"""How close to bed.packing_fraction the bed's area fraction under the impact point must come."""
POUR_FRICTION_RANGE = (0.0, 2.0)
"""The pour frictions searched: the densest and the loosest pour."""
MAX_TRIES = 8
"""Beds settled at most in the search between the two ends (the fraction is not smooth in the pour
friction: each try is another pour, so it carries the realization's noise)."""


def resolve_packing(cfg: Config, cache_dir: Path | None = None, progress: Progress | None = None) -> Config:
    """cfg with bed.pour_friction chosen so that its bed reaches bed.packing_fraction under the impact
    point; cfg itself when it sets no target or already says its pour friction. An unreachable target
    is a ConfigError naming the range its bed realization reaches."""
    spec = cfg.bed
    if spec.packing_fraction == "none" or spec.pour_friction != "same":
        return cfg
    x0, diameter = spec.width / 2 + cfg.projectile.x_offset, cfg.projectile.diameter
    path = Path(cache_dir or default_cache_dir()) / f"packing-{search_key(cfg, x0, diameter)}.json"
    if path.exists():
        return cfg.replace(bed={"pour_friction": json.loads(path.read_text())["pour_friction"]})
    target, tries = spec.packing_fraction, []

    def miss(mu: float) -> float:
        bed, _ = get_bed(dataclasses.replace(spec, pour_friction=mu), cfg.solver, cache_dir, progress=progress)
        tries.append((mu, packing_under(bed, x0, diameter)["packing_fraction"]))
        return tries[-1][1] - target

    (lo, hi), f_lo, f_hi = POUR_FRICTION_RANGE, miss(POUR_FRICTION_RANGE[0]), miss(POUR_FRICTION_RANGE[1])
    if f_lo < -PACKING_TOLERANCE or f_hi > PACKING_TOLERANCE:
        raise ConfigError(f"bed.packing_fraction = {target!r}: bed seed {spec.seed} reaches {tries[1][1]:.4f} to "
                          f"{tries[0][1]:.4f} under the impact point (bed.pour_friction {hi:g} to {lo:g})")
    side = 0
    while min(abs(f - target) for _, f in tries) > PACKING_TOLERANCE and len(tries) < MAX_TRIES + 2:
        mu = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else (lo + hi) / 2
        f = miss(mu)
        if f > 0:   # denser than the target: the answer lies at higher friction (Illinois step on the stale end)
            lo, f_lo, f_hi = mu, f, f_hi / 2 if side == 1 else f_hi
            side = 1
        else:
            hi, f_hi, f_lo = mu, f, f_lo / 2 if side == -1 else f_lo
            side = -1
    mu, reached = min(tries, key=lambda t: abs(t[1] - target))
    if abs(reached - target) > PACKING_TOLERANCE:
        raise ConfigError(f"bed.packing_fraction = {target!r}: not reached within {PACKING_TOLERANCE} on bed seed "
                          f"{spec.seed} in {len(tries)} pours (closest {reached:.4f} at bed.pour_friction {mu:.4g})")
    with atomic_write(path) as fh:
        fh.write(json.dumps({"packing_fraction": target, "pour_friction": mu, "reached": reached,
                             "tolerance": PACKING_TOLERANCE, "tries": tries}, indent=2) + "\n")
    return cfg.replace(bed={"pour_friction": mu})


def search_key(cfg: Config, x0: float, diameter: float) -> str:
    """What a search's answer depends on: the bed (its cache key), the window's place and size, this module."""
    ident = {"bed": cache_key(cfg.bed, cfg.solver), "x0": x0, "diameter": diameter,
             "search": source_digest(("sim/packing.py",))}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:24]
