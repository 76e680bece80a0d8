"""The driven intruder: constant speed whatever the bed pushes, the force it feels recorded, bad input refused,
and the force map that reads F(z, v) over beds (bed2d.analysis.intrusion)."""

import csv
import importlib
import json
import math

import numpy as np
import pytest
from PIL import Image

from bed2d.analysis import AnalysisError, drop_data
from bed2d.analysis.intrusion import (IntrusionRecord, drag_coefficients, force_map, intrusion_records,
                                      quasi_static_slope)
from bed2d.cli import main
from bed2d.record import Run
from bed2d.sim.drop import drop
from conftest import tiny_config

DRIVE = {"drive": "constant_speed", "drive_speed": 0.4, "drive_depth": 0.012}


@pytest.fixture(scope="module")
def driven(tiny, tiny_bed):
    return drop(tiny_bed, tiny.replace(drop=DRIVE))


def test_the_driven_intruder_keeps_its_speed_to_its_depth_and_feels_the_bed(driven):
    traj = driven.trajectory
    assert driven.ok and np.all(traj.v == pytest.approx(-0.4))    # whatever the bed pushes
    assert np.all(traj.a == pytest.approx(0.0, abs=1e-9))
    assert 0.012 * (1 - 1e-9) <= -traj.z[-1] <= 0.012 + 0.4 * tiny_config().solver.dt * 1.01   # stops at its depth
    inside = traj.t > 0
    assert np.all(np.diff(traj.z) < 0) and traj.f_contact[inside].mean() > 0      # the bed resists, upward
    assert np.isfinite(traj.f_x).all() and np.isfinite(traj.torque).all()
    assert driven.summary.impact_speed == pytest.approx(0.4)    # the speed at contact is the drive's
    assert traj.f_contact[~inside].max() == 0   # nothing touches it above the surface


def test_a_frictionless_disk_feels_no_torque_and_a_frictional_one_does(tiny, tiny_bed):
    """Every normal force on a disk points through its centre: only friction turns it."""
    smooth = drop(tiny_bed, tiny.replace(drop=DRIVE, projectile={"friction": 0.0})).trajectory
    rough = drop(tiny_bed, tiny.replace(drop=DRIVE, projectile={"friction": 1.0})).trajectory
    r = tiny.projectile.diameter / 2
    assert np.abs(smooth.torque).max() < 1e-9 * r * np.abs(smooth.f_contact).max()
    assert np.abs(smooth.f_x).max() > 0   # the sideways push is there, only without a lever arm
    assert np.abs(rough.torque).max() > 1e-3 * r * np.abs(rough.f_contact).max()


def test_a_driven_run_is_saved_and_read_back_with_its_drive_and_force_columns(driven, tmp_path):
    driven.save(tmp_path)
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["f_x", "torque"]
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["drive"] == {"drive": "constant_speed", "speed": 0.4, "depth": 0.012,
                             "units": {"speed": "m/s", "depth": "m"}}
    assert meta["units"]["trajectory"]["torque"] == "N m"
    back = Run.load(tmp_path)
    for name in ("torque", "f_x", "f_contact"):   # to trajectory.csv's 10 digits
        np.testing.assert_allclose(getattr(back.trajectory, name), getattr(driven.trajectory, name), rtol=1e-9, atol=1e-15)
    with pytest.raises(AnalysisError, match="driven run has no free fall"):
        drop_data(back)


def test_the_far_grain_freezer_works_for_a_driven_intruder(tiny, tiny_bed):
    run = drop(tiny_bed, tiny.replace(drop={**DRIVE, "freeze_beyond": 1.0}))
    assert run.ok and run.frozen_grains > 0


def test_intrude_writes_the_force_and_bad_input_is_one_line(tiny_toml_path, tmp_path, cache_dir, capsys):
    common = ["--config", str(tiny_toml_path), "--cache-dir", str(cache_dir), "--quiet"]
    out = tmp_path / "run"
    gif = tmp_path / "intrusion.gif"
    assert main(["intrude", "--speed", "0.5", "--depth", "0.01", "--out", str(out), "--gif", str(gif), *common]) == 0
    printed = capsys.readouterr().out
    assert "intrusion at 0.5 m/s to 0.01 m: ok" in printed and "mean force" in printed
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert {float(r["v"]) for r in rows} == {-0.5} and "torque" in rows[0]
    with Image.open(gif) as im:
        assert im.n_frames > 3
    for args, message in ((["--speed", "-0.5", "--depth", "0.03"], "drop.drive_speed = -0.5: must be > 0"),
                          (["--speed", "0.5", "--depth", "0"], "drop.drive_depth = 0.0: must be > 0"),
                          (["--speed", "0.5", "--depth", "0.03", "--set", "solver.engine=box2d"],
                           "drop.drive = 'constant_speed': needs solver.engine = 'pymunk'")):
        assert main(["intrude", *args, "--out", str(tmp_path / "bad"), *common]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err
    assert main(["drop", "--set", "drop.drive_speed=0.5", "--out", str(tmp_path / "bad"), *common]) == 2
    assert "read only with drop.drive = 'constant_speed'" in capsys.readouterr().err


@pytest.fixture
def tiny_toml_path(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_config().to_toml())
    return path


def test_a_sweep_over_the_drive_speed_runs_each_speed_once_and_resumes(tmp_path, cache_dir):
    from bed2d.execution.sweep import SweepSpec, run_sweep
    base = tiny_config(drop={**DRIVE, "drive_depth": 0.006})
    spec = SweepSpec(seeds=(1, 2), speeds=8, axes={"drop.drive_speed": (0.3, 0.9)})
    first = run_sweep(base, spec, tmp_path, workers=1, cache_dir=cache_dir)
    assert first.computed == 4 and not first.failed   # 2 seeds x 2 speeds: no heights for a driven run
    assert sorted({r.config.drop.drive_speed for r in first.runs}) == [0.3, 0.9]
    again = run_sweep(base, spec, tmp_path, workers=1, cache_dir=cache_dir)
    assert (again.computed, again.reused) == (0, 4)
    fmap = force_map(intrusion_records(again.runs), bin_width=0.003)
    assert list(fmap.speeds) == [0.3, 0.9] and (fmap.n_beds == 2).all() and np.isfinite(fmap.force_se).all()


def synthetic(law, speeds=(0.05, 0.4, 0.8, 1.2), seeds=(1, 2, 3, 4), noise=0.0, per_bed=1):
    """Records of a force law F(z, v) on a 0.1 mm depth grid to 3 cm, each bed offset by its own noise."""
    z = (np.arange(300) + 0.5) * 1e-4
    rng = np.random.default_rng(0)
    return [IntrusionRecord(speed=v, seed=s, depth=z, force=law(z, v) * (1 + noise * rng.standard_normal()),
                            diameter=0.01, mass=0.05, areal_density=5.0)
            for v in speeds for s in seeds for _ in range(per_bed)]


def test_the_map_recovers_the_friction_slope_and_one_drag_coefficient():
    recs = synthetic(lambda z, v: 40.0 * z + 0.2 + 1.5 * v**2)
    fmap = force_map(recs, bin_width=0.0025)
    assert fmap.force.shape == (4, 11) and (fmap.n_beds == 4).all()   # whole bins of the 2.995 cm reached
    slope = quasi_static_slope(fmap, surface=0.01)
    assert slope.slope == pytest.approx(40.0) and slope.intercept == pytest.approx(0.2 + 1.5 * 0.05**2)
    assert slope.k_over_m(0.05)[0] == pytest.approx(800.0) and slope.n_points == 7
    fit = drag_coefficients(fmap)
    np.testing.assert_allclose(fit.coefficient, 1.5)
    np.testing.assert_allclose(fit.exponent, 2.0, atol=0.05)   # the excess over the slowest speed ~ v^2
    assert fit.joint == pytest.approx(1.5) and fit.drag_length == pytest.approx(0.05 / 1.5)
    assert fit.C == pytest.approx(1.5 / (5.0 * 0.01))


def test_the_map_errs_over_bed_realizations_and_a_bed_counts_once():
    noisy = synthetic(lambda z, v: 40.0 * z + 1.5 * v**2, noise=0.1)
    fmap = force_map(noisy, bin_width=0.005)
    assert np.all(fmap.force_se > 0)
    slope = quasi_static_slope(fmap, surface=0.01)
    assert abs(slope.slope - 40.0) < 4 * slope.slope_se   # the error holds the truth
    twice = force_map(synthetic(lambda z, v: 40.0 * z + 1.5 * v**2, noise=0.1, per_bed=2), bin_width=0.005)
    assert (twice.n_beds == 4).all()   # two runs on one bed are one realization


def test_a_drag_that_is_not_quadratic_shows_its_exponent():
    fit = drag_coefficients(force_map(synthetic(lambda z, v: 40.0 * z + 1.5 * v**1.0), bin_width=0.005))
    assert np.nanmax(np.abs(fit.exponent - 1.0)) < 0.15 and np.all(fit.exponent < 1.5)


def test_the_entry_peak_and_where_it_halves_are_read_on_bins():
    from bed2d.analysis.intrusion import entry_transients
    # a peak of 10 N at 1 mm relaxing as exp(-(z - 1 mm)/2 mm) onto 40 z: halves at 1 mm + 2 ln 2 mm (+ the rise)
    law = lambda z, v: 40.0 * z + np.where(z < 1e-3, 1e4 * z, 10.0 * np.exp(-(z - 1e-3) / 2e-3))  # noqa: E731
    (fast,) = entry_transients(synthetic(law, speeds=(1.0,), seeds=(1,)), bin_width=2e-4, window=5e-3)
    assert fast.peak_depth == pytest.approx(1.1e-3, abs=1.5e-4) and fast.peak_force == pytest.approx(10.0, rel=0.05)
    assert fast.relax_depth == pytest.approx(1e-3 + 2e-3 * math.log(2), abs=3e-4)
    assert fast.relax_time == pytest.approx(fast.relax_depth / 1.0)
    (rising,) = entry_transients(synthetic(lambda z, v: 40.0 * z, speeds=(1.0,), seeds=(1,)), 2e-4, 5e-3)
    assert math.isnan(rising.relax_depth) and rising.peak_depth > 4.5e-3   # no transient: the force only rises


def test_the_crossover_is_where_the_depth_part_overtakes_the_speed_part():
    from bed2d.analysis.intrusion import crossover_depths
    # F = 40 z + 1.5 v^2: the speed's part equals the depth's at z* = 1.5 (v^2 - v_slow^2) / 40 (minus the
    # slowest speed's own small drag in its branch)
    speeds = (0.02, 0.3, 0.6, 2.0)
    fmap = force_map(synthetic(lambda z, v: 40.0 * z + 1.5 * v**2, speeds=speeds), bin_width=5e-4)
    z = crossover_depths(fmap)
    assert math.isnan(z[0])
    for v, zc in zip(speeds[1:3], z[1:3]):
        exact = (1.5 * (v**2 - 0.02**2) - 1.5 * 0.02**2) / 40.0
        assert zc == pytest.approx(exact, abs=3e-4)
    assert math.isnan(z[3])   # 1.5 x 4 / 40 = 15 cm: beyond the map's 3 cm


def test_the_map_refuses_what_it_cannot_bin():
    with pytest.raises(ValueError, match="no driven runs"):
        force_map([], bin_width=0.001)
    with pytest.raises(ValueError, match="less than one bin"):
        force_map(synthetic(lambda z, v: z), bin_width=0.1)
    fmap = force_map(synthetic(lambda z, v: z, speeds=(0.1,)), bin_width=0.01)
    with pytest.raises(ValueError, match="at least two speeds"):
        drag_coefficients(fmap)
    with pytest.raises(ValueError, match="need 3"):
        quasi_static_slope(fmap, surface=0.02)
    assert math.isnan(fmap.force_se[0, 0]) is False


@pytest.mark.slow
def test_the_quick_intrusion_study_writes_the_map_over_beds_and_bad_input_is_one_line(tmp_path, cache_dir,
                                                                                       tiny_reproduce, monkeypatch,
                                                                                       capsys):
    import os
    import subprocess
    import sys
    from conftest import STUDIES
    script = str(STUDIES / "intrusion" / "run.py")
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, script, "--quick", "--out", str(tmp_path)], capture_output=True,
                          text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader((tmp_path / "intrusion.csv").open()))
    assert sorted({float(r["speed/V_c"]) for r in rows}) == pytest.approx([0.2, 1.0, 3.0])
    assert {r["n_beds"] for r in rows} == {"2"} and all(float(r["force [N]"]) > 0 for r in rows)
    fits = next(csv.DictReader((tmp_path / "intrusion_fits.csv").open()))
    assert float(fits["k/m [1/s^2]"]) > 0 and math.isfinite(float(fits["d1/D_b"]))
    assert (tmp_path / "intrusion.png").stat().st_size > 10_000 and "| z/D_b |" in proc.stdout
    table = (tmp_path / "intrusion.csv").read_text()
    again = subprocess.run([sys.executable, script, "--quick", "--out", str(tmp_path)], capture_output=True,
                           text=True, env=env, timeout=300)
    assert again.returncode == 0 and (tmp_path / "intrusion.csv").read_text() == table   # resumed: the same map
    # a solver field of the drive on the very same beds, paired with the runs above (in this process)
    study = importlib.import_module("intrusion.run")
    monkeypatch.setenv("BED2D_CACHE_DIR", str(cache_dir))
    assert study.main(["--quick", "--drop-set", "solver.iterations=120", "--compare", str(tmp_path),
                       "--out", str(tmp_path / "it")]) == 0
    changes = list(csv.DictReader((tmp_path / "it" / "intrusion_solver.csv").open()))
    assert [r["n_beds"] for r in changes] == ["2", "2", "2"] and changes[0]["change"] == "solver.iterations=120"
    assert all(math.isfinite(float(r["entry peak change"])) and math.isfinite(float(r["slope change"]))
               for r in changes)
    entry = list(csv.DictReader((tmp_path / "intrusion_entry.csv").open()))
    assert len(entry) == 3 and all(float(r["peak/(m g)"]) > 0 for r in entry) and "crossover time/T_c" in entry[0]
    beds = [sorted(np.load(f)["position"].tobytes() for f in folder.glob("*.npz"))
            for folder in (tmp_path / "it" / "beds", cache_dir)]
    assert set(beds[0]) <= set(beds[1])   # the arm's beds are the reference's very grains
    # the map's law from the tiny reproduce's impact speeds, on the same two beds
    assert study.main(["--quick", "--out", str(tmp_path), "--free-fall", str(tiny_reproduce.out)]) == 0
    assert study.main(["--quick", "--speeds", "1", "--drop-set", "solver.iterations=120", "--compare",
                       str(tmp_path), "--out", str(tmp_path / "it1")]) == 0   # one speed: the comparison alone
    assert [r["n_beds"] for r in csv.DictReader((tmp_path / "it1" / "intrusion_solver.csv").open())] == ["2"]
    falls = list(csv.DictReader((tmp_path / "intrusion_free_fall.csv").open()))
    assert len(falls) == 5 and {r["n_beds"] for r in falls} == {"2"}   # the 5 moving speeds of 6
    assert all(float(r["predicted/D_b"]) > 0 and float(r["final_depth/D_b"]) > 0 for r in falls)
    assert all(float(r["predicted/D_b_ci68_low"]) < float(r["predicted/D_b_ci68_high"]) for r in falls)
    capsys.readouterr()
    assert study.main(["--quick", "--out", str(tmp_path), "--free-fall", str(tmp_path / "it" / "beds")]) == 2
    assert "no free-fall drops at rest" in capsys.readouterr().err
    assert study.main(["--plan"]) == 0
    printed = capsys.readouterr().out
    assert "core-minutes" in printed and printed.count("V_c:") == 8
    for args, message in ((["--speeds", "0.5"], "--speeds 0.5: each > 0, at least two"), (["--depth", "-1"], "--depth"),
                          (["--drop-set", "bed.friction=1"], "--drop-set bed.friction=1: only solver fields"),
                          (["--compare", str(tmp_path)], "needs --drop-set")):
        assert study.main(["--plan", *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err


def test_the_map_predicts_the_free_fall_of_the_law_it_holds():
    """A map of F = k s + C' v^2 integrated from v0 gives the paper law's exact final depth (bed2d.analysis.forcelaw)."""
    from bed2d.analysis import forcelaw
    k, c2, m, g = 40.0, 1.5, 0.05, 9.81
    recs = synthetic(lambda z, v: k * z + c2 * v**2, speeds=(0.02, 0.5, 1.0, 2.0, 3.0))
    fmap = force_map(recs, bin_width=0.001)
    from bed2d.analysis.intrusion import predict_free_fall
    v0 = np.array([0.5, 1.0, 2.0])
    pred = predict_free_fall(fmap, v0, g, n_draws=0)
    exact = [forcelaw.final_depth(u, k / m, m / c2, g=g) for u in v0]
    np.testing.assert_allclose(pred.final_depth, exact, rtol=0.01)
    assert np.all(pred.stop_time > 0)
    noisy = force_map(synthetic(lambda z, v: k * z + c2 * v**2, speeds=(0.02, 0.5, 1.0, 2.0, 3.0), noise=0.05),
                      bin_width=0.002)
    lo, hi = predict_free_fall(noisy, v0, g, n_draws=30).final_depth_ci68.T
    assert np.all(lo < hi) and np.all(lo > 0)


def test_the_cost_of_a_precision_scales_the_jackknife_error_over_beds():
    import importlib
    from scipy import stats
    cost = importlib.import_module("intrusion.cost")
    x = {1: 1.0, 2: 1.2, 3: 0.9, 4: 1.1, 5: 1.05}
    from bed2d.analysis.resampling import jackknife
    value, se = jackknife(lambda beds: np.mean([x[b] for b in beds]), x)
    assert value == pytest.approx(np.mean(list(x.values())))
    assert se == pytest.approx(np.std(list(x.values()), ddof=1) / math.sqrt(5))   # the jackknife of a mean
    n = cost.beds_needed(1.0, 0.1, n_measured=4)   # 10 % on 4 beds is 20 % per bed
    assert stats.t.isf(0.025, n - 1) * 0.2 / math.sqrt(n) <= 0.1 < stats.t.isf(0.025, n - 2) * 0.2 / math.sqrt(n - 1)
    assert cost.beds_needed(1.0, 0.01, n_measured=4) == 3   # 2 % a bed: 2 beds fail only on t(1 dof) = 12.7
