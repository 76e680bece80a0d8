"""The rigid-body engine behind a bed and a drop: the small interface that the settling, the drop loop,
the failure checks, the far-grain freezer and the frame writer are written against, once for every engine.

An engine holds one world: the box (floor at y = 0, walls at x = 0 and x = width), the grains in the order
given, and at most one projectile. Everything crosses the interface in SI units and float64 numpy arrays;
each engine scales, mixes and converts behind it (:mod:`bed2d.sim.engines`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..spec import BedSpec, ProjectileSpec, SolverSpec


class Engine(Protocol):
    name: str
    iterations: int  # what the run records: pymunk's solver iterations, Box2D's sub-steps

    def add_projectile(self, projectile: ProjectileSpec, position: tuple[float, float],
                       velocity: tuple[float, float]) -> None:
        """Add the projectile [m, m/s]: a disk, or a polygon where the engine supports it."""

    def step(self, dt: float) -> None:
        """Advance the world by dt [s]."""

    def set_drag(self, rate: float) -> None:
        """A viscous drag on every grain's velocity and spin [1/s]: each decays as exp(-rate t); 0: none."""

    def set_gravity(self, g: float) -> None:
        """Gravity of the world [m/s^2, downward]: bed.gravity, or what a tapped box's frame feels."""

    def read_grains(self) -> dict[str, np.ndarray]:
        """position (n, 2) [m], velocity (n, 2) [m/s], angle (n,) [rad], angular_velocity (n,) [rad/s]."""

    def projectile_state(self) -> tuple[float, float, float, float]:
        """x, y [m] and vx, vy [m/s] of the projectile's centre."""

    def projectile_rotation(self) -> tuple[float, float]:
        """The projectile's angle [rad, counter-clockwise] and angular velocity [rad/s]."""

    def projectile_impulse(self) -> tuple[float, float]:
        """Impulse [N s] of the contacts on the projectile over the last step (NaN where the engine cannot
        say); (0, 0) while it touches nothing."""

    def projectile_angular_impulse(self) -> float:
        """Angular impulse [N m s] of those contacts about the projectile's centroid (counter-clockwise), NaN
        where the engine cannot say."""

    def drive_projectile(self, velocity: tuple[float, float]) -> None:
        """Move the projectile at ``velocity`` [m/s] from now on whatever pushes on it, without turning."""

    def freeze(self, index: np.ndarray) -> None:
        """Hold these grains still (kinematic, at rest): they push on their neighbours and cost nothing."""

    def thaw(self, index: np.ndarray) -> None:
        """Let these frozen grains move again, with their masses."""

    def max_overlap(self) -> float:
        """The deepest overlap [m] of any two touching bodies (grains, projectile, walls)."""

    def contact_forces(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Contacts between bodies for a frame: (k, 2) body indices (grains 0..n-1, the projectile n) and the
        normal force [N] of each over the last step; walls left out. None where the engine cannot say."""


def make_engine(engine: str, bed: BedSpec, solver: SolverSpec, radius: np.ndarray, position: np.ndarray,
                angle: np.ndarray | None = None, velocity: np.ndarray | None = None,
                angular_velocity: np.ndarray | None = None, settling: bool = False) -> Engine:
    """A world of ``engine`` ('pymunk' or 'box2d') with the box and these grains, set for the drop, or for
    settling (``settling``: pymunk's settle_iterations)."""
    n = len(radius)
    state = (np.zeros(n) if angle is None else angle, np.zeros((n, 2)) if velocity is None else velocity,
             np.zeros(n) if angular_velocity is None else angular_velocity)
    if engine == "pymunk":
        from .engines.pymunk_engine import PymunkEngine
        return PymunkEngine(bed, solver, radius, position, *state, settling=settling)
    if engine == "box2d":
        from .engines.box2d_engine import Box2DEngine
        return Box2DEngine(bed, solver, radius, position, *state)
    raise ValueError(f"engine {engine!r}: must be 'pymunk' or 'box2d'")
