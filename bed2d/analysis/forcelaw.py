"""The unified force law of Katsuragi & Durian, Nature Physics 3, 420 (2007), Eq. (1):

    m a = -m g + F(z) + m v^2 / d1,      F(z) = k |z|    (while moving down)

with z < 0 in the bed and v < 0 while penetrating. g is always passed (the drops' own, bed.gravity):
no default can then stand in for it. Here: its exact solution,
the final depth it predicts, and synthetic trajectories integrated from it
(used to test the analysis on data whose k and d1 are known).

>>> round(final_depth(0.0, k_over_m=1040.0, d1=0.087, g=9.80), 4)   # the paper's values, v0 = 0
0.0177
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq



def speed_squared(depth, v0: float, k_over_m: float, d1: float, g: float):
    """v^2 at depth s = -z >= 0 for impact speed |v0| (exact solution of Eq. 1 with F = k|z|)."""
    s = np.asarray(depth, dtype=float)
    a = g * d1 + k_over_m * d1**2 / 2
    return (v0**2 - a) * np.exp(-2 * s / d1) + a - k_over_m * d1 * s


def final_depth(v0: float, k_over_m: float, d1: float, g: float) -> float:
    """Depth d where the law brings the projectile to rest: v^2(d) = 0 [m]."""
    if k_over_m <= 0 or d1 <= 0:
        return float("nan")
    hi = (g * d1 + k_over_m * d1**2 / 2 + v0**2) / (k_over_m * d1) + d1  # v^2 < 0 beyond here
    # v^2 > 0 just below the surface (even for v0 = 0, since gravity wins there)
    return brentq(lambda s: float(speed_squared(s, v0, k_over_m, d1, g)), 1e-12 * d1, hi, xtol=1e-12)


def friction_form(depth, d0: float, d1: float, g: float):
    """F(z)/m of the form F/(m g) = 1 + [3 (z/d0)^2 - 1] exp(-2|z|/d1), which gives d = (d0^2 H)^(1/3)."""
    s = np.abs(np.asarray(depth, dtype=float))
    return g * (1 + (3 * (s / d0) ** 2 - 1) * np.exp(-2 * s / d1))


def integrate(v0: float, k_over_m: float, d1: float, dt: float, g: float,
              rest_time: float = 0.02) -> dict[str, np.ndarray]:
    """Trajectory of Eq. (1) sampled every dt from first contact: t, z, v, a (SI units).

    After stoppage the projectile stays at rest (a = 0), as in the paper.
    """
    def rhs(t, y):
        z, v = y
        return [v, -g + k_over_m * abs(z) + v**2 / d1]

    def stopped(t, y):
        return y[1]  # v rises through 0 at stoppage
    stopped.terminal, stopped.direction = True, 1

    d = final_depth(v0, k_over_m, d1, g)
    t_max = 20 * math.sqrt(max(d, 1e-6) / g) + 1.0
    sol = solve_ivp(rhs, (0.0, t_max), [0.0, -v0 - 1e-9], events=stopped, dense_output=True,
                    rtol=1e-10, atol=1e-12, max_step=dt)
    t_stop = float(sol.t_events[0][0]) if len(sol.t_events[0]) else float(sol.t[-1])
    t = np.arange(0.0, t_stop + rest_time, dt)
    moving = t < t_stop
    z, v = np.where(moving, sol.sol(np.minimum(t, t_stop)), sol.sol(t_stop)[:, None])
    v = np.where(moving, v, 0.0)
    a = np.where(moving, -g + k_over_m * np.abs(z) + v**2 / d1, 0.0)
    return {"t": t, "z": z, "v": v, "a": a, "t_stop": t_stop, "final_depth": -float(z[-1])}
