"""Building a bed: pour polydisperse disks into the box and let them settle (and tap it, if asked).

A :class:`Bed` is plain data (arrays of radii, positions and velocities, plus
its statistics), so it can be cached, sent to another process, and rebuilt into
either engine's world (:mod:`bed2d.sim.engine`).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .geometry import (CONTACT_GAP, POURED_AREA_FRACTION, RATTLER_CONTACTS, bulk_area_fraction, contact_numbers,
                       surface_profile, window_profile)
from ..progress import Progress
from ..spec import BOX2D_FIELDS, PYMUNK_FIELDS, BedSpec, ConfigError, SolverSpec
from .engine import Engine, make_engine

SETTLE_CHECK_EVERY = 100
"""Steps between checks of the fastest grain during settling."""


@dataclass(frozen=True)
class Bed:
    """A settled bed: grain arrays (SI units, in the order they enter the space) and statistics."""

    spec: BedSpec
    solver: SolverSpec
    radius: np.ndarray            # (n,) [m]
    position: np.ndarray          # (n, 2) [m], floor at y = 0, walls at x = 0 and x = width
    angle: np.ndarray             # (n,) [rad]
    velocity: np.ndarray          # (n, 2) [m/s]
    angular_velocity: np.ndarray  # (n,) [rad/s]
    settle_time: float            # simulated settling time [s]
    settle_wall_time: float       # wall-clock time of the settling [s]
    settled: bool                 # False if max_settle_time ran out first
    stats: dict = field(default_factory=dict)

    @property
    def n_grains(self) -> int:
        return len(self.radius)

    def surface_under(self, x0: float, radius: float) -> float:
        """Height [m] at which the bottom of a disk of ``radius`` falling straight down at x0 first touches a grain."""
        dx = self.position[:, 0] - x0
        reach = radius + self.radius
        near = np.abs(dx) < reach
        if not near.any():
            return 0.0
        centre = self.position[near, 1] + np.sqrt(reach[near] ** 2 - dx[near] ** 2)
        return float(centre.max() - radius)


def grain_diameters(spec: BedSpec, n: int, rng: np.random.Generator) -> np.ndarray:
    """n diameters [m] drawn from the spec's size distribution."""
    d = spec.grain_diameter
    if spec.size_distribution == "uniform":
        return d * (1 + rng.uniform(-spec.polydispersity, spec.polydispersity, n))
    # bidisperse: mean diameter by number equals grain_diameter
    f, ratio = spec.large_fraction, spec.size_ratio
    small = d / (f * ratio + (1 - f))
    large = rng.random(n) < f
    return np.where(large, small * ratio, small)


def pour_diameters(spec: BedSpec, rng: np.random.Generator) -> np.ndarray:
    """Diameters of enough grains to fill the box to fill_depth at the expected packing."""
    sample = grain_diameters(spec, 4096, np.random.default_rng(rng.integers(2**63)))
    mean_area = float(np.mean(math.pi * sample**2 / 4))
    n = int(round(POURED_AREA_FRACTION * spec.width * spec.fill_depth / mean_area))
    return grain_diameters(spec, n, rng)


def pour_positions(spec: BedSpec, diameters: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A loose grid above the floor, one grain per cell, with a little jitter to break symmetry."""
    cell = 1.05 * diameters.max()
    n_x = int(spec.width // cell)
    i = np.arange(len(diameters))
    x = cell * (i % n_x + 0.5) + (spec.width - n_x * cell) / 2
    y = cell * (i // n_x + 0.5)
    slack = (cell - diameters) / 2
    x = x + rng.uniform(-1, 1, len(i)) * slack
    return np.column_stack([x, y])


def settling_fields(solver: SolverSpec) -> dict:
    """The solver settings a settled bed depends on: the engine that settles it and that engine's
    settings, but not the drop phase's (``iterations``; the drop's engine), so drops with any iteration
    count, or on either engine, share one bed."""
    engine = solver.settle_engine
    # Box2D's threads change nothing (the same trajectory on 1 and 2, tests/test_engines.py)
    skip = {"iterations", "engine", "bed_engine", "threads",
            *(BOX2D_FIELDS if engine == "pymunk" else PYMUNK_FIELDS)}
    if engine == "pymunk":  # the fields as they always were, so that pymunk's beds keep their keys' meaning
        return {k: v for k, v in asdict(solver).items() if k not in skip}
    return {"settle_engine": engine, **{k: v for k, v in asdict(solver).items() if k not in skip}}


def poured_grains(spec: BedSpec) -> tuple[np.ndarray, np.ndarray, float]:
    """The pour of spec's seed before it settles: the grains' diameters [m], their places on the loose
    grid [m] (at rest), and the time [s] its top row takes to fall to the floor, before which no rest
    test is made. Every engine that pours a bed2d bed starts from these (the DEM cross-check does)."""
    rng = np.random.default_rng(spec.seed)
    diameters = pour_diameters(spec, rng)
    position = pour_positions(spec, diameters, rng)
    return diameters, position, math.sqrt(2 * position[:, 1].max() / spec.gravity)


def max_speed(state: dict[str, np.ndarray]) -> float:
    """The fastest grain's speed [m/s] in a read of the grains."""
    v = state["velocity"]
    return float(np.sqrt((v**2).sum(axis=1)).max()) if len(v) else 0.0


def build_bed(spec: BedSpec, solver: SolverSpec, progress: Progress | None = None) -> Bed:
    """Make a bed by spec.preparation on solver.settle_engine, every contact at spec.pour_friction: pour
    and settle (step until the fastest grain is slower than spec.settle_speed; under spec.pour_drag, if
    any, then again without it); for 'tap', then tap the box spec.taps times, settling again after each;
    made above the drop's friction (spec.settled_again), settle once more at spec.friction. Each settling
    gives up after spec.max_settle_time."""
    if spec.packing_fraction != "none" and spec.pour_friction == "same":
        raise ConfigError(f"bed.packing_fraction = {spec.packing_fraction!r}: the pour friction that reaches it is "
                          "not chosen yet (bed2d.sim.packing.resolve_packing chooses it)")
    start = time.perf_counter()
    diameters, position, fall_time = poured_grains(spec)
    engine = make_engine(solver.settle_engine, spec.preparation_spec, solver, diameters / 2, position,
                         settling=True)
    taps = spec.taps if spec.preparation == "tap" else 0
    n_max = int(math.ceil(spec.max_settle_time / solver.dt))
    progress = progress or Progress(None, quiet=True)
    progress.start(f"settling {len(diameters)} grains" + (f", {taps} taps" if taps else ""),
                   total=n_max * (1 + taps), unit="step")
    if spec.pour_drag > 0:  # a slow deposition: settle under the drag, then without it
        engine.set_drag(spec.pour_drag)
        steps, settled = settle(engine, spec, solver.dt, n_max, fall_time, progress)
        engine.set_drag(0.0)
        more, ok = settle(engine, spec, solver.dt, n_max, 0.0, progress)
        steps, settled = steps + more, settled and ok
    else:
        steps, settled = settle(engine, spec, solver.dt, n_max, fall_time, progress)
    for _ in range(taps):
        steps += tap(engine, spec, solver.dt)
        more, ok = settle(engine, spec, solver.dt, n_max, 0.0, progress)
        steps, settled = steps + more, settled and ok
    state = engine.read_grains()
    if spec.settled_again:  # the engines set friction per shape when a world is made: make it again
        engine = make_engine(solver.settle_engine, spec, solver, diameters / 2, state["position"], state["angle"],
                             state["velocity"], state["angular_velocity"], settling=True)
        more, ok = settle(engine, spec, solver.dt, n_max, 0.0, progress)
        steps, settled, state = steps + more, settled and ok, engine.read_grains()
    progress.close()
    bed = Bed(spec=spec, solver=solver, radius=diameters / 2, position=state["position"],
              angle=state["angle"], velocity=state["velocity"],
              angular_velocity=state["angular_velocity"], settle_time=steps * solver.dt,
              settle_wall_time=time.perf_counter() - start, settled=settled)
    return with_stats(bed)


def settle(engine: Engine, spec: BedSpec, dt: float, n_max: int, after: float, progress: Progress) -> tuple[int, bool]:
    """Step until the fastest grain is slower than spec.settle_speed, checked from ``after`` [s] on, at
    most n_max steps; returns (steps, whether it settled)."""
    steps = 0
    while steps < n_max:
        for _ in range(SETTLE_CHECK_EVERY):
            engine.step(dt)
        steps += SETTLE_CHECK_EVERY
        progress.update(SETTLE_CHECK_EVERY)
        if steps * dt > after and max_speed(engine.read_grains()) < spec.settle_speed:
            return steps, True
    return steps, False


def tap(engine: Engine, spec: BedSpec, dt: float) -> int:
    """One tap: the box moves through one cycle of a vertical sine of peak acceleration
    tap_amplitude * g at tap_frequency. In the box's frame that is gravity g (1 + tap_amplitude
    sin(2 pi f t)): it presses the grains down, then, where it falls below 0, lets them fly."""
    n = max(1, round(1 / (spec.tap_frequency * dt)))
    for k in range(n):
        engine.set_gravity(spec.gravity * (1 + spec.tap_amplitude * math.sin(2 * math.pi * (k + 0.5) / n)))
        engine.step(dt)
    engine.set_gravity(spec.gravity)
    return n


def with_stats(bed: Bed) -> Bed:
    """The bed with its statistics filled in (all lengths in m): the bulk (3 grain diameters from walls,
    floor and surface) area fraction, coordination number and fraction of rattlers."""
    spec = bed.spec
    x_grid, top = surface_profile(bed.position, bed.radius, spec.width, spec.grain_diameter)
    surface = float(np.median(top))
    margin = 3 * spec.grain_diameter
    contacts = contact_numbers(bed.position, bed.radius, CONTACT_GAP * spec.grain_diameter)
    x, y = bed.position.T
    bulk = (x > margin) & (x < spec.width - margin) & (y > margin) & (y < surface - margin)
    stats = {
        "n_grains": bed.n_grains,
        "area_fraction": bulk_area_fraction(bed.position, bed.radius, spec.width, surface, margin=margin),
        "coordination": float(contacts[bulk].mean()) if bulk.any() else math.nan,
        "rattler_fraction": float((contacts[bulk] < RATTLER_CONTACTS).mean()) if bulk.any() else math.nan,
        "surface_height": surface,
        "surface_roughness": float(np.std(top)),
        "settle_time": bed.settle_time,
        "settle_wall_time": bed.settle_wall_time,
        "settled": bed.settled,
        "max_grain_speed": float(np.sqrt((bed.velocity**2).sum(axis=1)).max()),
    }
    object.__setattr__(bed, "stats", stats)
    return bed


IMPACT_WINDOW = (3.0, 0.25, 2.25)
"""Where the packing under the impact point is measured: within this many D_b either side of it, between
these two depths [D_b] below the surface (clear of the surface's roughness, down to the deepest stops)."""
PROFILE_STEP = 0.25
"""Depth bins [D_b] of the packing profile under the impact point."""


def packing_under(bed: Bed, x0: float, diameter: float) -> dict:
    """The area fraction under the impact point x0 [m] for a projectile of ``diameter`` D_b [m]: in
    IMPACT_WINDOW, and its profile in PROFILE_STEP bins from the surface to 1 D_b above the floor."""
    half, upper, lower = IMPACT_WINDOW
    x_range = (max(0.0, x0 - half * diameter), min(bed.spec.width, x0 + half * diameter))
    surface = bed.stats["surface_height"]
    window = window_profile(bed.position, bed.radius, x_range, surface, [upper * diameter, lower * diameter])[0]
    n_bins = max(1, int((surface / diameter - 1) / PROFILE_STEP))
    depths = np.arange(n_bins + 1) * PROFILE_STEP * diameter
    return {"packing_fraction": window, "packing_window": {"half_width/D_b": half, "depth/D_b": [upper, lower]},
            "packing_profile": {"depth/D_b": (depths[:-1] / diameter + PROFILE_STEP / 2).tolist(),
                                "area_fraction": window_profile(bed.position, bed.radius, x_range, surface, depths)}}
