"""Reaching a packing fraction: the pour friction that gives a target area fraction under the impact point.

``bed.packing_fraction = phi`` asks for a bed whose area fraction under the impact point (the window of
:data:`bed2d.sim.bed.IMPACT_WINDOW`) is phi within ``bed.packing_tolerance``. The pour friction sets it
below the drop's friction f (lower packs denser), and a slow deposition at f (``bed.pour_drag``) packs
looser: :func:`resolve_packing` searches one looseness s for each bed realization (s in [0, f]: the pour
friction s; s in [f, f + 1]: pour friction f and a drag of (s - f) x the largest, :data:`MAX_DRAG`), by
regula falsi between s = 0 and f + 1, each try a bed settled and cached like any other, and writes the
answer into the configuration (``bed.pour_friction``, ``bed.pour_drag``), so that the configuration
says how its bed was made. The answers are kept beside the bed cache (``packing-<key>.json``, with every try), so a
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

DENSEST_POUR_FRICTION = 0.0
"""The pour friction of the densest pour searched. The loosest is the drop's: a pour above it is settled
again at it (:attr:`bed2d.spec.BedSpec.settled_again`) and gains no looseness that lasts."""
MAX_DRAG = 90.0
"""The slow deposition's largest drag [1/s] (grains sink at 11 cm/s; at most what bed.pour_drag allows)."""
MAX_TRIES = 16
"""Beds settled at most in the search between the two ends. The fraction is not smooth in the pour
friction: each try is another pour and carries the realization's noise, about as large as a 0.002
tolerance, so once the bracket is that narrow each try is a draw that hits it about half the time
(8 tries missed 0.803 on one default bed of four, by 0.0026)."""


def resolve_packing(cfg: Config, cache_dir: Path | None = None, progress: Progress | None = None) -> Config:
    """cfg with bed.pour_friction and bed.pour_drag chosen so that its bed reaches bed.packing_fraction
    under the impact point; cfg itself when it sets no target or already says its pour friction. An
    unreachable target is a ConfigError naming the range its bed realization reaches."""
    spec = cfg.bed
    if spec.packing_fraction == "none" or spec.pour_friction != "same":
        return cfg
    x0, diameter = spec.width / 2 + cfg.projectile.x_offset, cfg.projectile.diameter
    path = Path(cache_dir or default_cache_dir()) / f"packing-{search_key(cfg, x0, diameter)}.json"
    if path.exists():
        kept = json.loads(path.read_text())
        return cfg.replace(bed={k: kept[k] for k in ("pour_friction", "pour_drag")})
    target, tol, tries = spec.packing_fraction, spec.packing_tolerance, []
    top = min(spec.friction, 2.0)   # 2: bed.pour_friction's largest
    most_drag = min(MAX_DRAG, spec.gravity / (10 * spec.settle_speed))

    def preparation(s: float) -> dict:
        """The pour of looseness s: its friction, then its drag."""
        return {"pour_friction": min(s, top), "pour_drag": max(0.0, s - top) * most_drag}

    def miss(s: float) -> float:
        bed, _ = get_bed(dataclasses.replace(spec, **preparation(s)), cfg.solver, cache_dir, progress=progress)
        tries.append((s, packing_under(bed, x0, diameter)["packing_fraction"]))
        return tries[-1][1] - target

    lo, hi = DENSEST_POUR_FRICTION, top + 1.0
    f_lo, f_hi = miss(lo), miss(hi)
    if f_lo < -tol or f_hi > tol:
        raise ConfigError(f"bed.packing_fraction = {target!r}: bed seed {spec.seed} reaches {tries[1][1]:.4f} to "
                          f"{tries[0][1]:.4f} under the impact point (bed.pour_friction {lo:g}, to {top:g} with "
                          f"bed.pour_drag {most_drag:.3g})")
    side = 0
    while min(abs(f - target) for _, f in tries) > tol and len(tries) < MAX_TRIES + 2:
        mu = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else (lo + hi) / 2
        f = miss(mu)
        if f > 0:   # denser than the target: the answer lies at higher friction (Illinois step on the stale end)
            lo, f_lo, f_hi = mu, f, f_hi / 2 if side == 1 else f_hi
            side = 1
        else:
            hi, f_hi, f_lo = mu, f, f_lo / 2 if side == -1 else f_lo
            side = -1
    s, reached = min(tries, key=lambda t: abs(t[1] - target))
    if abs(reached - target) > tol:
        raise ConfigError(f"bed.packing_fraction = {target!r}: not reached within {tol:g} on bed seed "
                          f"{spec.seed} in {len(tries)} pours (closest {reached:.4f} at {preparation(s)})")
    with atomic_write(path) as fh:
        fh.write(json.dumps({"packing_fraction": target, **preparation(s), "looseness": s, "reached": reached,
                             "tolerance": tol, "tries": tries}, indent=2) + "\n")
    return cfg.replace(bed=preparation(s))


def search_key(cfg: Config, x0: float, diameter: float) -> str:
    """What a search's answer depends on: the bed (its cache key), the window's place and size, this module."""
    ident = {"bed": cache_key(cfg.bed, cfg.solver), "x0": x0, "diameter": diameter,
             "search": source_digest(("sim/packing.py",))}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:24]
