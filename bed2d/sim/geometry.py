"""Geometry of a packing of disks: how many a poured bed holds, its surface profile, its area fraction
(in the bulk, in a window, against depth) and its contacts.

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
                       margin: float) -> float:
    """Fraction of the bulk covered by disks: the box less ``margin`` from the walls, the floor and the
    surface."""
    return area_fraction(position, radius, (margin, width - margin), (margin, surface - margin))


GAUSS_NODES = np.polynomial.legendre.leggauss(64)
"""Quadrature of a disk's chord across a window's edge (error under 1e-5 of its area)."""


def area_fraction(position: np.ndarray, radius: np.ndarray, x_range, y_range) -> float:
    """Fraction of the rectangle x_range x y_range [m] covered by the disks: each disk's area within it,
    exact for those inside, by quadrature of the clipped chord for those across an edge (overlaps count
    twice: rigid contacts overlap by under a hundredth of a diameter). NaN for an empty rectangle."""
    (x0, x1), (y0, y1) = x_range, y_range
    if not (x1 > x0 and y1 > y0):
        return float("nan")
    cx, cy = position[:, 0], position[:, 1]
    near = (cx + radius > x0) & (cx - radius < x1) & (cy + radius > y0) & (cy - radius < y1)
    cx, cy, r = cx[near], cy[near], radius[near]
    inside = (cx - r >= x0) & (cx + r <= x1) & (cy - r >= y0) & (cy + r <= y1)
    area = math.pi * float(np.sum(r[inside] ** 2))
    cx, cy, r = cx[~inside], cy[~inside], r[~inside]
    a, b = np.maximum(x0, cx - r), np.minimum(x1, cx + r)
    nodes, weights = GAUSS_NODES
    x = (a + b)[:, None] / 2 + (b - a)[:, None] / 2 * nodes
    h = np.sqrt(np.clip(r[:, None] ** 2 - (x - cx[:, None]) ** 2, 0.0, None))
    chord = np.clip(np.minimum(cy[:, None] + h, y1) - np.maximum(cy[:, None] - h, y0), 0.0, None)
    area += float(np.sum((b - a) / 2 * (chord @ weights)))
    return area / ((x1 - x0) * (y1 - y0))


CONTACT_GAP = 1e-3
"""Two disks touch when their gap is below this fraction of the mean grain diameter (every engine's beds)."""
RATTLER_CONTACTS = 2
"""A grain with fewer contacts than this carries no load (a rattler): a frictional disk needs two."""


def contact_numbers(position: np.ndarray, radius: np.ndarray, gap: float) -> np.ndarray:
    """Each disk's number of disks closer than ``gap`` [m] (walls and floor not counted)."""
    tree = cKDTree(position)
    pairs = tree.query_pairs(2 * radius.max() + gap, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(len(radius), dtype=int)
    i, j = pairs.T
    apart = np.hypot(*(position[i] - position[j]).T) - radius[i] - radius[j]
    touching = pairs[apart < gap]
    return np.bincount(touching.ravel(), minlength=len(radius))


def window_profile(position: np.ndarray, radius: np.ndarray, x_range, surface: float, depths) -> list[float]:
    """Area fraction in x_range [m] between consecutive ``depths`` [m] below ``surface``."""
    return [area_fraction(position, radius, x_range, (surface - lower, surface - upper))
            for upper, lower in zip(depths[:-1], depths[1:])]
