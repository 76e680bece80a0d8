"""What the analysis reads: its options, and the few arrays and numbers it needs of each drop.

>>> AnalysisOptions(depths_in_diameters=(0.5,))
Traceback (most recent call last):
...
bed2d.spec.ConfigError: analysis.depths_in_diameters = [0.5]: need at least 2 depths in [0, 10] (units of D_b)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..record.trajectory import smooth
from ..spec import G, ConfigError


class AnalysisError(Exception):
    """The drops given cannot carry the analysis (too few at rest, too few depths reached). str() is one line.

    Not a ValueError on purpose: a genuine bug that raises ValueError inside numpy
    or scipy must surface as a bug, not as "too few drops".
    """


@dataclass(frozen=True)
class AnalysisOptions:
    """How the analysis reads the drops.

    depths_in_diameters: fixed depths |z_i| / D_b (the paper: 0-4 cm, i.e. 0-1.6 D_b). The
        first half diameter, before the disk's widest section is in the bed, is left
        out by default: there the impact transient dominates (at 0.25 D_b the v^2
        coefficient is 3-4 times the one below, and moves with the time step;
        docs/validation.md, section 2).
    band_in_diameters: half-width of each depth band / D_b (the paper: 0.1 cm = 0.04 D_b).
    acceleration: "kinematic" (dv/dt per step) or "contact" (contact force / m - g).
    min_runs_per_depth: a depth is fitted only if this many drops pass through it.
    n_bootstrap: resamples of every bootstrap; seed: their random seed.
    collapse_bins: depth bins of the binned friction collapse (Fig. 3b).
    """

    depths_in_diameters: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25)
    band_in_diameters: float = 0.05
    acceleration: str = "kinematic"
    min_runs_per_depth: int = 4
    n_bootstrap: int = 300
    seed: int = 0
    collapse_bins: int = 24

    def __post_init__(self):
        if self.acceleration not in ("kinematic", "contact"):
            raise ConfigError(f"analysis.acceleration = {self.acceleration!r}: must be 'kinematic' or 'contact'")
        if self.band_in_diameters <= 0:
            raise ConfigError(f"analysis.band_in_diameters = {self.band_in_diameters!r}: must be > 0")
        if len(self.depths_in_diameters) < 2 or any(not 0 <= d <= 10 for d in self.depths_in_diameters):
            raise ConfigError(f"analysis.depths_in_diameters = {list(self.depths_in_diameters)!r}: "
                              "need at least 2 depths in [0, 10] (units of D_b)")
        if self.n_bootstrap < 10:
            raise ConfigError(f"analysis.n_bootstrap = {self.n_bootstrap!r}: must be at least 10")


@dataclass(frozen=True)
class DropData:
    """What the analysis needs of one drop (SI units, the paper's sign conventions)."""

    t: np.ndarray
    z: np.ndarray
    v: np.ndarray
    a: np.ndarray          # instantaneous acceleration (the chosen kind)
    a_smooth: np.ndarray   # smoothed acceleration
    diameter: float
    height: float
    impact_speed: float
    final_depth: float
    stop_time: float
    accel_jump: float
    seed: int
    label: str = ""
    gravity: float = G     # g [m/s^2]
    experiment: tuple = ()  # ((section.field, value), ...) of the configuration but PER_DROP_FIELDS
    x_offset: float = 0.0   # impact point from the centre line [m]

    @property
    def moving(self) -> np.ndarray:
        """Samples between first contact and stoppage while the projectile goes down."""
        return (self.t >= 0) & (self.t <= self.stop_time) & (self.v < 0)


PER_DROP_FIELDS = ("bed.seed", "drop.height", "projectile.x_offset")
"""What may differ between the drops of one analysis: the bed realization, the height, the impact point."""


def experiment_of(config) -> tuple:
    """A configuration's fields but PER_DROP_FIELDS, as ((section.field, value), ...): equal for the drops of
    one experiment. Under a packing target the pour that reached it is the bed's, like its seed."""
    per_drop = PER_DROP_FIELDS + (("bed.pour_friction", "bed.pour_drag") if config.bed.packing_fraction != "none"
                                  else ())
    return tuple((f"{section}.{name}", value) for section, values in config.to_dict().items()
                 for name, value in values.items() if f"{section}.{name}" not in per_drop)


def one_experiment(drops: list[DropData]) -> None:
    """Raise AnalysisError, naming the first field that differs, unless every drop comes from one
    configuration (PER_DROP_FIELDS apart) under one g and with one projectile diameter."""
    rows = [dict(d.experiment, **{"bed.gravity": d.gravity, "projectile.diameter": d.diameter}) for d in drops]
    for name in dict.fromkeys(k for r in rows for k in r):
        values = list(dict.fromkeys(r.get(name) for r in rows))
        if len(values) > 1:
            try:
                values.sort()
            except TypeError:  # e.g. 'auto' and a number: keep the drops' order
                pass
            shown = ", ".join(map(repr, values[:4])) + (", ..." if len(values) > 4 else "")
            raise AnalysisError(f"the drops come from different configurations: {name} takes {shown}; "
                                "analyse each apart (a sweep's groups.csv fits each combination of its axes)")


def drop_data(run, acceleration: str = "kinematic") -> DropData:
    """DropData from a :class:`bed2d.record.Run` (its trajectory and summary)."""
    if run.config.drop.drive != "free":
        raise AnalysisError(f"drop.drive = {run.config.drop.drive!r}: a driven run has no free fall to fit (seed "
                            f"{run.config.bed.seed}); its force map is bed2d.analysis.intrusion's")
    traj, s = run.trajectory, run.summary
    if acceleration == "contact":
        if not np.isfinite(traj.f_contact).any():
            raise AnalysisError(f"analysis.acceleration = 'contact': the drop h={traj.height:g} seed="
                                f"{run.config.bed.seed} has no contact force recorded (solver.engine = "
                                f"{run.config.solver.engine!r} reports none); use 'kinematic'")
        a = traj.f_contact / traj.mass - traj.gravity
        a_smooth = smooth(a, traj.dt, traj.smoothing_time)
    else:
        a, a_smooth = traj.a, traj.a_smooth
    return DropData(t=traj.t, z=traj.z, v=traj.v, a=a, a_smooth=a_smooth, diameter=traj.diameter,
                    height=traj.height, impact_speed=s.impact_speed, final_depth=s.final_depth,
                    stop_time=s.stop_time, accel_jump=s.accel_jump, seed=run.config.bed.seed, gravity=traj.gravity,
                    label=f"h={traj.height:g} seed={run.config.bed.seed} x={run.config.projectile.x_offset:g}",
                    experiment=experiment_of(run.config), x_offset=run.config.projectile.x_offset)
