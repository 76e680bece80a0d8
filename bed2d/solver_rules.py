"""The drop's solver rules, scaled to the bed: iterations by the pile's depth, the time step by the grain.

Both are measured (docs/validation.md, section 1; docs/resolution.md): a setting outside them is not
converged. :class:`bed2d.spec.Config` applies the iteration rule (``solver.iterations = "auto"``) and warns
off the time-step rule; the studies apply both where they set a bed's box.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .spec import BedSpec, ProjectileSpec

DROP_ITERATIONS_PER_LAYER = 60 / 36
"""Solver iterations per grain layer of the pile that the drop needs: 60 converge the default's 36 layers
(doubling them changes nothing), while a pile of 72 needs more than 60 (docs/validation.md, section 1)."""
MIN_DROP_ITERATIONS = 60
"""No bed gets fewer: that shallower piles converge with fewer is not shown."""
TOP_SPEED = 7.0
"""The studies' top impact speed [sqrt(g D_b)]: a sweep's max_speed by default."""
MAX_STEP_TRAVEL = 0.14
"""Grain diameters that a projectile at TOP_SPEED may move in one pymunk step: the default's 0.139 is
converged in dt, 0.21 (12 grains across at 1e-4 s) is not, 0.14 there is (docs/resolution.md)."""


def rule_dt(bed: "BedSpec", projectile: "ProjectileSpec") -> float:
    """The longest pymunk time step [s] (3 digits, rounded down) at which a projectile at TOP_SPEED moves at
    most MAX_STEP_TRAVEL grain diameters a step.

    >>> from bed2d.spec import BedSpec, ProjectileSpec
    >>> rule_dt(BedSpec(), ProjectileSpec()), rule_dt(BedSpec(grain_diameter=0.002 / 1.5), ProjectileSpec())
    (0.0001, 6.73e-05)
    """
    dt = MAX_STEP_TRAVEL * bed.grain_diameter / (TOP_SPEED * math.sqrt(bed.gravity * projectile.diameter))
    unit = 10.0 ** (math.floor(math.log10(dt)) - 2)
    return round(math.floor(dt / unit * (1 + 1e-12)) * unit, 15)


def grain_layers(bed: "BedSpec") -> float:
    """The pile's depth in mean grain diameters."""
    return round(bed.fill_depth / bed.grain_diameter, 6)


def drop_iterations_rule(bed: "BedSpec") -> int:
    """Iterations per step of the drop for a pile ``grain_layers(bed)`` deep, in steps of 10.

    >>> from bed2d.spec import BedSpec
    >>> drop_iterations_rule(BedSpec()), drop_iterations_rule(BedSpec(fill_depth=0.144))
    (60, 120)
    """
    tens = math.ceil(round(grain_layers(bed) * DROP_ITERATIONS_PER_LAYER / 10, 9))
    return max(MIN_DROP_ITERATIONS, 10 * tens)
