"""Dropping the projectile into a settled bed and recording its trajectory, on either engine.

Each step of :func:`drop`, in order::

    v_before = projectile velocity
    engine.step(dt)                      # gravity, contacts, positions
    J = the projectile's contact impulse over this step
    record t, z, v, a = (v - v_before)/dt, f_contact = J_y/dt, f_x = J_x/dt, torque   (every record_stride steps)
    writers whose period divides the step see the engine (frames for a GIF, ...)
    stop if at rest for rest_time, past max_time, or a failure check trips

A driven intrusion (drop.drive = "constant_speed") runs the same loop with the projectile moving at
drop.drive_speed whatever the bed pushes (:meth:`Engine.drive_projectile`) and stops when its lowest point
is drop.drive_depth below the surface: its record is the force that speed and depth take.

The loop, the record, the stop rule and the failure checks are written once against
:class:`bed2d.sim.engine.Engine`; the engine is solver.engine. The first-contact and rest rules
(:class:`RestTest`) are also what the soft-sphere DEM of experiments/studies/dem/ stops and records by.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .bed import Bed, packing_under, settling_fields
from ..progress import Progress
from ..record import Run
from .. import shapes
from ..spec import Config, ProjectileSpec
from ..record.trajectory import Trajectory
from .engine import Engine, make_engine
from .source import drop_versions
from .writers import FrameRecorder
from .projectile import projectile_mass

START_GAP_FRACTION = 0.05
"""The projectile starts at least this fraction of the smallest grain diameter above the surface."""

START_GAP_STEPS = 3
"""... and at least this many steps of travel above it, so the record holds the speed before contact."""

CHECK_EVERY = 50
"""Steps between the failure checks that read every grain."""

MAX_OVERLAP_FRACTION = 0.25
"""A contact overlap deeper than this fraction of the smallest grain diameter fails the run."""


class SimulationFailed(RuntimeError):
    """The solver produced unphysical state; the message says what and when."""


@dataclass
class StepState:
    """What a writer sees: the live engine and the time since release [s]."""

    engine: Engine
    step: int
    time: float
    surface: float


class Writer(Protocol):
    """Sees the engine every ``period`` steps; an optional ``start(state)`` runs before the first step."""

    period: int

    def __call__(self, state: StepState) -> None: ...


@dataclass
class RestTest:
    """When a drop touches and when it has ended, the same for every engine.

    The projectile touches at the first check at which its bottom is below the first-contact
    height (z < 0); t = 0 is the check before (the start of that check's interval). From then on
    it is at rest after ``needed`` consecutive checks slower than ``rest_speed``: rest_time at rest.
    Feed it every check, in order, with :meth:`update`.
    """

    rest_speed: float            # [m/s]
    needed: int                  # consecutive slow checks
    checks: int = 0              # checks seen so far
    contact: int | None = None   # the check at which it first touched (counted from 1)
    slow: int = 0                # consecutive slow checks up to now

    @classmethod
    def for_drop(cls, dspec, interval: float) -> "RestTest":
        """The test of ``dspec`` (a DropSpec) checked every ``interval`` seconds."""
        return cls(dspec.rest_speed, max(1, math.ceil(dspec.rest_time / interval)))

    def update(self, z: float, speed: float) -> bool:
        """One check: z of the projectile's bottom [m], its speed [m/s]; True once at rest."""
        self.checks += 1
        if self.contact is None:
            if not z < 0:
                return False
            self.contact = self.checks
        self.slow = self.slow + 1 if speed < self.rest_speed else 0
        return self.slow >= self.needed

    def contact_time(self, interval: float) -> float:
        """t = 0 of the record, as time since release [s] (0 if it never touched)."""
        return (self.contact - 1) * interval if self.contact is not None else 0.0


def impact_setup(bed: Bed, cfg: Config) -> tuple[float, float, float, float]:
    """(x0, surface height, start height of the projectile's bottom, start speed) [m, m/s].

    The free fall from ``height`` is not simulated: the projectile starts a small
    gap above the first-contact height, moving down at sqrt(2 g (h - gap)); a driven one
    starts the same gap above it at drive_speed.
    """
    x0 = bed.spec.width / 2 + cfg.projectile.x_offset
    surface = bed.surface_under(x0, cfg.projectile.diameter / 2)
    g = cfg.bed.gravity
    if cfg.drop.drive == "constant_speed":  # driven at its speed from the same small gap: no fall to mimic
        v0 = cfg.drop.drive_speed
        return x0, surface, surface + max(START_GAP_FRACTION * bed.spec.min_grain_diameter,
                                          START_GAP_STEPS * v0 * cfg.solver.dt), v0
    v0 = math.sqrt(2 * g * cfg.drop.height)
    gap = min(cfg.drop.height, max(START_GAP_FRACTION * bed.spec.min_grain_diameter,
                                   START_GAP_STEPS * v0 * cfg.solver.dt))
    speed = math.sqrt(2 * g * (cfg.drop.height - gap))
    return x0, surface, surface + gap, speed


def drop(bed: Bed, cfg: Config, writers: list[Writer] | tuple = (), progress: Progress | None = None) -> Run:
    """Drop the projectile from cfg.drop.height into ``bed`` on solver.engine; returns the recorded run.

    A run whose failure checks trip is returned with status "failed: ..." and the
    data recorded until then; nothing is raised.
    """
    if bed.spec != cfg.bed or settling_fields(bed.solver) != settling_fields(cfg.solver):
        raise ValueError("the bed was built from another bed or solver spec than cfg's")
    wall_start = time.perf_counter()
    spec, solver, dspec = cfg.bed, cfg.solver, cfg.drop
    dt = solver.dt
    engine = make_engine(solver.engine, spec, solver, bed.radius, bed.position, bed.angle, bed.velocity,
                         bed.angular_velocity)
    x0, surface, bottom0, speed0 = impact_setup(bed, cfg)
    driven = dspec.drive == "constant_speed"
    # z is the centroid's height less the depth of the lowest point below it at release (a disk's radius)
    lowest = shapes.extent(cfg.projectile, math.radians(cfg.projectile.angle))[0]
    engine.add_projectile(cfg.projectile, (x0, bottom0 + lowest), (0.0, -speed0))
    if driven:
        engine.drive_projectile((0.0, -dspec.drive_speed))
    mass = projectile_mass(spec, cfg.projectile)
    checker = FailureCheck(engine, cfg.projectile, bed)
    freezer = FarGrainFreezer(engine, dspec.freeze_beyond * cfg.projectile.diameter,
                              dspec.rest_speed) if dspec.freeze_beyond > 0 else None

    # a driven run lasts as long as its travel takes: a slow one may need longer than max_time
    duration = (bottom0 - surface + dspec.drive_depth) / dspec.drive_speed if driven else dspec.max_time
    n_max = int(math.ceil(duration / dt)) + (2 if driven else 0)
    stride = dspec.record_stride
    rows = []

    rest = RestTest.for_drop(dspec, dt)
    most_frozen = 0
    status = "time_limit"
    for writer in writers:
        if hasattr(writer, "start"):
            writer.start(StepState(engine, 0, 0.0, surface))
    progress = progress or Progress(quiet=True)
    progress.start(f"intrusion v={dspec.drive_speed:g} m/s" if driven else f"drop h={dspec.height:g} m", total=n_max,
                   unit="step")
    n = 0
    for n in range(1, n_max + 1):
        v_before = engine.projectile_state()[3]
        engine.step(dt)
        x, y, vx, vy = engine.projectile_state()
        if n % stride == 0:
            jx, jy = engine.projectile_impulse()
            rows.append((n * dt, y - lowest - surface, vy, (vy - v_before) / dt, jy / dt, x - spec.width / 2,
                         *engine.projectile_rotation(), jx / dt, engine.projectile_angular_impulse() / dt))
        state = None
        for writer in writers:
            if n % writer.period == 0:
                state = state or StepState(engine, n, n * dt, surface)
                writer(state)
        reason = checker.projectile(n) or (checker.grains(n) if n % CHECK_EVERY == 0 else None)
        if freezer is not None and n % CHECK_EVERY == 0 and not reason:
            freezer.update(checker.last_state, depth=surface - (y - lowest))
            most_frozen = max(most_frozen, freezer.n_frozen)
        if reason:
            status = f"failed: {reason}"
            break
        at_rest = rest.update(y - lowest - surface, math.sqrt(vx**2 + vy**2))
        if at_rest if not driven else surface - (y - lowest) >= dspec.drive_depth * (1 - 1e-9):
            status = "ok"
            break
        if n % 100 == 0:
            progress.update(100)
    progress.close()

    data = np.array(rows, dtype=float).reshape(-1, 10)
    t_contact = rest.contact_time(dt)
    traj = Trajectory(t=data[:, 0] - t_contact, z=data[:, 1], v=data[:, 2], a=data[:, 3],
                      f_contact=data[:, 4], x=data[:, 5], mass=mass, diameter=cfg.projectile.diameter,
                      height=dspec.impact_height(spec.gravity), rest_speed=dspec.rest_speed, smoothing_time=dspec.smoothing_time,
                      status=status, gravity=spec.gravity, angle=data[:, 6], omega=data[:, 7], f_x=data[:, 8],
                      torque=data[:, 9])
    wall = time.perf_counter() - wall_start
    packing = packing_under(bed, x0, cfg.projectile.diameter)
    return Run(config=cfg, trajectory=traj, bed_stats={**bed.stats, **packing}, wall_time=wall, steps=n,
               iterations=engine.iterations, frozen_grains=most_frozen, peak_overlap=checker.peak_overlap,
               versions=drop_versions(cfg.solver))


class FailureCheck:
    """Detects lost grains, a projectile through the floor or a wall, a grain inside the projectile, deep
    overlaps and non-finite state."""

    def __init__(self, engine: Engine, projectile: ProjectileSpec, bed: Bed):
        self.engine = engine
        self.last_state: dict[str, np.ndarray] | None = None
        self.peak_overlap = 0.0  # the deepest overlap any check has seen [m]
        self.width = bed.spec.width
        self.d_min = bed.spec.min_grain_diameter
        self.shape = projectile
        self.radius = projectile.diameter / 2
        self.outline = shapes.outline(projectile)  # None: a disk

    def projectile(self, step: int) -> str | None:
        x, y, _, _ = self.engine.projectile_state()
        if not (math.isfinite(x) and math.isfinite(y)):
            return f"projectile position not finite at step {step}"
        if self.outline is None:
            low, left, right = y - self.radius, x - self.radius, x + self.radius
        else:
            v = shapes.rotated(self.outline, self.engine.projectile_rotation()[0]) + (x, y)
            low, left, right = v[:, 1].min(), v[:, 0].min(), v[:, 0].max()
        if low < -MAX_OVERLAP_FRACTION * self.d_min:
            return f"projectile passed through the floor at step {step}"
        if not (-self.d_min < left and right < self.width + self.d_min):
            return f"projectile passed through a side wall at step {step}"
        return None

    def grains(self, step: int) -> str | None:
        self.last_state = self.engine.read_grains()  # kept for whoever else needs the grains this step
        pos = self.last_state["position"]
        if not np.isfinite(pos).all():
            return f"grain position not finite at step {step}"
        x, y = pos[:, 0], pos[:, 1]
        lost = (x < -self.d_min) | (x > self.width + self.d_min) | (y < -self.d_min)
        if lost.any():
            return f"{int(lost.sum())} grain(s) left the container at step {step}"
        px, py, _, _ = self.engine.projectile_state()
        swallowed = shapes.inside(self.shape, (px, py), self.engine.projectile_rotation()[0], pos)
        if swallowed.any():
            return f"{int(swallowed.sum())} grain(s) inside the projectile at step {step}"
        deepest = self.engine.max_overlap()
        self.peak_overlap = max(self.peak_overlap, deepest)
        if deepest > MAX_OVERLAP_FRACTION * self.d_min:
            return (f"contact overlap {deepest:.3g} m exceeds {MAX_OVERLAP_FRACTION} of the smallest "
                    f"grain diameter at step {step}")
        return None


class FarGrainFreezer:
    """Holds still the grains far from the projectile, and lets them move again when it comes near.

    A frozen grain is a kinematic body at rest: it still pushes on its neighbours,
    but contacts between two frozen grains cost the solver nothing. The reach
    grows with the penetration depth, so the region around the projectile stays
    live as it goes down.
    """

    def __init__(self, engine: Engine, reach: float, slow: float):
        self.engine, self.reach, self.slow = engine, reach, slow
        self.frozen = np.zeros(len(engine.read_grains()["position"]), dtype=bool)

    def update(self, state: dict[str, np.ndarray], depth: float) -> None:
        """state: the grains' positions and velocities (a read of this step)."""
        px, py, _, _ = self.engine.projectile_state()
        dist = np.hypot(state["position"][:, 0] - px, state["position"][:, 1] - py)
        far = dist > self.reach + max(0.0, depth)
        slow = np.hypot(state["velocity"][:, 0], state["velocity"][:, 1]) < self.slow
        freeze = far & slow & ~self.frozen
        thaw = ~far & self.frozen
        self.engine.freeze(np.nonzero(freeze)[0])
        self.engine.thaw(np.nonzero(thaw)[0])
        self.frozen = (self.frozen | freeze) & ~thaw

    @property
    def n_frozen(self) -> int:
        return int(self.frozen.sum())


def record_frames(bed, cfg, interval: float, progress=None):
    """Drop with a frame recorder attached; returns (run, frames)."""
    recorder = FrameRecorder(interval, cfg.solver.dt, bed, math.sqrt(2 * cfg.bed.gravity * cfg.drop.height),
                             cfg.projectile)
    run = drop(bed, cfg, writers=[recorder], progress=progress)
    # frames hold time since release; the record's first row is one stride after release
    recorder.frames.t_contact = cfg.solver.dt * cfg.drop.record_stride - float(run.trajectory.t[0])
    return run, recorder.frames
