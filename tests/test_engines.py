"""Both engines behind one interface: the same contact law, the same beds, the same record, determinism."""

import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import bed2d
from bed2d.sim.cache import cache_key
from bed2d.sim.engine import make_engine
from bed2d.spec import ConfigError, quick_config

ENGINES = ("pymunk", "box2d")


def on(engine, cfg, **solver):
    """cfg with the drop on ``engine`` (and ``solver`` fields)."""
    return cfg.replace(solver={"engine": engine, **solver})


@pytest.mark.parametrize("engine", ENGINES)
def test_a_disk_sliding_on_the_floor_feels_the_configured_friction(engine):
    """Coulomb sliding: dv/dt = -mu g while the disk slips. Grain-floor acts with bed.wall_friction, and
    projectile-floor with projectile.friction * wall_friction / friction, in both engines' mixing rules."""
    cfg = on(engine, quick_config().replace(bed={"friction": 0.5, "wall_friction": 0.3},
                                            projectile={"friction": 0.4}))
    g, dt = cfg.bed.gravity, 1e-4
    r = cfg.bed.grain_diameter / 2
    grain = make_engine(engine, cfg.bed, cfg.solver, np.array([r]), np.array([[0.03, r]]),
                        velocity=np.array([[0.5, 0.0]]))
    projectile = make_engine(engine, cfg.bed, cfg.solver, np.zeros(0), np.zeros((0, 2)))
    projectile.add_projectile(cfg.projectile, (0.03, cfg.projectile.diameter / 2), (0.5, 0.0))
    for world, speed, mu in ((grain, lambda: grain.read_grains()["velocity"][0, 0], 0.3),
                             (projectile, lambda: projectile.projectile_state()[2], 0.4 * 0.3 / 0.5)):
        for _ in range(20):  # the contact settles in
            world.step(dt)
        v0 = speed()
        for _ in range(50):
            world.step(dt)
        assert -(speed() - v0) / (50 * dt) / g == pytest.approx(mu, rel=0.01)


@pytest.mark.parametrize("engine", ENGINES)
def test_masses_and_moments_are_the_same_in_both_engines(engine):
    cfg = on(engine, quick_config())
    r = 0.002
    world = make_engine(engine, cfg.bed, cfg.solver, np.array([r]), np.array([[0.03, 0.01]]))
    world.add_projectile(cfg.projectile, (0.03, 0.03), (0.0, 0.0))
    m = cfg.bed.grain_density * cfg.bed.thickness * math.pi * r ** 2
    if engine == "pymunk":
        body = world.grains[0]
        mass, moment = body.mass, body.moment
    else:  # Box2D measures lengths in grain diameters
        body = world._grains[0]
        mass, moment = body.mass, body.rotational_inertia() * cfg.bed.grain_diameter ** 2
    assert mass == pytest.approx(m, rel=1e-6) and moment == pytest.approx(m * r ** 2 / 2, rel=1e-6)


def test_the_same_tiny_drop_in_both_engines_records_the_same_columns(tiny, tiny_bed):
    """One bed (pymunk's pour), one drop, both engines: the record means the same, column by column."""
    cfg = tiny.replace(drop={"height": 0.1})
    ref = bed2d.drop(tiny_bed, cfg)
    fast_cfg = on("box2d", cfg, bed_engine="pymunk")
    fast = bed2d.drop(replace(tiny_bed, solver=fast_cfg.solver), fast_cfg)
    assert ref.ok and fast.ok and fast.iterations == fast_cfg.solver.substeps
    a, b = ref.summary, fast.summary
    assert b.impact_speed == pytest.approx(a.impact_speed, rel=1e-3)
    assert b.final_depth == pytest.approx(a.final_depth, rel=0.25)
    assert b.stop_time == pytest.approx(a.stop_time, rel=0.4)
    n = min(len(ref.trajectory), len(fast.trajectory), 20)  # before contact both fall freely
    assert np.allclose(fast.trajectory.z[:3], ref.trajectory.z[:3], atol=2e-6)
    assert np.allclose(fast.trajectory.t[:n], ref.trajectory.t[:n], atol=2 * cfg.solver.dt)
    assert np.isnan(fast.trajectory.f_contact).all() and np.isfinite(ref.trajectory.f_contact).all()
    assert abs(fast.trajectory.x).max() < cfg.projectile.diameter
    for run in (ref, fast):  # the deepest overlap the checks saw, in run.json [m] and in grain diameters
        assert 0 < run.peak_overlap < 0.25 * cfg.bed.min_grain_diameter
        assert run.to_json()["peak_overlap/d"] == pytest.approx(run.peak_overlap / cfg.bed.grain_diameter)


def test_box2d_pours_its_own_bed_and_either_engine_drops_into_either_bed(tiny, cache_dir):
    own = on("box2d", tiny)
    assert cache_key(own.bed, own.solver) != cache_key(tiny.bed, tiny.solver)  # the cache keys by engine
    across = on("box2d", tiny, bed_engine="pymunk")
    assert cache_key(across.bed, across.solver) == cache_key(tiny.bed, tiny.solver)  # pymunk's very bed
    bed, _ = bed2d.get_bed(own.bed, own.solver, cache_dir=cache_dir)
    assert bed.settled and abs(bed.stats["area_fraction"] - 0.8) < 0.05
    run = bed2d.drop(bed, own.replace(drop={"height": 0.05}))
    assert run.ok
    back = tiny.replace(solver={"bed_engine": "box2d"})
    run = bed2d.drop(replace(bed, solver=back.solver), back.replace(drop={"height": 0.05}))
    assert run.ok and run.iterations == back.drop_iterations


def test_box2d_is_deterministic_in_one_process_and_across_thread_counts(tiny, tiny_bed):
    cfg = on("box2d", tiny, bed_engine="pymunk").replace(drop={"height": 0.2})
    z = []
    for threads in (1, 2, 1):
        c = cfg.replace(solver={"threads": threads})
        z.append(bed2d.drop(replace(tiny_bed, solver=c.solver), c).trajectory.z)
    assert np.array_equal(z[0], z[2]) and np.array_equal(z[0], z[1])


def test_box2d_gives_the_same_drop_in_another_process(tmp_path, tiny, tiny_bed, cache_dir):
    """The CLI in a fresh interpreter writes the trajectory this process writes, byte for byte."""
    cfg = on("box2d", tiny, bed_engine="pymunk").replace(drop={"height": 0.2})
    bed2d.drop(replace(tiny_bed, solver=cfg.solver), cfg).save(tmp_path / "here")
    config = tmp_path / "tiny.toml"
    config.write_text(cfg.to_toml())
    proc = subprocess.run([sys.executable, "-m", "bed2d", "drop", "--config", str(config), "--out",
                           str(tmp_path / "there"), "--quiet", "--cache-dir", str(cache_dir)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-1000:]
    here, there = ((tmp_path / d / "trajectory.csv").read_bytes() for d in ("here", "there"))
    assert here == there and len(here.splitlines()) > 100


def test_fields_of_an_engine_no_phase_runs_on_are_refused():
    with pytest.raises(ConfigError, match=r"solver.substeps = 4: read by box2d only"):
        quick_config().replace(solver={"substeps": 4})
    with pytest.raises(ConfigError, match=r"solver.collision_slop = 0.02: read by pymunk only"):
        quick_config().replace(solver={"engine": "box2d", "collision_slop": 0.02})
    with pytest.raises(ConfigError, match=r"solver.iterations = 30: .* its sub-steps are solver.substeps"):
        quick_config().replace(solver={"engine": "box2d", "bed_engine": "pymunk", "iterations": 30})
    assert quick_config().replace(solver={"engine": "box2d", "bed_engine": "pymunk",
                                          "collision_slop": 0.02}).solver.settle_engine == "pymunk"
    with pytest.raises(ConfigError, match=r"solver.engine = 'bullet': must be 'pymunk' or 'box2d'"):
        quick_config().replace(solver={"engine": "bullet"})


def test_box2d_caps_contact_stiffness_at_an_eighth_of_the_substep_rate_and_the_spec_says_so(tiny, tiny_bed):
    """Box2D takes min(hertz, rate / 8): set above the cap a contact acts as at the cap, so the spec's
    'auto' is the cap and a stiffer value is refused (it would be silently ignored)."""
    cfg = on("box2d", tiny, bed_engine="pymunk")
    cap = cfg.solver.substeps / cfg.solver.dt / 8
    assert cfg.solver.contact_hertz_for() == pytest.approx(cap)
    with pytest.raises(ConfigError, match=r"solver.contact_hertz = 20000.0: Box2D caps .* = 10000 Hz"):
        cfg.replace(solver={"contact_hertz": 20000.0})
    assert cfg.replace(solver={"substeps": 16, "contact_hertz": 20000.0}).solver.contact_hertz_for() == 20000.0

    def fall(hertz):  # the projectile dropped onto the bed for 300 steps, the world tuned by hand
        b = tiny_bed
        engine = make_engine("box2d", b.spec, cfg.solver, b.radius, b.position, b.angle, b.velocity,
                             b.angular_velocity)
        engine.world.set_contact_tuning(hertz, cfg.solver.contact_damping_ratio,
                                        cfg.solver.contact_push_speed / b.spec.grain_diameter)
        top = b.stats["surface_height"] + cfg.projectile.diameter
        engine.add_projectile(cfg.projectile, (b.spec.width / 2, top), (0.0, -1.0))
        for _ in range(300):
            engine.step(cfg.solver.dt)
        return engine.projectile_state()

    at_cap = fall(cap)
    assert fall(2 * cap) == at_cap and fall(cap / 2) != at_cap


def test_the_contact_analysis_refuses_drops_without_contact_forces(tiny, tiny_bed):
    from bed2d.analysis import AnalysisError, drop_data
    cfg = on("box2d", tiny, bed_engine="pymunk").replace(drop={"height": 0.05})
    run = bed2d.drop(replace(tiny_bed, solver=cfg.solver), cfg)
    assert drop_data(run).final_depth > 0
    with pytest.raises(AnalysisError, match="no contact force recorded .* use 'kinematic'"):
        drop_data(run, "contact")


def test_box2d_stays_optional(tmp_path, tiny):
    """Without pyb2d3 the simulator imports and drops on pymunk; asking for box2d is one line, exit 2."""
    fake = tmp_path / "pyb2d3"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('pyb2d3 is not installed')\n")
    config = tmp_path / "tiny.toml"
    config.write_text(tiny.to_toml())
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "BED2D_CACHE_DIR": str(tmp_path / "cache")}
    code = ("import bed2d, bed2d.sim.drop, bed2d.sim.engine; from bed2d.spec import quick_config; "
            "print(bed2d.drop(bed2d.get_bed(quick_config().bed, quick_config().solver)[0], quick_config()).status)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-1000:]
    proc = subprocess.run([sys.executable, "-m", "bed2d", "drop", "--config", str(config), "--set",
                           "solver.engine=box2d", "--out", str(tmp_path / "o"), "--quiet"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "pyb2d3 is not installed (pip install 'bed2d[box2d]')" in proc.stderr


@pytest.mark.parametrize("engine", ENGINES)
def test_every_pair_of_shapes_mixes_to_its_configured_friction(engine):
    """pymunk multiplies the two shapes' values, Box2D takes their geometric mean: each engine's shapes
    carry what makes grain-grain, grain-wall and grain-projectile act with the configured coefficients."""
    cfg = on(engine, quick_config().replace(bed={"friction": 0.6, "wall_friction": 0.3},
                                            projectile={"friction": 0.9}))
    world = make_engine(engine, cfg.bed, cfg.solver, np.array([0.002]), np.array([[0.03, 0.01]]))
    world.add_projectile(cfg.projectile, (0.03, 0.03), (0.0, 0.0))
    if engine == "pymunk":
        mix = lambda a, b: a * b  # noqa: E731
        grain, proj = world.grains[0].shapes, world.body.shapes
        wall = world.space.static_body.shapes
    else:
        mix = lambda a, b: math.sqrt(a * b)  # noqa: E731
        grain, proj = world._grains[0].shapes, world.body.shapes
        wall = None  # Box2D's static shapes are not reachable through pyb2d3; the floor test measures them
    (g,), (p,) = grain, proj
    assert mix(g.friction, g.friction) == pytest.approx(0.6, rel=1e-6)
    assert mix(g.friction, p.friction) == pytest.approx(0.9, rel=1e-6)
    if wall:
        assert all(mix(g.friction, w.friction) == pytest.approx(0.3) for w in wall)
