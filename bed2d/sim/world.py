"""The pymunk world: container, grains, materials and solver settings (the projectile: :mod:`.projectile`).

With :mod:`bed2d.sim.bed`, :mod:`bed2d.sim.drop`, :mod:`.projectile` and :mod:`bed2d.sim.writers`, the
only modules that import pymunk. A space is always built from plain arrays (a :class:`bed2d.sim.bed.Bed`),
so a bed fresh from settling and one loaded from the cache give the same drop.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.batch

from ..spec import BedSpec, SolverSpec, drop_solver_iterations

WALL_HEIGHT_FACTOR = 4.0
"""Side walls reach this many fill depths up, so that no splash leaves the box."""


HASH_CELL_DIAMETERS = 2.0
"""Spatial-hash cell size, in mean grain diameters."""
HASH_CELLS_PER_GRAIN = 10
"""Spatial-hash table size per grain (Chipmunk suggests about 10 times the number of shapes)."""


def hash_table_size(bed: BedSpec) -> int:
    """Spatial-hash table size: HASH_CELLS_PER_GRAIN per grain of a box filled at 0.7 grains per d^2.

    That overcounts the grains by 1.39 times (:func:`bed2d.sim.geometry.expected_grains` counts them),
    and is kept on purpose: the table's size sets the order in which pymunk finds contacts, so another
    size changes every trajectory as chaos does (seed 3, h = 0.2 m: final depth 3.13 against 3.21 cm
    with the exact count) and flips verdicts of ``bed2d check`` that rest on 48 drops. Every result
    in docs/ was computed with this size.
    """
    return HASH_CELLS_PER_GRAIN * (int(bed.width * bed.fill_depth / (0.7 * bed.grain_diameter**2)) + 1)


def grain_material(bed: BedSpec) -> tuple[float, float]:
    """Per-shape (friction, elasticity) of a grain; pymunk multiplies the two shapes' values."""
    return math.sqrt(bed.friction), math.sqrt(bed.restitution)


def partner_friction(bed: BedSpec, mu_with_grain: float) -> float:
    """Per-shape friction that makes ``mu_with_grain`` act against a grain."""
    if bed.friction == 0:
        return 0.0  # Config forbids mu_with_grain > 0 here
    return mu_with_grain / math.sqrt(bed.friction)


def make_space(bed: BedSpec, solver: SolverSpec, iterations: int | None = None) -> pymunk.Space:
    """An empty space with gravity, solver settings and the container (floor y=0, walls x=0, x=width);
    ``iterations`` per step, else the drop's (solver.iterations, 'auto' resolved for this bed)."""
    space = pymunk.Space()
    space.gravity = (0.0, -bed.gravity)
    space.iterations = drop_solver_iterations(solver, bed) if iterations is None else iterations
    space.collision_slop = solver.collision_slop * bed.grain_diameter
    space.collision_bias = math.exp(-1.0 / solver.overlap_relaxation_time)
    if solver.broadphase == "hash":
        # Far faster than the default bounding-box tree for many similar disks.
        space.use_spatial_hash(HASH_CELL_DIAMETERS * bed.grain_diameter, hash_table_size(bed))
    space.damping = 1.0  # no ad hoc damping: dissipation comes from friction and restitution alone
    top = WALL_HEIGHT_FACTOR * bed.fill_depth
    w = bed.width
    friction = partner_friction(bed, bed.wall_friction)
    elasticity = math.sqrt(bed.restitution)
    walls = [
        pymunk.Segment(space.static_body, (-w, 0.0), (2 * w, 0.0), 0.0),
        pymunk.Segment(space.static_body, (0.0, 0.0), (0.0, top), 0.0),
        pymunk.Segment(space.static_body, (w, 0.0), (w, top), 0.0),
    ]
    for wall in walls:
        wall.friction = friction
        wall.elasticity = elasticity
    space.add(*walls)
    return space


def add_grains(space: pymunk.Space, bed: BedSpec, radius: np.ndarray, position: np.ndarray,
               angle: np.ndarray | None = None, velocity: np.ndarray | None = None,
               angular_velocity: np.ndarray | None = None) -> list[pymunk.Body]:
    """Add one dynamic disk per row of the arrays; returns the bodies in insertion order."""
    friction, elasticity = grain_material(bed)
    n = len(radius)
    angle = np.zeros(n) if angle is None else angle
    velocity = np.zeros((n, 2)) if velocity is None else velocity
    angular_velocity = np.zeros(n) if angular_velocity is None else angular_velocity
    mass = bed.grain_density * bed.thickness * math.pi * radius**2
    bodies = []
    for i in range(n):
        r = float(radius[i])
        body = pymunk.Body(float(mass[i]), pymunk.moment_for_circle(float(mass[i]), 0.0, r))
        body.position = (float(position[i, 0]), float(position[i, 1]))
        body.angle = float(angle[i])
        body.velocity = (float(velocity[i, 0]), float(velocity[i, 1]))
        body.angular_velocity = float(angular_velocity[i])
        shape = pymunk.Circle(body, r)
        shape.friction = friction
        shape.elasticity = elasticity
        space.add(body, shape)
        bodies.append(body)
    return bodies


def batch_buffer() -> pymunk.batch.Buffer:
    """A pymunk.batch.Buffer whose C arrays are freed with it.

    pymunk (7.1-7.4) allocates them and never frees them: each buffer leaked its arrays, about
    0.6 MB a drop on the default bed, and a long sweep grew without bound.
    """
    buf = pymunk.batch.Buffer()
    buf._float_arr = pymunk.ffi.gc(buf._float_arr, pymunk.cp.pmFloatArrayFree)
    buf._int_arr = pymunk.ffi.gc(buf._int_arr, pymunk.cp.pmIntArrayFree)
    return buf


class BodyReader:
    """Reads angles, positions and velocities of given bodies in one batch call (no per-body Python loop).

    pymunk's batch order is its internal one (the static body joins it after the
    first step), so rows are matched to the wanted bodies by id.
    """

    FIELDS = (pymunk.batch.BodyFields.BODY_ID | pymunk.batch.BodyFields.ANGLE
              | pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
              | pymunk.batch.BodyFields.ANGULAR_VELOCITY)

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body]):
        self.space = space
        self.wanted = np.array([b.id for b in bodies], dtype=np.uintp)
        self.buffer = batch_buffer()
        layout = pymunk.batch.get_body_layout(self.FIELDS)
        self.stride = layout.float_stride
        self.columns = {name: layout[flag] for name, flag in (
            ("angle", pymunk.batch.BodyFields.ANGLE),
            ("position", pymunk.batch.BodyFields.POSITION),
            ("velocity", pymunk.batch.BodyFields.VELOCITY),
            ("angular_velocity", pymunk.batch.BodyFields.ANGULAR_VELOCITY))}

    def read(self) -> dict[str, np.ndarray]:
        """Arrays with one row per wanted body, in the order given."""
        self.buffer.clear()
        pymunk.batch.get_space_bodies(self.space, self.FIELDS, self.buffer)
        ids = np.frombuffer(self.buffer.int_buf(), dtype=np.uintp)
        sorter = np.argsort(ids)
        rows_of_wanted = sorter[np.searchsorted(ids, self.wanted, sorter=sorter)]
        rows = np.frombuffer(self.buffer.float_buf(), dtype=np.float64).reshape(-1, self.stride)
        rows = rows[rows_of_wanted]
        out = {}
        for name, (offset, size) in self.columns.items():
            col = rows[:, offset:offset + size]
            out[name] = col[:, 0].copy() if size == 1 else col.copy()
        return out

    def max_speed(self) -> float:
        v = self.read()["velocity"]
        return float(np.sqrt((v**2).sum(axis=1)).max()) if len(v) else 0.0
