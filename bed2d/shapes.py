"""The projectile's shape as geometry (numpy only): its outline, area, mass and extent at an angle.

Every shape is scaled so that its width at angle 0, the width W it presents to the bed, is
``projectile.diameter`` (a disk's W is D_b): W is the length scale of every dimensionless number.
Outlines are convex polygons in the body frame, centroid at the origin, counter-clockwise, the nose
or a vertex pointing down (-y) at angle 0; the body turns by ``angle`` counter-clockwise.

>>> from bed2d.spec import ProjectileSpec
>>> v = outline(ProjectileSpec(shape="plate", aspect=0.25))
>>> float(np.ptp(v[:, 0])), float(np.ptp(v[:, 1]))
(0.016, 0.004)
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

SHAPES = ("disk", "polygon", "nose", "plate", "ellipse")
SHAPE_FIELDS = {"polygon": ("sides",), "nose": ("half_angle",), "plate": ("aspect",),
                "ellipse": ("aspect", "vertices")}
"""Projectile fields only these shapes read: left at their defaults otherwise."""


def unread_shape_field(p) -> str | None:
    """The error for a field of ``p`` (a ProjectileSpec) set away from its default that its shape does not
    read, or None."""
    for f in fields(p):
        readers = [k for k, names in SHAPE_FIELDS.items() if f.name in names]
        if readers and p.shape not in readers and getattr(p, f.name) != f.default:
            return (f"projectile.{f.name} = {getattr(p, f.name)!r}: read by projectile.shape = "
                    f"{' or '.join(map(repr, readers))} only (it is {p.shape!r})")
    return None


def outline(p) -> np.ndarray | None:
    """The vertices [m] of a polygonal projectile (a ProjectileSpec) in its body frame; None for the disk."""
    if p.shape == "disk":
        return None
    if p.shape == "polygon":   # regular, a vertex down
        a = -math.pi / 2 + 2 * math.pi * np.arange(p.sides) / p.sides
        v = np.column_stack([np.cos(a), np.sin(a)])
    elif p.shape == "nose":    # an isosceles triangle on a flat back, its tip down at half-angle
        tip = 0.5 / math.tan(math.radians(p.half_angle))
        v = np.array([[0.0, -tip], [0.5, 0.0], [-0.5, 0.0]])
    elif p.shape == "plate":   # a rectangle, flat face down
        h = p.aspect / 2
        v = np.array([[-0.5, -h], [0.5, -h], [0.5, h], [-0.5, h]])
    elif p.shape == "ellipse":  # inscribed polygon, a vertex at each end of both axes when vertices % 4 == 0
        a = -math.pi / 2 + 2 * math.pi * np.arange(p.vertices) / p.vertices
        v = np.column_stack([0.5 * np.cos(a), 0.5 * p.aspect * np.sin(a)])
    else:
        raise ValueError(f"projectile.shape {p.shape!r}: must be one of {', '.join(SHAPES)}")
    v = v * p.diameter / np.ptp(v[:, 0])
    return v - polygon_centroid(v)


def polygon_area(v: np.ndarray) -> float:
    """Area of a simple polygon (shoelace) [m^2]."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def polygon_centroid(v: np.ndarray) -> np.ndarray:
    x, y = v[:, 0], v[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = cross.sum() / 2
    return np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * a)


def area(p) -> float:
    """The projectile's area [m^2]."""
    v = outline(p)
    return math.pi * (p.diameter / 2) ** 2 if v is None else polygon_area(v)


def mass(p, thickness: float) -> float:
    """The projectile's mass [kg]: with projectile.mass = 'disk', that of a disk of diameter W (every shape
    at the disk's m/W); with 'area', density x area x thickness."""
    disk = p.density * thickness * math.pi * (p.diameter / 2) ** 2
    return disk if p.mass == "disk" or p.shape == "disk" else p.density * thickness * area(p)


def rotated(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return v @ np.array([[c, s], [-s, c]])


def extent(p, angle: float) -> tuple[float, float]:
    """(depth of the lowest point below the centroid, half the horizontal extent) [m] at ``angle`` [rad]."""
    v = outline(p)
    if v is None:
        return p.diameter / 2, p.diameter / 2
    w = rotated(v, angle)
    return float(-w[:, 1].min()), float(max(w[:, 0].max(), -w[:, 0].min()))


def _edges(p, centre, angle: float, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each point's offset from each vertex (k, n, 2), the edges (n, 2) and their outward unit normals (n, 2)
    [m] of the polygonal projectile at ``centre`` and ``angle``."""
    w = rotated(outline(p), angle)
    edge = np.roll(w, -1, axis=0) - w
    normal = np.column_stack([edge[:, 1], -edge[:, 0]]) / np.hypot(edge[:, 0], edge[:, 1])[:, None]
    offset = np.asarray(points, dtype=float)[:, None, :] - (np.asarray(centre, dtype=float) + w)[None]
    return offset, edge, normal


def inside(p, centre, angle: float, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Which ``points`` (k, 2) [m] lie inside the projectile at ``centre`` and ``angle``, deeper than
    ``margin`` [m] from its edge."""
    if p.shape == "disk":
        d = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
        return np.hypot(d[:, 0], d[:, 1]) < p.diameter / 2 - margin
    offset, _, normal = _edges(p, centre, angle, points)
    # inside a convex polygon: behind every edge's outward normal
    return (np.einsum("kij,ij->ki", offset, normal) < -margin).all(axis=1)


def distance(p, centre, angle: float, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] of ``points`` (k, 2) from the edge of the projectile at ``centre`` and ``angle``:
    positive outside, negative inside (a grain of radius r overlaps it by r - distance).

    >>> from bed2d.spec import ProjectileSpec
    >>> square = ProjectileSpec(shape="polygon", sides=4, angle=45.0, diameter=2.0)
    >>> distance(square, (0.0, 0.0), math.radians(45.0), np.array([[0.0, 0.5], [2.0, 2.0]])).round(3).tolist()
    [-0.207, 1.828]
    """
    if p.shape == "disk":
        d = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
        return np.hypot(d[:, 0], d[:, 1]) - p.diameter / 2
    offset, edge, normal = _edges(p, centre, angle, points)
    along = np.clip(np.einsum("kij,ij->ki", offset, edge) / (edge * edge).sum(axis=1), 0.0, 1.0)
    gap = np.linalg.norm(offset - along[..., None] * edge, axis=2).min(axis=1)  # to the nearest edge
    outside = (np.einsum("kij,ij->ki", offset, normal) > 0).any(axis=1)
    return np.where(outside, gap, -gap)
