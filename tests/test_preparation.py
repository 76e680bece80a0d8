"""Bed preparation (bed.preparation, bed.pour_friction, the taps) and the packing measured on a bed."""

import csv
import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bed2d.sim import bed as bed_module
from bed2d.sim.bed import build_bed, packing_under
from bed2d.sim.engine import make_engine
from bed2d.sim.geometry import area_fraction, contact_numbers
from bed2d.spec import BedSpec, ConfigError
from bed2d.spec_toml import with_overrides
from conftest import STUDIES, tiny_config


def calls_to(monkeypatch, method: str) -> list:
    """The arguments of every call to ``method`` of the engines that build_bed makes from now on."""
    calls, real = [], make_engine

    def spy(*a, **k):
        world = real(*a, **k)
        original = getattr(world, method)
        setattr(world, method, lambda x: calls.append(x) or original(x))
        return world
    monkeypatch.setattr(bed_module, "make_engine", spy)
    return calls


@pytest.mark.parametrize("override, message", [
    ("bed.preparation=shake", "bed.preparation = 'shake': must be 'pour' or 'tap'"),
    ("bed.pour_friction=2.5", "bed.pour_friction = 2.5: must be in [0, 2]"),
    ("bed.pour_friction=low", "bed.pour_friction = 'low': must be 'same' or a number"),
    ("bed.taps=4", "bed.taps = 4: read by bed.preparation = 'tap' only (it is 'pour')"),
    ("bed.tap_amplitude=3", "bed.tap_amplitude = 3.0: read by bed.preparation = 'tap' only (it is 'pour')"),
])
def test_bad_preparation_fields_are_one_line_errors(override, message):
    with pytest.raises(ConfigError) as err:
        with_overrides(tiny_config(), [override])
    assert str(err.value) == message


def test_tap_fields_have_rules_of_their_own():
    with pytest.raises(ConfigError, match=r"bed.tap_amplitude = 0.0: must be > 0"):
        BedSpec(preparation="tap", tap_amplitude=0)
    with pytest.raises(ConfigError, match=r"bed.taps = 0: must be > 0"):
        BedSpec(preparation="tap", taps=0)


def test_the_pour_runs_at_pour_friction_and_the_drop_at_bed_friction(monkeypatch):
    spec = BedSpec(pour_friction=0.1)
    assert spec.preparation_spec.friction == spec.preparation_spec.wall_friction == 0.1
    assert BedSpec().preparation_spec == BedSpec()      # 'same': the pour is today's, untouched
    seen = []
    monkeypatch.setattr(bed_module, "make_engine", lambda name, s, *a, **k: seen.append(s) or make_engine(name, s, *a, **k))
    cfg = tiny_config(bed={"pour_friction": 0.1, "max_settle_time": 0.05})
    bed = build_bed(cfg.bed, cfg.solver)
    assert [s.friction for s in seen] == [0.1] and bed.spec.friction == 0.5   # the bed keeps its own spec


def test_a_pour_at_the_bed_friction_is_the_default_pour_bit_for_bit():
    cfg = tiny_config()
    plain = build_bed(cfg.bed, cfg.solver)
    same = build_bed(dataclasses.replace(cfg.bed, pour_friction=0.5), cfg.solver)
    assert np.array_equal(plain.position, same.position)


def test_lower_pour_friction_packs_denser_and_a_slow_deposition_looser():
    cfg = tiny_config()
    dense = build_bed(dataclasses.replace(cfg.bed, pour_friction=0.0), cfg.solver).stats["area_fraction"]
    loose = build_bed(dataclasses.replace(cfg.bed, pour_drag=90.0), cfg.solver).stats["area_fraction"]
    default = build_bed(cfg.bed, cfg.solver).stats["area_fraction"]
    assert dense > default + 0.01 and loose < default


def test_a_bed_made_above_the_drop_friction_is_settled_again_at_it(monkeypatch):
    cfg = tiny_config(bed={"pour_friction": 2.0})
    assert cfg.bed.settled_again and not BedSpec(pour_friction=0.1).settled_again
    assert BedSpec(pour_friction=0.5, wall_friction=0.3).settled_again   # above the walls' friction
    frictions = []
    monkeypatch.setattr(bed_module, "make_engine",
                        lambda name, s, *a, **k: frictions.append(s.friction) or make_engine(name, s, *a, **k))
    bed = build_bed(cfg.bed, cfg.solver)
    assert frictions == [2.0, 0.5] and bed.settled
    again = make_engine("pymunk", cfg.bed, cfg.solver, bed.radius, bed.position, bed.angle, settling=True)
    n_max = int(cfg.bed.max_settle_time / cfg.solver.dt)
    bed_module.settle(again, cfg.bed, cfg.solver.dt, n_max, 0.0, bed_module.Progress(None, quiet=True))
    moved = np.abs(again.read_grains()["position"] - bed.position).max()
    assert moved < 0.05 * cfg.bed.grain_diameter          # at rest at the drop's friction: it stays


@pytest.mark.parametrize("engine", ["pymunk", "box2d"])
def test_set_gravity_is_what_a_free_grain_falls_by(engine):
    if engine == "box2d":
        pytest.importorskip("pyb2d3")
    cfg = tiny_config()
    world = make_engine(engine, cfg.bed, cfg.solver, np.array([0.002]), np.array([[0.03, 0.02]]))
    world.set_gravity(-4.0)    # a tapped box's frame falling faster than g: the grain rises
    for _ in range(100):
        world.step(1e-4)
    assert world.read_grains()["velocity"][0, 1] == pytest.approx(4.0 * 0.01, rel=1e-3)


def test_a_tap_is_one_cycle_of_the_box_and_the_bed_settles_after_each(monkeypatch):
    cfg = tiny_config(bed={"preparation": "tap", "taps": 3, "tap_frequency": 50.0, "tap_amplitude": 2.0})
    gravities = calls_to(monkeypatch, "set_gravity")
    bed = build_bed(cfg.bed, cfg.solver)
    per_tap = round(1 / (50.0 * cfg.solver.dt)) + 1            # the cycle, then gravity restored
    assert len(gravities) == 3 * per_tap and gravities[-1] == cfg.bed.gravity
    g = np.array(gravities[:per_tap - 1]) / cfg.bed.gravity - 1
    assert g.max() == pytest.approx(2.0, rel=0.01) and g.min() == pytest.approx(-2.0, rel=0.01)
    assert bed.settled and bed.stats["max_grain_speed"] < cfg.bed.settle_speed


def test_area_fraction_of_known_disks():
    r = 0.001
    one = area_fraction(np.array([[0.005, 0.005]]), np.array([r]), (0.0, 0.01), (0.0, 0.01))
    assert one == pytest.approx(math.pi * r * r / 1e-4, rel=1e-9)
    half = area_fraction(np.array([[0.005, 0.005]]), np.array([r]), (0.005, 0.01), (0.0, 0.01))
    assert half == pytest.approx(math.pi * r * r / 2 / 0.5e-4, rel=1e-5)      # a disk cut by the edge
    # a square lattice of touching disks, in a window of whole cells whose edges cut disks: pi/4
    xy = np.array([(x, y) for x in np.arange(r, 0.02, 2 * r) for y in np.arange(r, 0.02, 2 * r)])
    assert area_fraction(xy, np.full(len(xy), r), (0.002, 0.018), (0.003, 0.017)) == pytest.approx(math.pi / 4, rel=1e-5)
    assert math.isnan(area_fraction(xy, np.full(len(xy), r), (0.01, 0.01), (0.0, 0.01)))


def test_contacts_count_touching_disks_only():
    r = np.full(4, 0.001)
    xy = np.array([[0.0, 0.0], [0.002, 0.0], [0.004, 0.0], [0.0105, 0.0]])  # a row of 3 and one apart
    assert contact_numbers(xy, r, 1e-6).tolist() == [1, 2, 1, 0]


def test_the_packing_under_the_impact_point_and_its_profile(tiny, tiny_bed):
    s = tiny_bed.stats
    assert 3 < s["coordination"] < 5 and 0 <= s["rattler_fraction"] < 0.1
    p = packing_under(tiny_bed, tiny.bed.width / 2, tiny.projectile.diameter)
    profile = p["packing_profile"]
    assert 0.7 < p["packing_fraction"] < 0.9 and p["packing_window"] == {"half_width/D_b": 3.0, "depth/D_b": [0.25, 2.25]}
    assert np.allclose(np.diff(profile["depth/D_b"]), 0.25) and len(profile["area_fraction"]) == len(profile["depth/D_b"])
    # the window's fraction is the mean of the profile's bins it covers (equal bins), to sampling error
    inside = [f for z, f in zip(profile["depth/D_b"], profile["area_fraction"]) if 0.25 < z < 2.25]
    assert p["packing_fraction"] == pytest.approx(np.mean(inside), abs=0.01)


def test_a_run_and_the_bed_command_report_the_packing(tiny_runs, tmp_path, cache_dir):
    run = next(iter(tiny_runs.values()))
    saved = json.loads((run.save(tmp_path / "run") / "run.json").read_text())["bed"]
    assert 0.7 < saved["packing_fraction"] < 0.9 and "coordination" in saved and "packing_profile" in saved
    out = subprocess.run([sys.executable, "-m", "bed2d", "bed", "--set", "bed.grain_diameter=0.004",
                          "--set", "bed.width=0.06", "--set", "bed.fill_depth=0.03", "--set", "projectile.diameter=0.012",
                          "--set", "bed.max_settle_time=1.5"],
                         capture_output=True, text=True, env={**os.environ, "BED2D_CACHE_DIR": str(cache_dir)})
    assert out.returncode == 0, out.stderr
    assert "under the impact" in out.stdout and "coordination" in out.stdout and "rattlers" in out.stdout


def test_a_packing_target_is_reached_by_the_pour_friction_and_the_search_is_kept(tmp_path, monkeypatch):
    from bed2d.sim import packing
    from bed2d.sim.cache import get_bed
    cfg = tiny_config(bed={"packing_fraction": 0.80, "packing_tolerance": 0.005})   # a small bed: a noisy window
    with pytest.raises(ConfigError, match="not chosen yet"):
        build_bed(cfg.bed, cfg.solver)
    resolved = packing.resolve_packing(cfg, tmp_path)
    mu = resolved.bed.pour_friction
    assert 0 < mu < 2 and resolved.bed.packing_fraction == 0.80
    bed, source = get_bed(resolved.bed, resolved.solver, tmp_path)
    reached = packing_under(bed, cfg.bed.width / 2, cfg.projectile.diameter)["packing_fraction"]
    assert source == "cache" and abs(reached - 0.80) <= 0.005
    monkeypatch.setattr(packing, "get_bed", lambda *a, **k: pytest.fail("the search was not kept"))
    assert packing.resolve_packing(cfg, tmp_path) == resolved


def test_an_unreachable_packing_target_exits_2_naming_the_range(tmp_path):
    args = ["--set", "bed.grain_diameter=0.004", "--set", "bed.width=0.06", "--set", "bed.fill_depth=0.03",
            "--set", "projectile.diameter=0.012", "--set", "bed.max_settle_time=1.5", "--set", "bed.packing_fraction=0.95"]
    out = subprocess.run([sys.executable, "-m", "bed2d", "bed", *args], capture_output=True, text=True,
                         env={**os.environ, "BED2D_CACHE_DIR": str(tmp_path)})
    assert out.returncode == 2
    line = out.stderr.strip().splitlines()[-1]
    assert line.startswith("bed2d: error: bed.packing_fraction = 0.95: bed seed 1 reaches 0.")
    assert line.endswith("under the impact point (bed.pour_friction 0, to 0.5 with bed.pour_drag 90)")
    with pytest.raises(ConfigError, match="bed.preparation must be 'pour'"):
        BedSpec(packing_fraction=0.8, preparation="tap")
    with pytest.raises(ConfigError, match="bed.pour_drag = 50.0: bed.packing_fraction chooses it"):
        BedSpec(packing_fraction=0.8, pour_drag=50.0)


def test_a_sweep_reaches_the_target_on_each_bed_and_analyses_them_as_one_experiment(tmp_path):
    from bed2d.analysis.drops import experiment_of
    from bed2d.execution.sweep import run_drops
    base = tiny_config(bed={"packing_fraction": 0.80, "packing_tolerance": 0.005}, drop={"height": 0.02, "max_time": 0.05})
    configs = [base.replace(bed={"seed": s}) for s in (1, 2)]
    result = run_drops(configs, tmp_path / "sweep", workers=1, cache_dir=tmp_path / "cache")
    runs = sorted(result.runs, key=lambda r: r.config.bed.seed)
    assert [r.config.bed.seed for r in runs] == [1, 2]
    for run in runs:
        assert run.config.bed.pour_friction != "same" and run.config.bed.packing_fraction == 0.80
        assert abs(run.bed_stats["packing_fraction"] - 0.80) <= 0.005
    assert runs[0].config.bed.pour_friction != runs[1].config.bed.pour_friction   # each bed its own search
    assert experiment_of(runs[0].config) == experiment_of(runs[1].config)
    assert run_drops(configs, tmp_path / "sweep", workers=1, cache_dir=tmp_path / "cache").computed == 0


@pytest.mark.slow
def test_the_fill_depth_study_prepares_both_fills_to_one_packing(tmp_path, cache_dir):
    script = STUDIES / "convergence" / "fill_depth.py"
    proc = subprocess.run([sys.executable, str(script), "--quick", "--out", str(tmp_path)], capture_output=True,
                          text=True, env={**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader((tmp_path / "fill_depth.csv").open()))
    assert [(r["fill"], r["seed"]) for r in rows] == [("default", "1"), ("default", "2"), ("x2", "1"), ("x2", "2")]
    assert {float(r["fill_depth"]) for r in rows} == {0.03, 0.06}
    assert all(abs(float(r["packing_fraction"]) - 0.80) <= 0.01 for r in rows)   # --quick's tolerance
    assert "deep / default final depth" in proc.stdout and str(tmp_path) in proc.stdout


def test_the_packing_study_by_protocol_measures_what_each_preparation_reaches(tmp_path, cache_dir):
    script = STUDIES / "packing" / "run.py"
    proc = subprocess.run([sys.executable, str(script), "--quick", "--protocols", "default", "pour_friction-0",
                           "--seeds", "1", "2", "--out", str(tmp_path)], capture_output=True, text=True,
                          env={**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {r["preparation"]: r for r in csv.DictReader((tmp_path / "packing.csv").open())}
    assert list(rows) == ["default", "pour_friction-0"] and "searches" not in proc.stdout
    loose, dense = rows["default"], rows["pour_friction-0"]
    assert float(dense["packing_fraction"]) > float(loose["packing_fraction"]) + 0.01   # frictionless packs denser
    assert float(dense["coordination"]) > float(loose["coordination"])
    assert all(r["n_drops"] == "6" and r["n_beds"] == "2" for r in rows.values())
    drops = list(csv.DictReader((tmp_path / "packing_drops.csv").open()))
    assert len(drops) == 12 and {d["seed"] for d in drops} == {"1", "2"}
    assert "| 7 |" in (tmp_path / "packing.md").read_text() and (tmp_path / "packing.png").stat().st_size > 0
    closed = [r for r in rows.values() if r["analysis"] == "ok"]   # the closed law refitted with d1 held
    assert closed and all(float(r["held-d1 closure_out_of_sample_median"]) >= 0 for r in closed)
    table = (tmp_path / "packing.md").read_text()
    again = subprocess.run([*proc.args[:4], "default", "--seeds", "1", "2", "--out", str(tmp_path), "--merge",
                            str(tmp_path)], capture_output=True, text=True, timeout=300,
                           env={**os.environ, "BED2D_CACHE_DIR": str(cache_dir)})   # one arm again, its drops kept
    assert again.returncode == 0, again.stderr[-2000:]
    assert list(csv.DictReader((tmp_path / "packing.csv").open())) == list(rows.values())   # the other arm kept
    assert len(list(csv.DictReader((tmp_path / "packing_drops.csv").open()))) == 12
    assert (tmp_path / "packing.md").read_text().split("\n", 1)[1] == table.split("\n", 1)[1]
    bad = subprocess.run([*proc.args[:4], "default", "--merge", str(tmp_path / "none")], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.strip() == f"error: --merge {tmp_path / 'none'}: must hold packing.csv and packing_drops.csv"


@pytest.mark.slow
def test_the_impact_gif_reaches_the_target_too(tmp_path):
    from bed2d.execution.pipelines import impact_gif
    cfg = tiny_config(bed={"packing_fraction": 0.80, "packing_tolerance": 0.01}, drop={"height": 0.02, "max_time": 0.05})
    assert impact_gif(cfg, tmp_path / "impact.gif", cache_dir=tmp_path / "cache").stat().st_size > 0
    assert list((tmp_path / "cache").glob("packing-*.json"))      # the search it made is kept


def test_a_slow_deposition_settles_under_its_drag_then_again_without_it(monkeypatch):
    cfg = tiny_config()
    with pytest.raises(ConfigError, match=r"bed.pour_drag = 200.0: the grains would sink at gravity/pour_drag"):
        BedSpec(pour_drag=200.0)
    drags = calls_to(monkeypatch, "set_drag")
    slow = build_bed(dataclasses.replace(cfg.bed, pour_drag=90.0), cfg.solver)
    assert drags == [90.0, 0.0] and slow.settled   # how loose it packs: experiments/studies/packing/run.py --range
    assert slow.settle_time > build_bed(cfg.bed, cfg.solver).settle_time          # it sank slowly


@pytest.mark.parametrize("engine", ["pymunk", "box2d"])
def test_set_drag_slows_a_free_grain_exponentially(engine):
    if engine == "box2d":
        pytest.importorskip("pyb2d3")
    cfg = tiny_config()
    world = make_engine(engine, cfg.bed, cfg.solver, np.array([0.002]), np.array([[0.03, 0.02]]),
                        velocity=np.array([[0.5, 0.0]]))
    world.set_gravity(0.0)
    world.set_drag(50.0)
    for _ in range(200):
        world.step(1e-4)
    assert world.read_grains()["velocity"][0, 0] == pytest.approx(0.5 * math.exp(-50.0 * 0.02), rel=0.02)
