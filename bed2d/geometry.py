"""Geometry of a packing of disks: surface profile and area fraction (numpy and scipy only)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def surface_profile(position: np.ndarray, radius: np.ndarray, width: float, cell: float,
                    wall_margin: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Top of the packing in columns of width ``cell``: (column centres, top heights) [m].

    Columns closer than ``wall_margin`` (default: 2 cells) to a wall are left out,
    since the walls shape the surface there.
    """
    margin = 2 * cell if wall_margin is None else wall_margin
    x = np.arange(margin + cell / 2, width - margin, cell)
    top = np.zeros_like(x)
    for j, xc in enumerate(x):
        dx = position[:, 0] - xc
        over = np.abs(dx) < radius
        if over.any():
            top[j] = np.max(position[over, 1] + np.sqrt(radius[over] ** 2 - dx[over] ** 2))
    return x, top


def bulk_area_fraction(position: np.ndarray, radius: np.ndarray, width: float, surface: float,
                       margin: float, samples_per_diameter: int = 10) -> float:
    """Fraction of the bulk covered by disks, sampled on a grid.

    The bulk is the box less ``margin`` from the walls, the floor and the surface.
    """
    d = 2 * float(np.mean(radius))
    step = d / samples_per_diameter
    xs = np.arange(margin, width - margin, step)
    ys = np.arange(margin, surface - margin, step)
    if len(xs) == 0 or len(ys) == 0:
        return float("nan")
    gx, gy = np.meshgrid(xs, ys)
    points = np.column_stack([gx.ravel(), gy.ravel()])
    k = min(6, len(radius))
    dist, idx = cKDTree(position).query(points, k=k)
    dist, idx = dist.reshape(len(points), -1), idx.reshape(len(points), -1)
    inside = (dist < radius[idx]).any(axis=1)
    return float(inside.mean())
