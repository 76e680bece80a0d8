"""The projectile in a pymunk world: its body and shape, its mass, the sum of its contact impulses.

Kept apart from :mod:`bed2d.sim.world` (the box and the grains) so that a change here, which can change a
drop, does not make every stored bed stale (:mod:`bed2d.sim.source`).
"""

from __future__ import annotations

import math

import pymunk

from .. import shapes
from ..spec import BedSpec, ProjectileSpec
from .world import partner_friction


def add_projectile(space: pymunk.Space, bed: BedSpec, projectile: ProjectileSpec,
                   position: tuple[float, float], velocity: tuple[float, float]) -> pymunk.Body:
    """The projectile's body and shape (a disk, or the polygon of :func:`bed2d.shapes.outline`) at
    projectile.angle; with projectile.rotation = 'fixed' its moment of inertia is infinite."""
    r = projectile.diameter / 2
    mass = projectile_mass(bed, projectile)
    vertices = shapes.outline(projectile)
    if vertices is None:
        moment = pymunk.moment_for_circle(mass, 0.0, r)
    else:
        vertices = [tuple(map(float, v)) for v in vertices]
        moment = pymunk.moment_for_poly(mass, vertices)
    body = pymunk.Body(mass, math.inf if projectile.rotation == "fixed" else moment)
    body.position = position
    body.velocity = velocity
    if projectile.angle:
        body.angle = math.radians(projectile.angle)
    shape = pymunk.Circle(body, r) if vertices is None else pymunk.Poly(body, vertices, radius=0.0)
    shape.friction = partner_friction(bed, projectile.friction)
    shape.elasticity = math.sqrt(bed.restitution)
    shape.collision_type = PROJECTILE_COLLISION_TYPE
    space.add(body, shape)
    return body


PROJECTILE_COLLISION_TYPE = 1
"""Collision type of the projectile's shape, to collect its contact impulses in a post-solve callback."""


def sum_projectile_impulses(space: pymunk.Space) -> list[float]:
    """Make ``space`` add the contact impulses on the projectile into the returned [x, y, angular] on every
    step (the angular one about its centroid, counter-clockwise); the caller zeroes it before a step."""
    impulse = [0.0, 0.0, 0.0]

    def add_impulse(arbiter: pymunk.Arbiter, space, data) -> None:
        # post_solve sees every contact of the step, also one that ends within it (each_arbiter
        # after the step can miss those); shapes[0] is the projectile's, total_impulse acts on it.
        j = arbiter.total_impulse
        impulse[0] += j.x
        impulse[1] += j.y
        points = arbiter.contact_point_set.points
        if points:  # at the contacts' mean point: exact for one point (a disk), the mean lever arm for two
            body = arbiter.shapes[0].body
            px = sum(p.point_a.x for p in points) / len(points) - body.position.x
            py = sum(p.point_a.y for p in points) / len(points) - body.position.y
            impulse[2] += px * j.y - py * j.x

    space.on_collision(PROJECTILE_COLLISION_TYPE, None, post_solve=add_impulse)
    return impulse


def projectile_mass(bed: BedSpec, projectile: ProjectileSpec) -> float:
    """Mass of the projectile [kg] (:func:`bed2d.shapes.mass`)."""
    return shapes.mass(projectile, bed.thickness)
