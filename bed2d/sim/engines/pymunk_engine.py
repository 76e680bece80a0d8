"""pymunk (Chipmunk 2) behind :class:`bed2d.sim.engine.Engine`: the world of :mod:`bed2d.sim.world`.

Friction mixing, the solver's scaling and the batch reads are world.py's; this class only keeps the space,
the grains' bodies and the projectile's contact impulses, summed by a post-solve callback every step.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from ...spec import BedSpec, ProjectileSpec, SolverSpec
from .. import world
from ..projectile import add_projectile, sum_projectile_impulses
from ..world import BodyReader, add_grains, batch_buffer


class PymunkEngine:
    name = "pymunk"

    def __init__(self, bed: BedSpec, solver: SolverSpec, radius, position, angle, velocity, angular_velocity,
                 settling: bool = False):
        # looked up on the module, so that a test may build another world
        self.space = world.make_space(bed, solver, solver.settle_iterations if settling else None)
        self.grains = add_grains(self.space, bed, radius, position, angle, velocity, angular_velocity)
        self.reader = BodyReader(self.space, self.grains)
        self.iterations = self.space.iterations
        self.bed = bed
        self.body: pymunk.Body | None = None
        self._impulse = [0.0, 0.0, 0.0]
        self._arbiters = batch_buffer()
        self._frame_buffer = None
        self._masses = [(b.mass, b.moment) for b in self.grains]

    # --- the projectile ---
    def add_projectile(self, projectile: ProjectileSpec, position, velocity) -> None:
        self.body = add_projectile(self.space, self.bed, projectile, position, velocity)
        self._impulse = sum_projectile_impulses(self.space)

    def projectile_state(self) -> tuple[float, float, float, float]:
        p, v = self.body.position, self.body.velocity
        return p.x, p.y, v.x, v.y

    def projectile_rotation(self) -> tuple[float, float]:
        return self.body.angle, self.body.angular_velocity

    def projectile_impulse(self) -> tuple[float, float]:
        return self._impulse[0], self._impulse[1]

    def projectile_angular_impulse(self) -> float:
        return self._impulse[2]

    def drive_projectile(self, velocity) -> None:
        # a kinematic body keeps its velocity against any contact: infinite mass in the solver
        self.body.body_type = pymunk.Body.KINEMATIC
        self.body.velocity, self.body.angular_velocity = velocity, 0.0

    # --- stepping and reading ---
    def step(self, dt: float) -> None:
        self._impulse[0] = self._impulse[1] = self._impulse[2] = 0.0
        self.space.step(dt)

    def set_drag(self, rate: float) -> None:
        self.space.damping = math.exp(-rate)  # pymunk's: the fraction of velocity left after a second

    def set_gravity(self, g: float) -> None:
        self.space.gravity = (0.0, -g)

    def read_grains(self) -> dict[str, np.ndarray]:
        return self.reader.read()

    def max_overlap(self) -> float:
        """Deepest penetration [m] among all contacts of the space (one batch call)."""
        fields = pymunk.batch.ArbiterFields.DISTANCE_1 | pymunk.batch.ArbiterFields.DISTANCE_2
        buf = self._arbiters
        buf.clear()
        pymunk.batch.get_space_arbiters(self.space, fields, buf)
        dist = np.frombuffer(buf.float_buf(), dtype=np.float64)
        return float(max(0.0, -dist.min())) if len(dist) else 0.0

    def contact_forces(self):
        fields = (pymunk.batch.ArbiterFields.BODY_A_ID | pymunk.batch.ArbiterFields.BODY_B_ID
                  | pymunk.batch.ArbiterFields.TOTAL_IMPULSE | pymunk.batch.ArbiterFields.NORMAL)
        if self._frame_buffer is None:
            layout = pymunk.batch.get_arbiter_layout(fields)
            ids = [b.id for b in self.grains] + [self.body.id]
            self._frame_buffer = (batch_buffer(), layout.float_stride, layout.int_stride,
                                  layout[pymunk.batch.ArbiterFields.TOTAL_IMPULSE][0],
                                  layout[pymunk.batch.ArbiterFields.NORMAL][0], {i: n for n, i in enumerate(ids)})
        buf, fstride, istride, at_impulse, at_normal, index = self._frame_buffer
        buf.clear()
        pymunk.batch.get_space_arbiters(self.space, fields, buf)
        ints = np.frombuffer(buf.int_buf(), dtype=np.uintp).reshape(-1, istride)
        floats = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, fstride)
        a = np.array([index.get(int(i), -1) for i in ints[:, 0]], dtype=np.int32)
        b = np.array([index.get(int(i), -1) for i in ints[:, 1]], dtype=np.int32)
        keep = (a >= 0) & (b >= 0)  # contacts with the walls are not drawn
        j = floats[:, at_impulse:at_impulse + 2]
        n = floats[:, at_normal:at_normal + 2]
        # the impulse of the last step over its length: dt is the space's own
        force = np.abs((j * n).sum(axis=1)) / self.space.current_time_step
        return np.column_stack([a[keep], b[keep]]), force[keep]

    # --- freezing far grains ---
    def freeze(self, index) -> None:
        for i in index:
            b = self.grains[i]
            b.body_type = pymunk.Body.KINEMATIC
            b.velocity, b.angular_velocity = (0.0, 0.0), 0.0

    def thaw(self, index) -> None:
        for i in index:
            b = self.grains[i]
            b.body_type = pymunk.Body.DYNAMIC  # a kinematic body has no mass: give it back
            b.mass, b.moment = self._masses[i]
