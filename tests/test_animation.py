from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from bed2d.output.animation import AnimationOptions, render_gif
from bed2d.sim.drop import record_frames
from bed2d.sim.projectile import projectile_mass
from bed2d.spec import G


@pytest.fixture(scope="module")
def animated(tiny, tiny_bed, tmp_path_factory):
    cfg = tiny.replace(drop={"height": 0.1})
    run, frames = record_frames(tiny_bed, cfg, interval=0.004)
    path = tmp_path_factory.mktemp("gif") / "impact.gif"
    s = run.summary
    info = render_gif(frames, path, s.stop_time, s.final_depth, AnimationOptions(pixels=300))
    return run, frames, path, info


def test_gif_opens_with_expected_frames_and_size(animated):
    run, frames, path, info = animated
    with Image.open(path) as im:
        assert im.n_frames == info["frames"] == len(info["frame_indices"]) > 5
        assert im.size == info["size_px"] and im.size[0] == 300
    assert path.stat().st_size < 5e6
    assert 2.0 < info["duration_s"] < 10.0


def test_frames_follow_the_trajectory(animated):
    run, frames, _, _ = animated
    traj = run.trajectory
    for k in (0, len(frames) // 2, len(frames) - 1):
        t = frames.time[k] - frames.t_contact
        z = frames.projectile[k][1] - frames.projectile_radius - frames.surface
        i = int(np.argmin(np.abs(traj.t - t)))
        assert abs(traj.t[i] - t) < 1e-9 and abs(traj.z[i] - z) < 1e-9


def test_a_frame_shows_the_projectile_where_it_is(animated):
    run, frames, path, info = animated
    x0, x1, y0, y1 = info["view_box"]
    w, h = info["size_px"]
    with Image.open(path) as im:
        for n in (1, info["frames"] // 2):
            im.seek(n)
            rgb = np.asarray(im.convert("RGB")).astype(int)
            px, py = frames.projectile[info["frame_indices"][n]]
            col, row = int((px - x0) / (x1 - x0) * w), int((y1 - py) / (y1 - y0) * h)
            r, g, b = rgb[row, col]
            assert r > 150 and g < 80 and b < 80, (n, rgb[row, col])


def test_frame_recording_is_only_at_the_interval(animated):
    run, frames, _, _ = animated
    assert np.allclose(np.diff(frames.time), 0.004)


def test_the_force_chains_floor_is_the_weight_under_the_bed_gravity(tiny, tiny_bed):
    # the GIF's brightness floor: m g with the bed's g, never Earth's (a few steps: the bed need not settle)
    cfg = tiny.replace(bed={"gravity": 2 * G}, drop={"height": 0.01, "max_time": 0.004})
    _, frames = record_frames(replace(tiny_bed, spec=cfg.bed), cfg, interval=0.002)
    assert frames.projectile_weight == pytest.approx(2 * G * projectile_mass(cfg.bed, cfg.projectile))
