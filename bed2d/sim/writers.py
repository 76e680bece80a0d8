"""Drop writers: things that look at the live space every ``period`` steps (see :mod:`bed2d.sim.drop`).

:class:`FrameRecorder` collects grain positions and contact forces for an
animation, only at the frame interval, with pymunk's batch API.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch

from ..record.frames import Frames
from .world import BodyReader, batch_buffer

ARBITER_FIELDS = (pymunk.batch.ArbiterFields.BODY_A_ID | pymunk.batch.ArbiterFields.BODY_B_ID
                  | pymunk.batch.ArbiterFields.TOTAL_IMPULSE | pymunk.batch.ArbiterFields.NORMAL)


class FrameRecorder:
    """Writer for :func:`bed2d.sim.drop.drop` that records a frame every ``period`` steps."""

    def __init__(self, interval: float, dt: float, bed, impact_speed: float):
        self.period = max(1, int(round(interval / dt)))
        self.dt = dt
        self.bed = bed
        self.impact_speed = impact_speed
        self.frames: Frames | None = None
        self._reader = None
        self._index = None
        self._buffer = batch_buffer()
        layout = pymunk.batch.get_arbiter_layout(ARBITER_FIELDS)
        self._fstride, self._istride = layout.float_stride, layout.int_stride
        self._impulse = layout[pymunk.batch.ArbiterFields.TOTAL_IMPULSE][0]
        self._normal = layout[pymunk.batch.ArbiterFields.NORMAL][0]

    def start(self, state) -> None:
        """Called by drop() once, before the first step."""
        ids = [b.id for b in state.grains] + [state.projectile.id]
        self._index = {i: n for n, i in enumerate(ids)}
        self._reader = BodyReader(state.space, state.grains)
        p = state.projectile
        self.frames = Frames(radius=self.bed.radius.copy(), projectile_radius=next(iter(p.shapes)).radius,
                             width=self.bed.spec.width, surface=state.surface, impact_x=p.position.x,
                             impact_speed=self.impact_speed, projectile_weight=p.mass * self.bed.spec.gravity)

    def __call__(self, state) -> None:
        data = self._reader.read()
        self._buffer.clear()
        pymunk.batch.get_space_arbiters(state.space, ARBITER_FIELDS, self._buffer)
        ints = np.frombuffer(self._buffer.int_buf(), dtype=np.uintp).reshape(-1, self._istride)
        floats = np.frombuffer(self._buffer.float_buf(), dtype=np.float64).reshape(-1, self._fstride)
        index = self._index
        a = np.array([index.get(int(i), -1) for i in ints[:, 0]], dtype=np.int32)
        b = np.array([index.get(int(i), -1) for i in ints[:, 1]], dtype=np.int32)
        keep = (a >= 0) & (b >= 0)  # contacts with the walls are not drawn
        j = floats[:, self._impulse:self._impulse + 2]
        n = floats[:, self._normal:self._normal + 2]
        force = np.abs((j * n).sum(axis=1)) / self.dt
        f = self.frames
        f.time.append(state.time)
        f.grains.append(data["position"].astype(np.float32))
        f.speed.append(np.sqrt((data["velocity"] ** 2).sum(axis=1)).astype(np.float32))
        p = state.projectile.position
        f.projectile.append((p.x, p.y))
        f.contacts.append(np.column_stack([a[keep], b[keep]]).astype(np.int32))
        f.normal_force.append(force[keep].astype(np.float32))
