"""Box2D v3 (the pyb2d3 bindings) behind :class:`bed2d.sim.engine.Engine`.

* **Length unit.** Box2D's tolerances (its linear slop, 0.005 length units; its speculative margin)
  assume bodies of order one length unit, so its world is measured in mean grain diameters: positions
  and velocities are divided by bed.grain_diameter on the way in and multiplied on the way out, gravity
  too. Time is in seconds and mass in kg (each shape's density is the areal density times the unit's
  square), so masses and moments (m r^2 / 2 for a disk) are pymunk's.
* **Friction and restitution mixing.** Box2D mixes friction as sqrt(f_a f_b) and restitution as
  max(e_a, e_b). Grains get mu, walls mu_wall^2 / mu and the projectile mu_proj^2 / mu, so every contact
  with a grain acts with its configured coefficient (projectile-wall: mu_proj mu_wall / mu, as in
  pymunk); every shape gets bed.restitution. No rolling resistance.
* **The soft step.** Each time step is solver.substeps sub-steps; a contact is a spring of
  solver.contact_hertz (at most an eighth of the sub-step rate, Box2D's own cap) and solver.contact_damping_ratio, its
  overlap pushed out at solver.contact_push_speed at most. Sleeping is off.
* **The projectile**: a disk or a convex polygon of at most 8 vertices (Box2D's limit), turning freely or
  not (a body of fixed rotation).
* **What Box2D does not report through pyb2d3 0.11**: contact impulses per body. The projectile's contact
  impulse is NaN, so f_contact is not recorded; overlaps are measured geometrically; frames carry no force
  chains.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ...spec import BedSpec, ConfigError, ProjectileSpec, SolverSpec
from ... import shapes
from ..projectile import projectile_mass
from ..world import WALL_HEIGHT_FACTOR

try:
    import pyb2d3 as b2d
except ImportError:  # the optional extra; a clear line instead of a traceback
    b2d = None

MAX_SPEED_UNITS = 1e6
"""Box2D's speed limit [grain diameters/s]: far above any impact (7 sqrt(g D_b) is about 1,400)."""


def _need_box2d() -> None:
    if b2d is None:
        raise ConfigError("solver.engine = 'box2d': pyb2d3 is not installed (pip install 'bed2d[box2d]')")


class Box2DEngine:
    name = "box2d"

    def __init__(self, bed: BedSpec, solver: SolverSpec, radius, position, angle, velocity, angular_velocity):
        _need_box2d()
        self.bed, self.solver = bed, solver
        self.unit = unit = bed.grain_diameter
        self.iterations = solver.substeps
        self._pool = b2d.ThreadPool(solver.threads) if solver.threads > 1 else None
        kwargs = {"thread_pool": self._pool} if self._pool is not None else {}
        self.world = b2d.World(gravity=(0.0, -bed.gravity / unit), maximum_linear_speed=MAX_SPEED_UNITS,
                               restitution_threshold=1.0 / unit, **kwargs)
        self.world.sleeping_enabled = False
        self.world.set_contact_tuning(solver.contact_hertz_for(), solver.contact_damping_ratio,
                                      solver.contact_push_speed / unit)
        mu = bed.friction
        self._partner = (lambda x: 0.0) if mu == 0 else (lambda x: x * x / mu)
        self._areal = bed.grain_density * bed.thickness * unit ** 2
        self._add_walls()
        self.radius = np.asarray(radius, dtype=float)
        self.bodies = b2d.Bodies()
        self._grains = []
        grain_def = b2d.shape_def(density=self._areal, enable_contact_events=False,
                                  material=b2d.surface_material(friction=mu, restitution=bed.restitution))
        for i in range(len(radius)):
            b = self.world.create_dynamic_body(
                position=(float(position[i, 0] / unit), float(position[i, 1] / unit)),
                rotation=b2d.Rot(float(angle[i])),  # exact; make_rot approximates
                linear_velocity=(float(velocity[i, 0] / unit), float(velocity[i, 1] / unit)),
                angular_velocity=float(angular_velocity[i]))
            b.create_circle_shape(grain_def, b2d.circle(radius=float(radius[i] / unit)))
            self.bodies.append(b.id)
            self._grains.append(b)
        self.body = None
        self._tree_r = self.radius / unit

    def _add_walls(self) -> None:
        bed, unit = self.bed, self.unit
        w, top = bed.width / unit, WALL_HEIGHT_FACTOR * bed.fill_depth / unit
        wall = b2d.shape_def(enable_contact_events=False, material=b2d.surface_material(
            friction=self._partner(bed.wall_friction), restitution=bed.restitution))
        ground = self.world.create_static_body(position=(0.0, 0.0))
        for a, b in (((-w, 0.0), (2 * w, 0.0)), ((0.0, 0.0), (0.0, top)), ((w, 0.0), (w, top))):
            ground.create_segment_shape(wall, b2d.segment(a, b))

    # --- the projectile ---
    def add_projectile(self, projectile: ProjectileSpec, position, velocity) -> None:
        """A disk or one convex polygon (bed2d.spec.Config keeps it to Box2D's 8 vertices); its density gives
        the projectile's mass, and Box2D its moment about the centroid, the body's origin."""
        unit = self.unit
        self.projectile = projectile
        self.body = self.world.create_dynamic_body(position=(position[0] / unit, position[1] / unit),
                                                   rotation=b2d.Rot(math.radians(projectile.angle)),
                                                   linear_velocity=(velocity[0] / unit, velocity[1] / unit))
        self.body.fixed_rotation = projectile.rotation == "fixed"
        density = projectile_mass(self.bed, projectile) / (shapes.area(projectile) / unit ** 2)
        shape = b2d.shape_def(density=density, enable_contact_events=False, material=b2d.surface_material(
            friction=self._partner(projectile.friction), restitution=self.bed.restitution))
        vertices = shapes.outline(projectile)
        if vertices is None:
            self.body.create_circle_shape(shape, b2d.circle(radius=projectile.diameter / 2 / unit))
            self._reach = projectile.diameter / 2 / unit   # the circumradius: beyond it no grain touches
        else:
            self.body.create_polygon_shape(shape, b2d.polygon(points=vertices / unit))
            self._reach = float(np.hypot(*vertices.T).max()) / unit

    def projectile_state(self) -> tuple[float, float, float, float]:
        (x, y), (vx, vy) = self.body.position, self.body.linear_velocity
        u = self.unit
        return float(x) * u, float(y) * u, float(vx) * u, float(vy) * u

    def projectile_rotation(self) -> tuple[float, float]:
        rot = self.body.rotation   # its angle getter approximates atan2 (to about 1e-5 rad)
        return math.atan2(rot.s, rot.c), float(self.body.angular_velocity)

    def projectile_impulse(self) -> tuple[float, float]:
        return math.nan, math.nan

    def projectile_angular_impulse(self) -> float:
        return math.nan

    def drive_projectile(self, velocity) -> None:
        raise NotImplementedError("a driven intrusion needs the contact forces, which pyb2d3 does not report")

    # --- stepping and reading ---
    def step(self, dt: float) -> None:
        self.world.step(dt, self.solver.substeps)

    def set_drag(self, rate: float) -> None:
        for body in self._grains:
            body.linear_damping = body.angular_damping = rate

    def set_gravity(self, g: float) -> None:
        self.world.gravity = (0.0, -g / self.unit)

    def read_grains(self) -> dict[str, np.ndarray]:
        u = self.unit
        rot = self.bodies.get_rotations().astype(float)
        return {"position": self.bodies.get_positions().astype(float) * u,
                "velocity": self.bodies.get_linear_velocities().astype(float) * u,
                "angle": np.arctan2(rot[:, 1], rot[:, 0]),
                "angular_velocity": self.bodies.get_angular_velocities().astype(float)}

    def max_overlap(self) -> float:
        """The deepest overlap [m], measured from the positions: grain pairs, grains and walls, the projectile."""
        p = self.bodies.get_positions().astype(float)
        r = self._tree_r
        deepest = 0.0
        pairs = cKDTree(p).query_pairs(2 * r.max(), output_type="ndarray")
        if len(pairs):
            i, j = pairs.T
            deepest = max(deepest, float((r[i] + r[j] - np.hypot(*(p[i] - p[j]).T)).max()))
        w = self.bed.width / self.unit
        deepest = max(deepest, float(np.max(np.concatenate([r - p[:, 0], r - (w - p[:, 0]), r - p[:, 1]]))))
        if self.body is not None:
            c, u = np.array(self.body.position, dtype=float), self.unit
            near = np.hypot(*(p - c).T) < self._reach + r
            if near.any():
                gap = shapes.distance(self.projectile, c * u, self.projectile_rotation()[0], p[near] * u) / u
                deepest = max(deepest, float(np.max(r[near] - gap)))
        return max(0.0, deepest) * self.unit

    def contact_forces(self):
        return None

    # --- freezing far grains ---
    def freeze(self, index) -> None:
        for i in index:
            b = self._grains[i]
            b.type = b2d.BodyType.KINEMATIC
            b.linear_velocity, b.angular_velocity = (0.0, 0.0), 0.0

    def thaw(self, index) -> None:
        for i in index:
            self._grains[i].type = b2d.BodyType.DYNAMIC  # Box2D gives a dynamic body its shapes' mass back
