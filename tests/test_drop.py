import json
import math
import subprocess
import sys

import numpy as np
import pytest

from bed2d.sim.drop import RestTest, drop
from bed2d.record import Run
from bed2d.spec import G
from bed2d.record.trajectory import COLUMNS


def test_the_rest_test_starts_at_first_contact_and_needs_rest_time_without_a_break():
    from bed2d.spec import DropSpec
    rest = RestTest.for_drop(DropSpec(rest_speed=0.01, rest_time=0.003), 1e-3)
    assert rest.needed == 3
    # slow in the air does not count; z < 0 at the 3rd check is the contact, t = 0 the 2nd check's time
    checks = [(0.01, 0.0), (0.0, 0.0), (-1e-4, 0.5), (-2e-4, 0.0), (-2e-4, 0.0), (-2e-4, 0.2),
              (-2e-4, 0.0), (-2e-4, 0.0)]
    assert not any(rest.update(z, v) for z, v in checks)   # a fast check breaks the run of slow ones
    assert rest.contact == 3 and rest.contact_time(1e-3) == pytest.approx(2e-3)
    assert rest.update(-2e-4, 0.0)                          # the third slow check in a row
    assert RestTest(0.01, 1).contact_time(1e-3) == 0.0      # never touched: the record keeps release as t = 0


def test_derived_values(tiny_runs, tiny):
    run = tiny_runs[0.05]
    s = run.summary
    assert run.ok
    assert math.isclose(s.impact_speed, math.sqrt(2 * G * 0.05))
    assert abs(s.measured_impact_speed - s.impact_speed) < 0.01 * s.impact_speed
    assert 0 < s.final_depth < tiny.bed.fill_depth
    assert 0 < s.stop_time < run.trajectory.t[-1]
    assert s.peak_decel > G
    assert math.isfinite(s.accel_jump)
    traj = run.trajectory
    # t = 0 at first contact: no contact force before, some right after
    assert np.all(traj.f_contact[traj.t < 0] == 0)
    assert np.any(traj.f_contact[(traj.t >= 0) & (traj.t < 5e-4)] > 0)
    assert abs(traj.z[np.argmin(np.abs(traj.t))]) < 1e-3


@pytest.mark.parametrize("height", [0.05, 0.3])
def test_contact_force_matches_kinematics(tiny_runs, height):
    # In a sequential-impulse solver the velocity change is gravity plus contact impulses,
    # so the two measures agree to round-off on nearly every step. On a few steps in a
    # thousand pymunk reports more impulse than the velocity shows (seen here, not explained;
    # at 60 iterations one such step of 0.05 m carries 1.5 % of m v0, at 15 iterations 0.14 %).
    traj = tiny_runs[height].trajectory
    diff = traj.f_contact / traj.mass - G - traj.a
    agree = np.abs(diff) < 1e-6 * np.abs(traj.a).max()
    assert agree.mean() > 0.99, f"only {agree.mean():.1%} of steps agree"
    # the momentum the two measures give over the whole drop: within 2 % of m v0
    assert abs(diff.sum() * traj.dt) < 0.02 * max(math.sqrt(2 * G * height), 0.1)


def test_final_depth_grows_with_height(tiny_runs):
    depths = [tiny_runs[h].summary.final_depth for h in (0.0, 0.05, 0.3)]
    assert depths[0] < depths[1] < depths[2], depths


def test_file_round_trip(tiny_runs, tmp_path):
    run = tiny_runs[0.05]
    run.save(tmp_path)
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["t", "z", "v", "a", "a_smooth", "f_contact"] and tuple(header) == COLUMNS
    meta = json.loads((tmp_path / "run.json").read_text())
    for key in ("impact_speed", "final_depth", "stop_time", "accel_jump", "peak_decel", "dimensionless",
                "config", "units", "seed", "versions", "wall_time"):
        assert key in meta
    assert set(meta["dimensionless"]) >= {"final_depth/D_b", "stop_time/T_c", "impact_speed/V_c"}
    assert meta["versions"]["pymunk"].startswith("7.")
    back = Run.load(tmp_path)
    assert back.config == run.config
    np.testing.assert_allclose(back.trajectory.z, run.trajectory.z, rtol=1e-9)
    assert math.isclose(back.summary.final_depth, run.summary.final_depth, rel_tol=1e-6)


def test_same_seed_same_trajectory(tiny_bed, tiny, tiny_runs):
    again = drop(tiny_bed, tiny.replace(drop={"height": 0.05}))
    first = tiny_runs[0.05].trajectory
    for col in ("t", "z", "v", "a", "f_contact", "x"):
        np.testing.assert_array_equal(getattr(again.trajectory, col), getattr(first, col))


DETERMINISM_SCRIPT = """
import hashlib, sys
from bed2d.sim.cache import get_bed
from bed2d.sim.drop import RestTest, drop
sys.path.insert(0, sys.argv[2])
from conftest import tiny_config
cfg = tiny_config(drop={"height": 0.05, "max_time": 0.05})
bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=sys.argv[1])
t = drop(bed, cfg).trajectory
print(hashlib.sha256(b"".join(getattr(t, c).tobytes() for c in ("z", "v", "a"))).hexdigest())
"""


def test_identical_across_processes(tmp_path, cache_dir):
    tests_dir = str(__import__("pathlib").Path(__file__).parent)
    digests = {subprocess.run([sys.executable, "-c", DETERMINISM_SCRIPT, str(c), tests_dir], check=True,
                              capture_output=True, text=True).stdout.strip()
               for c in (cache_dir, tmp_path / "fresh")}  # one from the cache, one freshly settled
    assert len(digests) == 1, digests


def test_failure_is_reported_with_partial_data(tiny_bed, tiny):
    # far too few iterations and a huge step: the projectile ploughs through the bed
    from bed2d.sim.bed import Bed
    from dataclasses import replace
    bad = tiny.replace(solver={"dt": 2e-3, "iterations": 1}, drop={"height": 2.0})
    bed = replace(tiny_bed, solver=bad.solver)
    run = drop(bed, bad)
    assert run.status.startswith("failed: ")
    assert len(run.trajectory) > 0


def test_removed_floor_is_reported(tiny_bed, tiny, monkeypatch):
    import bed2d.sim.drop as drop_module
    import bed2d.sim.world as world
    real = world.make_space

    def without_floor(bed, solver, iterations=None):
        space = real(bed, solver, iterations)
        floor = min(space.static_body.shapes, key=lambda s: s.a.y + s.b.y)
        space.remove(floor)
        return space

    monkeypatch.setattr(world, "make_space", without_floor)
    run = drop_module.drop(tiny_bed, tiny.replace(drop={"height": 0.05}))
    assert run.status.startswith("failed: ") and ("left the container" in run.status or "floor" in run.status)
    assert len(run.trajectory) > 0


def test_deep_overlap_is_reported(tiny_bed, tiny, monkeypatch):
    import bed2d.sim.drop as drop_module
    monkeypatch.setattr(drop_module, "MAX_OVERLAP_FRACTION", 1e-6)
    run = drop_module.drop(tiny_bed, tiny.replace(drop={"height": 0.05}))
    assert "overlap" in run.status and "at step" in run.status


class _Kick:
    """A writer that puts the projectile somewhere impossible at step 5."""

    period = 5

    def __init__(self, position):
        self.position = position

    def __call__(self, state):
        state.engine.body.position = self.position(state)  # the pymunk engine's projectile body


@pytest.mark.parametrize("position, reason", [
    (lambda s: (float("nan"), float("nan")), "not finite"),
    (lambda s: (-0.05, s.engine.body.position.y), "side wall"),
    (lambda s: (s.engine.body.position.x, -0.05), "floor"),
])
def test_projectile_detectors(tiny_bed, tiny, position, reason):
    run = drop(tiny_bed, tiny.replace(drop={"height": 0.05}), writers=[_Kick(position)])
    assert run.status.startswith("failed: ") and reason in run.status and "step 5" in run.status
    assert len(run.trajectory) == 5
    assert Run(config=run.config, trajectory=run.trajectory).to_json()["partial"] is True


def test_far_grains_freeze_and_thaw(tiny_bed, tiny):
    import pymunk
    from bed2d.sim.drop import FarGrainFreezer
    from bed2d.sim.engine import make_engine
    engine = make_engine("pymunk", tiny.bed, tiny.solver, tiny_bed.radius, tiny_bed.position)
    engine.add_projectile(tiny.projectile, (0.005, 0.05), (0.0, 0.0))
    grains, body = engine.grains, engine.body
    freezer = FarGrainFreezer(engine, reach=0.02, slow=1.0)
    masses = [(g.mass, g.moment) for g in grains]  # before freezing, as add_grains made them
    freezer.update(engine.read_grains(), depth=0.0)
    far = np.hypot(tiny_bed.position[:, 0] - 0.005, tiny_bed.position[:, 1] - 0.05) > 0.02
    assert freezer.n_frozen == far.sum() > 0
    assert all((g.body_type == pymunk.Body.KINEMATIC) == f for g, f in zip(grains, far))
    body.position = (tiny.bed.width - 0.005, 0.05)  # the projectile moves away: the other side thaws
    freezer.update(engine.read_grains(), depth=0.0)
    thawed = 0
    for g, f, was, m in zip(grains, freezer.frozen, far, masses):
        assert (g.body_type == pymunk.Body.KINEMATIC) == f
        if was and not f:  # frozen, then thawed: its own mass and moment back
            assert (g.mass, g.moment) == m
            thawed += 1
    assert thawed > 0
    engine.step(tiny.solver.dt)
    assert all(np.isfinite(g.position.x) for g in grains)


def test_drop_with_frozen_far_grains_is_deterministic(tiny_bed, tiny):
    cfg = tiny.replace(drop={"height": 0.1, "freeze_beyond": 0.5})
    a, b = drop(tiny_bed, cfg), drop(tiny_bed, cfg)
    assert a.ok and np.array_equal(a.trajectory.z, b.trajectory.z)
    assert a.frozen_grains > tiny_bed.n_grains / 4  # the lever acts in a real drop, and run.json says so
    # a reach beyond the box freezes nothing and leaves the drop exactly as it is without the lever
    # (how far freezing moves the final depth is a benchmark on the default bed, bench.py --levers:
    # on this 5-D_b box it moves it by 4-29 % even at 2 D_b)
    far = drop(tiny_bed, cfg.replace(drop={"freeze_beyond": 10.0}))
    assert far.frozen_grains == 0
    assert np.array_equal(far.trajectory.z, drop(tiny_bed, cfg.replace(drop={"freeze_beyond": 0.0})).trajectory.z)


def test_run_json_records_the_iterations_the_drop_ran(tiny_runs, tmp_path):
    meta = json.loads(tiny_runs[0.05].save(tmp_path / "tiny").joinpath("run.json").read_text())
    assert meta["config"]["solver"]["iterations"] == "auto" and meta["iterations"] == 60


@pytest.mark.slow
def test_a_pile_twice_as_deep_drops_with_twice_the_iterations(tmp_path):
    from bed2d.sim.cache import get_bed
    from bed2d.spec import Config
    # 72 grain layers of 2 mm grains, as the default's 36 doubled, in a narrow box to keep it small
    cfg = Config().replace(bed={"width": 0.024, "fill_depth": 0.144, "max_settle_time": 1.5},
                           projectile={"diameter": 0.008}, drop={"height": 0.02, "max_time": 0.02})
    bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=tmp_path)
    run = drop(bed, cfg)
    assert run.iterations == 2 * Config().drop_iterations == 120
    assert json.loads(run.save(tmp_path / "run").joinpath("run.json").read_text())["iterations"] == 120


def test_gravity_is_a_setting_of_the_whole_experiment(tiny, cache_dir, tmp_path):
    """bed.gravity: the bed settles, the projectile falls and the record is read under it."""
    from bed2d.sim.cache import get_bed
    g = G / 2
    cfg = tiny.replace(bed={"gravity": g}, drop={"height": 0.05})
    bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir)
    run = drop(bed, cfg)
    traj, s = run.trajectory, run.summary
    assert run.ok and traj.gravity == g
    assert math.isclose(s.impact_speed, math.sqrt(2 * g * 0.05))
    assert abs(s.measured_impact_speed - s.impact_speed) < 0.01 * s.impact_speed
    diff = traj.f_contact / traj.mass - g - traj.a  # the space's gravity is the configured one
    assert (np.abs(diff) < 1e-6 * np.abs(traj.a).max()).mean() > 0.99
    d = cfg.projectile.diameter
    assert s.dimensionless()["impact_speed/V_c"] == pytest.approx(s.impact_speed / math.sqrt(g * d))
    back = Run.load(run.save(tmp_path / "half_g"))
    assert back.trajectory.gravity == g and json.loads((tmp_path / "half_g" / "run.json").read_text())["scales"]["g"] == g
