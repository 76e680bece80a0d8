"""Animated GIF of an impact, with force chains (matplotlib draws, Pillow encodes; no pymunk).

Grains are disks coloured by size or speed; the projectile is red; each contact
is a line between the two centres whose width and brightness grow with its
normal force, as photoelastic experiments show force chains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection  # noqa: E402
from PIL import Image  # noqa: E402

from ..record.frames import DEFAULT_FRAME_INTERVAL, DEFAULT_PLAYBACK, Frames  # noqa: E402, F401
from ..shapes import rotated  # noqa: E402

PROJECTILE_COLOR = (0.85, 0.1, 0.1)


@dataclass(frozen=True)
class AnimationOptions:
    color_by: str = "size"        # "size" or "speed"
    force_chains: bool = True
    whole_bed: bool = False
    playback: float = DEFAULT_PLAYBACK  # seconds of GIF for the frames up to stop_time
    pixels: int = 480             # width of the GIF [px]

    def __post_init__(self):
        if self.color_by not in ("size", "speed"):
            raise ValueError(f"color_by = {self.color_by!r}: must be 'size' or 'speed'")
        if self.playback <= 0:
            raise ValueError(f"playback = {self.playback!r}: must be > 0")
        if not 100 <= self.pixels <= 2000:
            raise ValueError(f"pixels = {self.pixels!r}: must be in [100, 2000]")


def view_box(frames: Frames, final_depth: float, whole_bed: bool) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) [m] shown: around the impact by default, the whole bed on request; a shape taller
    than its width (a sharp nose) widens the top margin to its farthest vertex."""
    outline = frames.projectile_outline
    reach = frames.projectile_radius if outline is None else float(np.hypot(*outline.T).max())
    top = frames.surface + 2.5 * max(frames.projectile_radius, reach)
    if whole_bed:
        return 0.0, frames.width, 0.0, top
    half = 5 * frames.projectile_radius
    x0 = min(max(frames.impact_x - half, 0.0), max(frames.width - 2 * half, 0.0))
    bottom = max(0.0, frames.surface - final_depth - 4 * frames.projectile_radius)
    return x0, min(frames.width, x0 + 2 * half), bottom, top


def render_gif(frames: Frames, path: str | Path, stop_time: float, final_depth: float,
               options: AnimationOptions | None = None) -> dict:
    """Write the GIF; returns what a reader needs to check it (frame count, duration, view box, scale)."""
    opts = options or AnimationOptions()
    if len(frames) == 0:
        raise ValueError("no frames were recorded")
    x0, x1, y0, y1 = view_box(frames, final_depth, opts.whole_bed)
    aspect = (y1 - y0) / (x1 - x0)
    width_px = opts.pixels
    height_px = int(round(width_px * aspect))
    dpi = 100
    fig = plt.figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(x0, x1), ax.set_ylim(y0, y1)
    ax.set_axis_off()
    ax.set_facecolor("black")
    fig.patch.set_facecolor("black")

    t_since = np.array(frames.time) - frames.t_contact
    shown = [i for i, t in enumerate(t_since) if t <= (stop_time if math.isfinite(stop_time) else np.inf) + 0.02]
    n_play = max(1, sum(1 for i in shown if t_since[i] <= stop_time)) if math.isfinite(stop_time) else len(shown)
    frame_ms = max(20, int(round(1000 * opts.playback / n_play)))
    sim_step = float(np.median(np.diff(frames.time))) if len(frames) > 1 else 0.0
    slow_motion = (frame_ms / 1000) / sim_step if sim_step > 0 else float("nan")

    r = frames.radius
    if opts.color_by == "size":
        span = max(np.ptp(r), 1e-12)
        values = lambda i: (r - r.min()) / span
        cmap, label = plt.get_cmap("cividis"), "grain size"
    else:
        vmax = max(1e-9, 0.2 * frames.impact_speed)
        values = lambda i: np.clip(frames.speed[i] / vmax, 0, 1)
        cmap, label = plt.get_cmap("magma"), f"grain speed (0-{vmax:.2f} m/s)"
    disks = EllipseCollection(2 * r, 2 * r, np.zeros_like(r), units="xy", offsets=frames.grains[0],
                              offset_transform=ax.transData, cmap=cmap, edgecolors="none", alpha=0.45)
    disks.set_clim(0, 1)
    ax.add_collection(disks)
    # brightness relative to each frame's strongest contacts, as a photoelastic image is exposed;
    # a floor (the projectile's weight) keeps a quiet bed from lighting up
    weight = frames.projectile_weight or 0.0
    chains = LineCollection([], colors="white", zorder=3)
    if opts.force_chains:
        ax.add_collection(chains)
    outline = frames.projectile_outline
    proj = (plt.Circle((0, 0), frames.projectile_radius, color=PROJECTILE_COLOR, zorder=4) if outline is None
            else plt.Polygon(outline, closed=True, color=PROJECTILE_COLOR, zorder=4))
    ax.add_patch(proj)
    lowest = frames.projectile_radius if frames.projectile_lowest is None else frames.projectile_lowest
    ax.axhline(frames.surface, color="0.6", lw=0.6, ls="--", zorder=2)
    bar = frames.projectile_radius * 2  # one projectile diameter
    bx, by = x0 + 0.04 * (x1 - x0), y0 + 0.05 * (y1 - y0)
    ax.plot([bx, bx + 0.01], [by + 0.03 * (y1 - y0)] * 2, color="white", lw=3, zorder=5)
    ax.text(bx + 0.0105, by + 0.025 * (y1 - y0), " 1 cm", color="white", fontsize=8, zorder=5)
    ax.plot([bx, bx + bar], [by] * 2, color=PROJECTILE_COLOR, lw=3, zorder=5)
    ax.text(bx + bar, by - 0.005 * (y1 - y0), " D$_b$" if outline is None else " W", color=PROJECTILE_COLOR,
            fontsize=8, zorder=5)
    title = ax.text(0.02, 0.97, "", transform=ax.transAxes, color="white", fontsize=8, va="top", zorder=5,
                    family="monospace")
    ax.text(0.98, 0.97, f"colour: {label}" + ("\nlines: contact force" if opts.force_chains else ""),
            transform=ax.transAxes, color="0.8", fontsize=7, va="top", ha="right", zorder=5)

    images = []
    for i in shown:
        disks.set_offsets(frames.grains[i])
        disks.set_array(values(i))
        px, py = frames.projectile[i]
        if outline is None:
            proj.center = (px, py)
        else:   # the shape as it has turned
            angle = frames.projectile_angle[i] if frames.projectile_angle else 0.0
            proj.set_xy(rotated(outline, angle) + (px, py))
        if opts.force_chains:
            pos = np.vstack([frames.grains[i], [[px, py]]])
            c, f = frames.contacts[i], frames.normal_force[i]
            f_scale = max(float(np.percentile(f, 98)) if len(f) else 0.0, weight, 1e-12)
            strong = f > 0.05 * f_scale
            c, f = c[strong], f[strong]
            w = np.clip(f / f_scale, 0, 1)
            chains.set_segments(np.stack([pos[c[:, 0]], pos[c[:, 1]]], axis=1) if len(c) else [])
            chains.set_linewidths(0.4 + 3.0 * w)
            chains.set_colors(np.column_stack([np.ones(len(w)), np.ones(len(w)), 0.6 + 0.4 * w, 0.2 + 0.8 * w])
                              if len(w) else "white")
        z_cm = (py - lowest - frames.surface) * 100
        title.set_text(f"t = {t_since[i] * 1e3:6.1f} ms   ({slow_motion:.0f}x slower)\n"
                       f"v0 = {frames.impact_speed:.2f} m/s   z = {z_cm:5.2f} cm")
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3]).quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    plt.close(fig)
    durations = [frame_ms] * len(images)
    durations[-1] = max(frame_ms, 1000)  # hold the final state for a second
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True)
    return {"frames": len(images), "frame_ms": frame_ms, "duration_s": sum(durations) / 1000,
            "slow_motion": slow_motion, "view_box": (x0, x1, y0, y1), "size_px": (width_px, height_px),
            "frame_indices": shown}
