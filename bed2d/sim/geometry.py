"""Geometry of a packing of disks: how many a poured bed holds, its surface profile and area fraction.

numpy and scipy only.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

POURED_AREA_FRACTION = 0.82
"""Area fraction of poured frictional polydisperse disks over the whole filled box (the default pours
2,385 grains by it, and its bulk settles at 0.80); sets how many grains to pour."""


def mean_grain_area(bed) -> float:
    """Expected area [m^2] of one grain of the bed's size distribution (a BedSpec)."""
    d = bed.grain_diameter
    if bed.size_distribution == "uniform":  # E[d^2] of d uniform in d (1 +- p)
        return math.pi / 4 * d**2 * (1 + bed.polydispersity**2 / 3)
    f, ratio = bed.large_fraction, bed.size_ratio
    small = d / (f * ratio + (1 - f))
    return math.pi / 4 * small**2 * (f * ratio**2 + 1 - f)


def expected_grains(bed) -> int:
    """Number of grains that fill the bed's box to its fill depth at POURED_AREA_FRACTION."""
    return int(round(POURED_AREA_FRACTION * bed.width * bed.fill_depth / mean_grain_area(bed)))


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
