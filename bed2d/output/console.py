"""What the command line prints: one drop, one bed, a sweep's count, an analysis' headline, a GIF.

Text only; the numbers come from the run, bed, sweep or result given.
"""

from __future__ import annotations

import math

import numpy as np

from ..spec import Config


def format_gif(path, info) -> str:
    """What a written GIF holds, in one line."""
    return (f"wrote {path}: {info['frames']} frames, {info['duration_s']:.1f} s, "
            f"{info['slow_motion']:.0f}x slower than real time, {path.stat().st_size / 1e6:.2f} MB")


def headline(res) -> str:
    """d1 and k/m of an analysis, with their 68 % intervals, in one line."""
    D, (d_lo, d_hi), (k_lo, k_hi) = res.diameter, res.d1_ci68, res.k_over_m_ci68
    return (f"d1 = {res.drag_length * 1e2:.3g} cm (68 %: {d_lo * 1e2:.3g}-{d_hi * 1e2:.3g} cm), "
            f"d1/D_b = {res.drag_length / D:.3g}; k/m = {res.k_over_m:.4g} s^-2 "
            f"(68 %: {k_lo:.4g}-{k_hi:.4g}), (k/m)/(g/D_b) = {res.k_over_m * D / res.gravity:.3g}; "
            f"from {len(res.drops)} drops")


def sweep_report(sweep, seconds: float) -> str:
    """How many drops a sweep computed, reused and lost, in how long and where, in one line."""
    return (f"{sweep.computed + sweep.reused} drops ({sweep.computed} computed, {sweep.reused} reused, "
            f"{len(sweep.failed)} failed) in {seconds:.0f} s on {sweep.backend}")


def format_bed(stats: dict, source: str, cfg: Config) -> str:
    """A bed's statistics (``bed.stats``), with lengths also in grain diameters."""
    d = cfg.bed.grain_diameter
    lines = [f"bed ({source}):",
             f"  grains             {stats['n_grains']}",
             f"  area fraction      {stats['area_fraction']:.4f}  (bulk, 3 grain diameters from walls, floor and surface)",
             f"  coordination       {stats['coordination']:.2f} contacts per grain, {stats['rattler_fraction']:.1%} rattlers "
             "(bulk; fewer than 2 contacts)",
             f"  surface height     {stats['surface_height']:.5f} m  ({stats['surface_height'] / d:.1f} grain diameters)",
             f"  surface roughness  {stats['surface_roughness']:.2e} m  ({stats['surface_roughness'] / d:.2f} grain diameters, std)",
             f"  settling           {stats['settle_time']:.3f} s simulated, {stats['settle_wall_time']:.1f} s wall"
             + ("" if stats["settled"] else "  (NOT settled: max_settle_time ran out)")]
    bed = cfg.bed
    made = "pour" if bed.pour_friction == "same" else f"pour at friction {bed.pour_friction:.4g}"
    if bed.pour_drag > 0:
        made += f" under a drag of {bed.pour_drag:.3g}/s"
    if bed.preparation == "tap":
        made += f", then {bed.taps} taps of {bed.tap_amplitude:g} g at {bed.tap_frequency:g} Hz"
    if bed.packing_fraction != "none":
        made += f"  (to reach {bed.packing_fraction:g} under the impact point)"
    lines.append(f"  preparation        {made}")
    if "packing_fraction" in stats:
        half, (upper, lower) = stats["packing_window"]["half_width/D_b"], stats["packing_window"]["depth/D_b"]
        profile = stats["packing_profile"]
        lines.append(f"  under the impact   {stats['packing_fraction']:.4f}  (+-{half:g} D_b, {upper:g}-{lower:g} D_b deep)")
        lines.append("  against depth      " + "  ".join(f"{z:g}: {f:.3f}" for z, f in
                                                     zip(profile["depth/D_b"], profile["area_fraction"])) + "  (D_b: fraction)")
    if "load_wall_time" in stats:
        lines.append(f"  loaded from cache  in {stats['load_wall_time']:.3f} s wall")
    return "\n".join(lines)


def format_run(run) -> str:
    """One drop's summary with its dimensionless forms (a driven intrusion's: its force)."""
    if run.config.drop.drive != "free":
        return format_intrusion(run)
    s = run.summary
    dims = s.dimensionless()
    d = run.config.projectile.diameter
    return "\n".join([
        f"drop h = {run.config.drop.height:g} m: {run.status}",
        f"  impact speed      {s.impact_speed:.4f} m/s   (v0/sqrt(g D_b) = {dims['impact_speed/V_c']:.3f})",
        f"  final depth       {s.final_depth:.5f} m    (d/D_b = {dims['final_depth/D_b']:.3f})",
        f"  stop time         {s.stop_time:.4f} s     (t_stop/sqrt(D_b/g) = {dims['stop_time/T_c']:.3f})",
        f"  accel. jump       {s.accel_jump:.3f} m/s^2  ({dims['accel_jump/g']:.3f} g)",
        f"  peak deceleration {s.peak_decel:.2f} m/s^2  ({dims['peak_decel/g']:.2f} g)",
        f"  D_b = {d:g} m, T_c = {math.sqrt(d / run.config.bed.gravity) * 1e3:.1f} ms; {run.steps} steps in {run.wall_time:.1f} s wall",
    ])


def format_intrusion(run) -> str:
    """A driven run: its speed, the depth it reached and the force it felt (the mean below half a D_b)."""
    traj, cfg = run.trajectory, run.config
    d, g = cfg.projectile.diameter, cfg.bed.gravity
    depth = -traj.z
    inside = (traj.t >= 0) & (depth >= d / 2)
    mean = float(traj.f_contact[inside].mean()) if inside.any() else math.nan
    weight = traj.mass * g
    return "\n".join([
        f"intrusion at {cfg.drop.drive_speed:g} m/s to {cfg.drop.drive_depth:g} m: {run.status}",
        f"  speed             {cfg.drop.drive_speed:.4f} m/s   (v/sqrt(g D_b) = {cfg.drop.drive_speed / math.sqrt(g * d):.3f})",
        f"  depth reached     {float(depth[-1]):.5f} m    (z/D_b = {float(depth[-1]) / d:.3f})",
        f"  mean force        {mean:.4g} N     ({mean / weight:.3f} m g, below 0.5 D_b)",
        f"  peak force        {float(np.nanmax(traj.f_contact)):.4g} N     ({float(np.nanmax(traj.f_contact)) / weight:.2f} m g)",
        f"  D_b = {d:g} m; {run.steps} steps in {run.wall_time:.1f} s wall",
    ])
