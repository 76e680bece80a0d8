"""Drop writers: things that look at the live engine every ``period`` steps (see :mod:`bed2d.sim.drop`).

:class:`FrameRecorder` collects grain positions and contact forces for an
animation, only at the frame interval, through the engine's batch reads.
"""

from __future__ import annotations

import math

import numpy as np

from .. import shapes
from ..record.frames import Frames
from ..spec import ProjectileSpec
from .projectile import projectile_mass


class FrameRecorder:
    """Writer for :func:`bed2d.sim.drop.drop` that records a frame every ``period`` steps."""

    def __init__(self, interval: float, dt: float, bed, impact_speed: float, projectile: ProjectileSpec):
        self.period = max(1, int(round(interval / dt)))
        self.dt = dt
        self.bed = bed
        self.impact_speed = impact_speed
        self.projectile = projectile
        self.frames: Frames | None = None

    def start(self, state) -> None:
        """Called by drop() once, before the first step."""
        x, _, _, _ = state.engine.projectile_state()
        spec = self.bed.spec
        p = self.projectile
        self.frames = Frames(radius=self.bed.radius.copy(), projectile_radius=p.diameter / 2,
                             width=spec.width, surface=state.surface, impact_x=x, impact_speed=self.impact_speed,
                             projectile_weight=projectile_mass(spec, p) * spec.gravity,
                             projectile_outline=shapes.outline(p),
                             projectile_lowest=shapes.extent(p, math.radians(p.angle))[0])

    def __call__(self, state) -> None:
        data = state.engine.read_grains()
        contacts = state.engine.contact_forces()
        pairs, force = contacts if contacts is not None else (np.zeros((0, 2), int), np.zeros(0))
        f = self.frames
        f.time.append(state.time)
        f.grains.append(data["position"].astype(np.float32))
        f.speed.append(np.sqrt((data["velocity"] ** 2).sum(axis=1)).astype(np.float32))
        x, y, _, _ = state.engine.projectile_state()
        f.projectile.append((x, y))
        f.projectile_angle.append(state.engine.projectile_rotation()[0])
        f.contacts.append(np.asarray(pairs).astype(np.int32))
        f.normal_force.append(np.asarray(force).astype(np.float32))
