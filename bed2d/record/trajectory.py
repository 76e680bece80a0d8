"""The recorded trajectory of a drop and what follows from it (numpy and scipy only).

Conventions follow Katsuragi & Durian (2007): z is the height of the
projectile's bottom above the undisturbed local surface (z < 0 inside the bed; of a shape that turns,
its centroid's travel less the depth of its lowest point below the centroid at release),
v = dz/dt (v < 0 while it penetrates), a = dv/dt, t = 0 at first contact.
All quantities in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from ..spec import G

COLUMNS = ("t", "z", "v", "a", "a_smooth", "f_contact", "x", "angle", "omega", "f_x", "torque")
UNITS = {"t": "s", "z": "m", "v": "m/s", "a": "m/s^2", "a_smooth": "m/s^2", "f_contact": "N", "x": "m",
         "angle": "rad", "omega": "rad/s", "f_x": "N", "torque": "N m"}
"""Columns of trajectory.csv: f_contact is the net vertical contact force on the projectile
(upward positive), summed from its contact impulses; x its lateral position from the centre line;
angle its orientation (counter-clockwise, projectile.angle at release) and omega its angular velocity;
f_x the net horizontal contact force (positive to +x) and torque the contacts' torque about its centroid
(counter-clockwise positive; NaN where the engine cannot say, and in a record written without them)."""

STOP_FIT_WINDOW = 0.004
"""Length [s] of the window before stoppage in which v(t) = accel_jump * (t - t_stop) is fitted."""


@dataclass(frozen=True)
class Trajectory:
    """Arrays of one drop, one row per recorded step, plus what is needed to interpret them."""

    t: np.ndarray
    z: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f_contact: np.ndarray
    x: np.ndarray
    mass: float              # projectile mass [kg]
    diameter: float          # projectile diameter D_b [m]
    height: float            # free-fall height h [m]
    rest_speed: float        # speed below which the projectile counts as at rest [m/s]
    smoothing_time: float    # window of a_smooth [s]
    status: str = "ok"       # "ok", "time_limit" (never came to rest) or "failed: <reason>"
    a_smooth: np.ndarray = field(default=None, repr=False)
    gravity: float = G       # the gravitational acceleration g it fell under [m/s^2]
    angle: np.ndarray = field(default=None, repr=False)   # [rad]; None: zeros (a record without rotation)
    omega: np.ndarray = field(default=None, repr=False)   # [rad/s]
    f_x: np.ndarray = field(default=None, repr=False)     # [N]; None: NaN (not recorded)
    torque: np.ndarray = field(default=None, repr=False)  # [N m]

    def __post_init__(self):
        if self.a_smooth is None:
            object.__setattr__(self, "a_smooth", smooth_acceleration(self.t, self.v, self.smoothing_time))
        for name in ("angle", "omega"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros_like(np.asarray(self.t, dtype=float)))
        for name in ("f_x", "torque"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(len(self.t), np.nan))

    def __len__(self) -> int:
        return len(self.t)

    @property
    def dt(self) -> float:
        """Recording interval [s]."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else float("nan")

    def summary(self) -> "DropSummary":
        return summarize(self)


def savgol_window(window: float, dt: float, n_samples: int) -> int:
    """Samples in a smoothing window of ``window`` seconds: odd, at least 5, no longer than the data."""
    n = int(round(window / dt)) | 1
    return max(5, min(n, n_samples if n_samples % 2 else n_samples - 1))


def smooth_acceleration(t: np.ndarray, v: np.ndarray, window: float) -> np.ndarray:
    """dv/dt from a local quadratic (Savitzky-Golay) fit of v over ``window`` seconds."""
    if len(t) < 5:
        return np.gradient(v, t) if len(t) > 1 else np.zeros_like(v)
    dt = float(t[1] - t[0])
    return savgol_filter(v, savgol_window(window, dt, len(t)), polyorder=2, deriv=1, delta=dt, mode="interp")


def smooth(values: np.ndarray, dt: float, window: float) -> np.ndarray:
    """``values`` smoothed by the same local quadratic fit over ``window`` seconds as a_smooth."""
    if len(values) < 5:
        return values
    return savgol_filter(values, savgol_window(window, dt, len(values)), polyorder=2, mode="interp")


@dataclass(frozen=True)
class DropSummary:
    """What the paper reads off one drop (SI units; speeds and depths as positive magnitudes)."""

    impact_speed: float       # |v0| = sqrt(2 g h) [m/s]
    measured_impact_speed: float  # |v| at first contact, from the record [m/s]
    final_depth: float        # d = -z at rest [m]
    stop_time: float          # t_stop [s], NaN if it never stopped
    accel_jump: float         # jump in a at stoppage, Delta a = a(t_stop-) - 0 [m/s^2]
    peak_decel: float         # max of a_smooth [m/s^2]
    diameter: float           # D_b [m], for the dimensionless forms
    gravity: float = G        # g [m/s^2], for the dimensionless forms
    drift: float = float("nan")     # lateral displacement from contact to the end of the record [m]
    rotation: float = float("nan")  # turn from contact to the end of the record [rad, counter-clockwise]

    def dimensionless(self) -> dict[str, float]:
        """d/D_b, t_stop/sqrt(D_b/g), v0/sqrt(g D_b), accel_jump/g, peak_decel/g."""
        g = self.gravity
        tc, vc = math.sqrt(self.diameter / g), math.sqrt(g * self.diameter)
        return {
            "final_depth/D_b": self.final_depth / self.diameter,
            "stop_time/T_c": self.stop_time / tc,
            "impact_speed/V_c": self.impact_speed / vc,
            "accel_jump/g": self.accel_jump / g,
            "peak_decel/g": self.peak_decel / g,
        }

    def to_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in (
            "impact_speed", "measured_impact_speed", "final_depth", "stop_time", "accel_jump", "peak_decel",
            "drift", "rotation")}


SUMMARY_UNITS = {"impact_speed": "m/s", "measured_impact_speed": "m/s", "final_depth": "m",
                 "stop_time": "s", "accel_jump": "m/s^2", "peak_decel": "m/s^2", "drift": "m", "rotation": "rad"}


def rest_index(traj: Trajectory) -> int | None:
    """First index after impact from which |v| stays below rest_speed to the end, or None."""
    after = traj.t >= 0
    if traj.status.startswith("failed") or not after.any():
        return None
    moving = np.nonzero(after & (np.abs(traj.v) >= traj.rest_speed))[0]
    i = int(moving[-1]) + 1 if len(moving) else int(np.argmax(after))
    return i if i < len(traj.t) else None


def summarize(traj: Trajectory, fit_window: float = STOP_FIT_WINDOW) -> DropSummary:
    """Final depth, stop time, acceleration jump and peak deceleration.

    Stop time and jump follow the paper's Methods: a line v = accel_jump (t - t_stop)
    fitted to the last ``fit_window`` [s] of descent before rest, using only speeds
    above twice the largest rebound speed seen after rest (at least twice
    rest_speed), and extrapolated to v = 0. Without such a descent (a creeping
    stop), t_stop is the time of rest and the jump the mean a before it.
    """
    v0 = math.sqrt(2 * traj.gravity * traj.height)
    contact = traj.t >= 0
    measured_v0 = float(-traj.v[np.argmax(contact)]) if contact.any() else float("nan")
    peak = float(np.max(traj.a_smooth[contact])) if contact.any() else float("nan")
    first = int(np.argmax(contact)) if contact.any() else 0
    turn = {"drift": float(traj.x[-1] - traj.x[first]) if len(traj) else float("nan"),
            "rotation": float(traj.angle[-1] - traj.angle[first]) if len(traj) else float("nan")}
    i_rest = rest_index(traj)
    if i_rest is None:
        return DropSummary(v0, measured_v0, float(-traj.z[-1]), float("nan"), float("nan"), peak,
                           traj.diameter, traj.gravity, **turn)
    final_depth = float(-np.mean(traj.z[i_rest:]))
    rebound = float(np.max(np.abs(traj.v[i_rest:])))
    threshold = max(2 * rebound, 2 * traj.rest_speed)
    t_rest = float(traj.t[i_rest])
    stop_time, jump = t_rest, float("nan")
    descending = np.nonzero((traj.v[:i_rest] < -threshold) & (traj.t[:i_rest] >= 0))[0]
    if len(descending):
        # The last fit_window of clear descent, extrapolated linearly to v = 0.
        t_last = traj.t[descending[-1]]
        window = descending[traj.t[descending] >= t_last - fit_window]
        if len(window) >= 3:
            slope, intercept = np.polyfit(traj.t[window], traj.v[window], 1)
            if slope > 0:
                stop_time, jump = float(min(-intercept / slope, t_rest)), float(slope)
    if not math.isfinite(jump):
        before = (traj.t >= max(0.0, t_rest - fit_window)) & (traj.t < t_rest)
        jump = float(np.mean(traj.a[before])) if before.any() else float("nan")
    return DropSummary(v0, measured_v0, final_depth, stop_time, jump, peak, traj.diameter, traj.gravity, **turn)
