"""Frame data of an animation: grain positions and contact forces at a stated interval (numpy only).

Recorded by :class:`bed2d.sim.writers.FrameRecorder`, drawn by :mod:`bed2d.output.animation`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_FRAME_INTERVAL = 0.002
"""Simulated time between frames [s]."""
DEFAULT_PLAYBACK = 4.0
"""Seconds the penetration (to rest) takes to play by default."""


@dataclass
class Frames:
    """Recorded frames (SI units). Index ``n`` in ``contacts`` is the projectile; 0..n-1 are grains."""

    radius: np.ndarray                  # (n,) grain radii
    projectile_radius: float
    width: float
    surface: float                      # height of z = 0
    impact_x: float
    impact_speed: float
    projectile_weight: float | None = None   # m g [N], under the bed's gravity
    projectile_outline: np.ndarray | None = None   # (k, 2) vertices in its body frame [m]; None: a disk
    projectile_lowest: float | None = None   # depth of its lowest point below its centroid at release [m]
    t_contact: float = 0.0              # release-to-contact time, so that t = time - t_contact
    time: list[float] = field(default_factory=list)
    grains: list[np.ndarray] = field(default_factory=list)       # (n, 2) float32 positions
    speed: list[np.ndarray] = field(default_factory=list)        # (n,) float32 grain speeds
    projectile: list[tuple[float, float]] = field(default_factory=list)
    projectile_angle: list[float] = field(default_factory=list)  # [rad, counter-clockwise]
    contacts: list[np.ndarray] = field(default_factory=list)     # (k, 2) int32 body indices
    normal_force: list[np.ndarray] = field(default_factory=list)  # (k,) float32 [N]

    def __len__(self) -> int:
        return len(self.time)
