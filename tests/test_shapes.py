"""Intruder shapes: their geometry, their rules, their bodies, their drops, their record and their GIF."""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pymunk
import pytest
from PIL import Image

from bed2d import shapes
from bed2d.cli import main
from bed2d.record import Run
from bed2d.sim.drop import FailureCheck, drop, record_frames
from bed2d.sim.projectile import add_projectile, projectile_mass
from bed2d.sim.world import make_space
from bed2d.spec import Config, ConfigError, ProjectileSpec, SolverSpec

W = 0.016
SHAPES = {"polygon": {"shape": "polygon", "sides": 5}, "nose": {"shape": "nose", "half_angle": 30.0},
          "plate": {"shape": "plate", "aspect": 0.25}, "ellipse": {"shape": "ellipse", "aspect": 0.5}}


@pytest.mark.parametrize("name", SHAPES)
def test_every_shape_is_w_wide_centred_on_its_centroid_and_convex(name):
    p = ProjectileSpec(**SHAPES[name])
    v = shapes.outline(p)
    assert np.ptp(v[:, 0]) == pytest.approx(W, rel=1e-12)
    assert shapes.polygon_centroid(v) == pytest.approx([0, 0], abs=1e-12)
    edge = np.roll(v, -1, axis=0) - v
    turn = edge[:, 0] * np.roll(edge[:, 1], -1) - edge[:, 1] * np.roll(edge[:, 0], -1)
    assert (turn > 0).all()   # counter-clockwise, convex: what pymunk's Poly keeps as given


def test_areas_are_the_shapes_own_and_the_ellipse_converges_with_its_vertices():
    assert shapes.area(ProjectileSpec(shape="plate", aspect=0.25)) == pytest.approx(0.25 * W * W)
    nose = ProjectileSpec(shape="nose", half_angle=30.0)
    assert shapes.area(nose) == pytest.approx(W * (W / 2 / math.tan(math.radians(30))) / 2)
    assert shapes.extent(nose, 0.0)[0] == pytest.approx(2 / 3 * W / 2 / math.tan(math.radians(30)))  # tip: 2/3 h
    exact = math.pi * (W / 2) * (0.5 * W / 2)
    errors = [abs(shapes.area(ProjectileSpec(shape="ellipse", aspect=0.5, vertices=n)) / exact - 1)
              for n in (8, 48, 192)]
    assert errors[0] > errors[1] > errors[2] and errors[1] < 0.003
    assert shapes.area(ProjectileSpec()) == pytest.approx(math.pi * W * W / 4)


def test_by_default_every_shape_has_the_disks_mass_per_width_and_by_area_its_own():
    disk = shapes.mass(ProjectileSpec(), 0.002)
    for kw in SHAPES.values():
        assert shapes.mass(ProjectileSpec(**kw), 0.002) == disk
        own = ProjectileSpec(**kw, mass="area")
        assert shapes.mass(own, 0.002) == pytest.approx(7800 * 0.002 * shapes.area(own))


def test_a_turned_square_reaches_down_by_half_its_diagonal_and_holds_what_lies_inside():
    square = ProjectileSpec(shape="plate", aspect=1.0)
    low, half = shapes.extent(square, math.radians(45))
    assert low == pytest.approx(W / math.sqrt(2)) and half == pytest.approx(W / math.sqrt(2))
    points = np.array([[0.0, 0.0], [0.0079, 0.0], [0.0081, 0.0], [0.0, -0.011]])
    assert shapes.inside(square, (0, 0), 0.0, points).tolist() == [True, True, False, False]
    assert shapes.inside(square, (0, 0), math.radians(45), points).tolist() == [True, True, True, True]
    assert shapes.inside(ProjectileSpec(), (1, 1), 0.0, points + 1).tolist() == [True, True, False, False]


@pytest.mark.parametrize("kw, needle", [
    ({"shape": "nose", "half_angle": 0}, "projectile.half_angle = 0.0: must be in (0, 90)"),
    ({"shape": "nose", "half_angle": 95}, "projectile.half_angle = 95.0: must be in (0, 90)"),
    ({"shape": "plate", "aspect": 0}, "projectile.aspect = 0.0: must be in (0, 10]"),
    ({"shape": "polygon", "sides": 2}, "projectile.sides = 2: must be >= 3"),
    ({"shape": "cone"}, "projectile.shape = 'cone': must be one of disk, polygon, nose, plate, ellipse"),
    ({"shape": "plate", "half_angle": 20}, "projectile.half_angle = 20.0: read by projectile.shape = 'nose' only"),
    ({"rotation": "locked"}, "projectile.rotation = 'locked': must be 'free' or 'fixed'")])
def test_a_bad_shape_is_a_one_line_error_naming_the_field(kw, needle):
    with pytest.raises(ConfigError) as err:
        ProjectileSpec(**kw)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_box2d_takes_polygons_of_at_most_eight_vertices():
    box2d = SolverSpec(engine="box2d")
    for kw, needle in (({"shape": "ellipse"}, "projectile.vertices = 48: solver.engine = 'box2d' takes a polygon "
                        "of at most 8 vertices"), ({"shape": "polygon", "sides": 9}, "projectile.sides = 9")):
        with pytest.raises(ConfigError, match=needle) as err:
            Config(projectile=ProjectileSpec(**kw), solver=box2d)
        assert "\n" not in str(err.value)
    for kw in ({"shape": "nose", "rotation": "fixed"}, {"shape": "polygon", "sides": 8}, {"shape": "plate"},
               {"shape": "ellipse", "vertices": 8}):
        Config(projectile=ProjectileSpec(**kw), solver=box2d)


def test_box2d_bodies_have_pymunks_mass_moment_and_angle_and_a_fixed_one_cannot_turn():
    from bed2d.sim.engine import make_engine
    cfg = Config(solver=SolverSpec(engine="box2d"))
    unit = cfg.bed.grain_diameter
    p = ProjectileSpec(shape="nose", half_angle=30.0, angle=10.0)
    world = make_engine("box2d", cfg.bed, cfg.solver, np.zeros(0), np.zeros((0, 2)))
    world.add_projectile(p, (0.1, 0.1), (0.0, 0.0))
    mass = projectile_mass(cfg.bed, p)
    assert world.body.mass == pytest.approx(mass, rel=1e-5)
    moment = pymunk.moment_for_poly(mass, [tuple(v) for v in shapes.outline(p)])
    assert world.body.rotational_inertia() * unit ** 2 == pytest.approx(moment, rel=1e-5)
    assert world.projectile_rotation()[0] == pytest.approx(math.radians(10), abs=1e-6)
    fixed = make_engine("box2d", cfg.bed, cfg.solver, np.zeros(0), np.zeros((0, 2)))
    fixed.add_projectile(ProjectileSpec(shape="plate", rotation="fixed"), (0.1, 0.1), (0.0, 0.0))
    fixed.body.angular_velocity = 5.0
    fixed.step(1e-3)
    assert fixed.projectile_rotation() == (0.0, 0.0)


def test_box2d_measures_a_grains_overlap_with_a_polygon_by_its_nearest_edge_or_vertex():
    from bed2d.sim.engine import make_engine
    cfg = Config(solver=SolverSpec(engine="box2d"))
    nose = ProjectileSpec(shape="nose", half_angle=30.0)
    tip = shapes.extent(nose, 0.0)[0]
    r = 0.001
    for grain, overlap in (((0.1, 0.1 - tip - r + 2e-4), 2e-4),    # under the tip, into it by 0.2 mm
                           ((0.1, 0.1 - tip - r - 1e-3), 0.0),     # 1 mm below it: no contact
                           ((0.1 + 0.004, 0.1 - tip), 0.0)):       # beside the tip, beyond the slanted face
        world = make_engine("box2d", cfg.bed, cfg.solver, np.array([r]), np.array([grain]))
        world.add_projectile(nose, (0.1, 0.1), (0.0, 0.0))
        assert world.max_overlap() == pytest.approx(overlap, abs=1e-7)


def test_signed_distances_to_a_polygon_match_its_edges_and_corners():
    plate = ProjectileSpec(shape="plate", aspect=0.25)   # 16 x 4 mm, centred on the origin
    points = np.array([[0.0, 0.0], [0.0, 0.003], [0.011, 0.0], [0.011, 0.005], [0.0, -0.0015]])
    expect = [-0.002, 0.001, 0.003, math.hypot(0.003, 0.003), -0.0005]
    assert shapes.distance(plate, (0.0, 0.0), 0.0, points) == pytest.approx(expect, abs=1e-12)
    turned = shapes.distance(plate, (0.0, 0.0), math.pi / 2, points[:, ::-1])   # the same points, turned with it
    assert turned == pytest.approx(expect, abs=1e-12)
    assert (shapes.inside(plate, (0.0, 0.0), 0.0, points) == (np.array(expect) < 0)).all()


def test_the_body_is_the_polygon_at_its_angle_and_a_fixed_one_cannot_turn():
    cfg = Config()
    space = make_space(cfg.bed, cfg.solver)
    p = ProjectileSpec(shape="nose", half_angle=30.0, angle=10.0)
    body = add_projectile(space, cfg.bed, p, (0.1, 0.1), (0, 0))
    (shape,) = body.shapes
    assert isinstance(shape, pymunk.Poly) and len(shape.get_vertices()) == 3
    assert body.angle == pytest.approx(math.radians(10)) and body.mass == pytest.approx(projectile_mass(cfg.bed, p))
    assert body.moment == pytest.approx(pymunk.moment_for_poly(body.mass, [tuple(v) for v in shapes.outline(p)]))
    fixed = add_projectile(space, cfg.bed, ProjectileSpec(shape="plate", rotation="fixed"), (0.2, 0.1), (0, 0))
    assert math.isinf(fixed.moment)


@pytest.fixture(scope="module")
def shape_drops(tiny, tiny_bed):
    out = {}
    for name, kw in (("disk", {}), ("nose", {"shape": "nose", "half_angle": 30.0, "rotation": "fixed"}),
                     ("plate", {"shape": "plate", "aspect": 0.25, "rotation": "fixed"}),
                     ("tilted", {"shape": "nose", "half_angle": 30.0, "angle": 5.0})):
        out[name] = drop(tiny_bed, tiny.replace(projectile=kw, drop={"height": 0.1}))
    return out


def test_a_sharper_intruder_goes_deeper_than_a_plate_at_equal_mass_per_width(shape_drops):
    assert all(r.ok for r in shape_drops.values())
    nose, plate = (shape_drops[k].summary.final_depth for k in ("nose", "plate"))
    assert nose > 1.3 * plate


def test_the_record_holds_the_angle_and_a_fixed_intruder_keeps_its_own(shape_drops, tmp_path):
    fixed, free = shape_drops["nose"].trajectory, shape_drops["tilted"].trajectory
    assert (fixed.angle == 0).all() and (fixed.omega == 0).all()
    assert free.angle[0] == pytest.approx(math.radians(5), abs=1e-3) and np.abs(free.omega).max() > 0
    assert shape_drops["tilted"].summary.rotation == pytest.approx(free.angle[-1] - free.angle[np.argmax(free.t >= 0)])
    saved = Run.load(shape_drops["tilted"].save(tmp_path / "run"))
    assert np.allclose(saved.trajectory.angle, free.angle, atol=1e-9)
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["units"]["trajectory"]["angle"] == "rad" and meta["config"]["projectile"]["shape"] == "nose"
    assert meta["units"]["rotation"] == "rad" and math.isfinite(meta["drift"])
    header = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()[0]
    assert header.endswith(",x,angle,omega,f_x,torque")


def test_box2d_drops_a_fixed_nose_deeper_than_a_fixed_plate_and_lets_a_tilted_nose_turn(tiny, tiny_bed, shape_drops):
    """The same drops as pymunk's above, on Box2D into pymunk's bed: the same order, each within a quarter."""
    from dataclasses import replace
    runs = {}
    for name, kw in (("nose", {"shape": "nose", "half_angle": 30.0, "rotation": "fixed"}),
                     ("plate", {"shape": "plate", "aspect": 0.25, "rotation": "fixed"}),
                     ("tilted", {"shape": "nose", "half_angle": 30.0, "angle": 5.0})):
        cfg = tiny.replace(projectile=kw, drop={"height": 0.1}, solver={"engine": "box2d", "bed_engine": "pymunk"})
        runs[name] = drop(replace(tiny_bed, solver=cfg.solver), cfg)
    assert all(r.ok for r in runs.values())
    depth = {k: r.summary.final_depth for k, r in runs.items()}
    assert depth["nose"] > 1.3 * depth["plate"]
    for k in depth:
        assert depth[k] == pytest.approx(shape_drops[k].summary.final_depth, rel=0.25), k
    fixed, free = runs["nose"].trajectory, runs["tilted"].trajectory
    assert (fixed.angle == 0).all() and (fixed.omega == 0).all()
    assert free.angle[0] == pytest.approx(math.radians(5), abs=1e-6) and np.abs(free.omega).max() > 0
    assert all(0 < r.peak_overlap < 0.25 * tiny.bed.min_grain_diameter for r in runs.values())


class _Engine:
    """A projectile at (0.03, 0.02), turned by 90 degrees, and one grain at ``grain``."""

    def __init__(self, grain):
        self.grain = np.array([grain], dtype=float)

    def projectile_state(self):
        return 0.03, 0.02, 0.0, 0.0

    def projectile_rotation(self):
        return math.pi / 2, 0.0

    def read_grains(self):
        return {"position": self.grain, "velocity": np.zeros_like(self.grain)}

    def max_overlap(self):
        return 0.0


def test_a_grain_inside_the_hull_fails_the_drop_and_one_beside_it_does_not(tiny_bed):
    plate = ProjectileSpec(shape="plate", aspect=0.25, diameter=0.012)   # turned upright: 3 mm wide, 12 mm tall
    assert "inside the projectile" in FailureCheck(_Engine((0.03, 0.025)), plate, tiny_bed).grains(50)
    assert FailureCheck(_Engine((0.036, 0.02)), plate, tiny_bed).grains(50) is None   # beside it, not in
    low = FailureCheck(_Engine((0.05, 0.05)), plate, tiny_bed)
    low.engine.projectile_state = lambda: (0.03, 0.004, 0.0, 0.0)   # upright: its end 2 mm under the floor
    assert "through the floor" in low.projectile(7)


def test_the_gif_draws_the_shape_as_it_turns(tiny, tiny_bed, tmp_path):
    from bed2d.output.animation import AnimationOptions, render_gif
    cfg = tiny.replace(projectile={"shape": "plate", "aspect": 0.25, "angle": 20.0}, drop={"height": 0.05})
    run, frames = record_frames(tiny_bed, cfg, interval=0.004)
    assert frames.projectile_outline.shape == (4, 2) and len(frames.projectile_angle) == len(frames)
    traj = run.trajectory   # each frame's angle is the record's at that step: the plate lands on a corner, turns
    seen = np.interp(np.array(frames.time) - frames.t_contact, traj.t, traj.angle)
    assert np.allclose(frames.projectile_angle, seen, atol=1e-9) and np.ptp(frames.projectile_angle) > 0.1
    path = tmp_path / "plate.gif"
    render_gif(frames, path, run.summary.stop_time, run.summary.final_depth, AnimationOptions(pixels=200))
    with Image.open(path) as im:
        assert im.n_frames == len(frames)


@pytest.mark.slow
def test_the_command_line_drops_a_nose_and_animates_a_plate(tmp_path):
    cfg = tmp_path / "quick.toml"
    from bed2d.spec import quick_config
    cfg.write_text(quick_config().to_toml())
    assert main(["drop", "--config", str(cfg), "--set", "projectile.shape=nose", "--set", "projectile.half_angle=30",
                 "--height", "0.2", "--out", str(tmp_path / "nose"), "--quiet", "--cache-dir", str(tmp_path)]) == 0
    assert "angle" in (tmp_path / "nose" / "trajectory.csv").read_text().splitlines()[0]
    gif = tmp_path / "plate.gif"
    assert main(["animate", "--config", str(cfg), "--set", "projectile.shape=plate", "--height", "0.1", "--out",
                 str(gif), "--quiet", "--cache-dir", str(tmp_path)]) == 0 and gif.exists()
    proc = subprocess.run([sys.executable, "-m", "bed2d", "drop", "--set", "projectile.shape=nose", "--set",
                           "projectile.half_angle=95", "--out", str(tmp_path / "bad")], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "projectile.half_angle = 95.0" in proc.stderr


from conftest import STUDIES  # noqa: E402


def test_the_shape_study_plans_every_shape_and_refuses_an_unknown_one(tmp_path):
    script = str(STUDIES / "shapes" / "run.py")
    proc = subprocess.run([sys.executable, script, "--plan", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=60)
    names = [line.split(":")[0] for line in proc.stdout.splitlines()[:-1]]
    assert proc.returncode == 0 and names[:7] == ["disk", "nose-15", "nose-30", "nose-45", "nose-60", "square", "plate"]
    assert "nose-30-free-tilt-5" in names and not any(tmp_path.iterdir())
    proc = subprocess.run([sys.executable, script, "--plan", "--settings", "cone"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--settings cone: unknown" in proc.stderr
    proc = subprocess.run([sys.executable, script, "--plan", "--merge", str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "must hold shapes.csv" in proc.stderr
    # the plan shows the pile a free nose will start in: its fixed sibling's (merged) where deeper
    rows = list(csv.DictReader((Path(__file__).parents[1] / "docs" / "shapes.csv").open()))
    rows = [{**r, "fill_depth/D_b": "9"} if r["setting"] == "nose-30" else r for r in rows]
    with (tmp_path / "shapes.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    proc = subprocess.run([sys.executable, script, "--plan", "--merge", str(tmp_path), "--settings", "nose-30-free"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "box 25.6 x 14.4 cm" in proc.stdout   # 9 W of 16 mm


@pytest.mark.slow
def test_the_quick_shape_study_fixes_or_frees_the_turn_as_asked(tmp_path, cache_dir):
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, str(STUDIES / "shapes" / "run.py"), "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert str(tmp_path) in proc.stdout and (tmp_path / "shapes.png").exists()
    rows = {r["setting"]: r for r in csv.DictReader((tmp_path / "shapes.csv").open())}
    assert list(rows) == ["disk", "nose-30", "plate", "nose-30-free-tilt-5"]
    assert all(int(r["n_drops"]) == 6 and int(r["n_beds"]) == 2 for r in rows.values())
    assert all(float(rows[n]["rotation/deg"]) == 0 for n in ("disk", "nose-30", "plate"))   # rotation fixed
    assert float(rows["nose-30-free-tilt-5"]["rotation/deg"]) > 0 and rows["nose-30"]["half_angle"] == "30"
    assert float(rows["nose-30"]["final_depth/D_b"]) > float(rows["plate"]["final_depth/D_b"])
    assert all(math.isnan(float(rows[n]["turn_onset/W"])) for n in ("disk", "nose-30", "plate"))   # none turned
    free = rows["nose-30-free-tilt-5"]
    assert all(float(rows[n]["counterclockwise_fraction"]) == 0 for n in ("disk", "nose-30", "plate"))
    assert 0 <= float(free["counterclockwise_fraction"]) <= 1
    assert abs(float(free["signed_rotation/deg"])) <= float(free["rotation/deg"])
    assert float(free["turned_fraction"]) > 0   # and where it turned: short of where it came to rest
    assert 0 < float(free["turn_onset/final_depth"]) <= 1 and float(free["turn_onset/W"]) > 0
    # one setting again, merged into the very folder: the table comes back whole, in order and unchanged
    table = (tmp_path / "shapes.csv").read_text()
    again = subprocess.run([sys.executable, str(STUDIES / "shapes" / "run.py"), "--quick", "--settings", "nose-30",
                            "--merge", str(tmp_path), "--out", str(tmp_path)], capture_output=True, text=True,
                           env=env, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (tmp_path / "shapes.csv").read_text() == table


def test_a_free_nose_starts_in_the_pile_its_fixed_sibling_needed_where_that_is_deeper():
    from shapes.study import SETTINGS, as_deep_as_fixed, setting
    base = Config()
    free = setting(base, "nose-30-free-tilt-5", 7.0, box_rules=True)
    w = free.projectile.diameter
    deeper = [{"setting": "nose-30", "fill_depth/D_b": free.bed.fill_depth / w + 2}]
    moved = as_deep_as_fixed(free, "nose-30-free-tilt-5", deeper)
    assert math.isclose(moved.bed.fill_depth, free.bed.fill_depth + 2 * w)
    shallower = [{"setting": "nose-30", "fill_depth/D_b": free.bed.fill_depth / w - 1}]
    assert as_deep_as_fixed(free, "nose-30-free-tilt-5", shallower) == free   # the rule's, where deeper
    assert as_deep_as_fixed(free, "nose-30-free", [{**deeper[0], "setting": "nose-45"}]) == free   # not its sibling
    fixed = setting(base, "nose-30", 7.0, box_rules=True)
    assert as_deep_as_fixed(fixed, "nose-30", deeper) == fixed and "nose-30-free" in SETTINGS
