"""Every quick-experiment script runs with --quick, as a user would start it, and says what it wrote."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import EXPERIMENTS, STUDIES

SCRIPTS = sorted(p for p in EXPERIMENTS.glob("*.py") if not p.name.startswith("_"))


def test_there_are_quick_experiments_and_each_is_short():
    assert len(SCRIPTS) >= 5
    for path in [*SCRIPTS, *EXPERIMENTS.glob("_*.py")]:
        assert len(path.read_text().splitlines()) < 100, path.name


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_script_runs_quick(script, tmp_path, cache_dir):
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, str(script), "--quick", "--out", str(tmp_path)], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written, "wrote nothing"
    assert str(tmp_path) in proc.stdout  # it tells the user where its output is


@pytest.mark.slow
def test_drop_solver_study_pairs_a_drop_setting_on_the_same_beds(tmp_path, cache_dir):
    """The study's arms may change the drop (freezing far grains), not only the solver."""
    import csv
    import tomli_w
    from bed2d.spec import quick_config
    config = tmp_path / "quick.toml"
    config.write_text(tomli_w.dumps(quick_config().to_dict()))
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, str(STUDIES / "convergence" / "drop_solver.py"), "--config", str(config),
                           "--out", str(tmp_path / "out"), "--seeds", "1", "2", "3", "--heights", "2",
                           "--arms", "freeze_beyond_5", "rest_time_0.01", "--depths", "0.25", "0.5", "--workers", "1"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {r["arm"]: r for r in csv.DictReader((tmp_path / "out" / "drop_solver_depths_0.25_0.5.csv").open())}
    assert set(rows) == {"reference", "freeze_beyond_5", "rest_time_0.01"}
    assert rows["rest_time_0.01"]["change"] == "drop.rest_time=0.01"
    assert float(rows["reference"]["final_depth_change"]) == 0.0
    assert float(rows["reference"]["drop_wall_time_ratio"]) == 1.0
    assert "stop time change" in proc.stdout
    drops = list(csv.DictReader((tmp_path / "out" / "drop_solver_drops.csv").open()))
    assert {d["arm"] for d in drops} == {"reference", "freeze_beyond_5", "rest_time_0.01"} and len(drops) == 18
    assert {d["engine"] for d in drops} == {"pymunk"} and all(float(d["final_depth"]) > 0 for d in drops)
    # the entry transient of the same drops, arm against reference, pair by pair
    proc = subprocess.run([sys.executable, str(STUDIES / "convergence" / "entry_transient.py"), str(tmp_path / "out"),
                           "--arms", "freeze_beyond_5"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader((tmp_path / "out" / "entry_transient.csv").open()))
    assert [r["arm"] for r in rows] == ["freeze_beyond_5"] and int(rows[0]["n_pairs"]) == 3
    assert 0 < float(rows[0]["speed_ratio"]) <= 1.5 and "speed ratio" in proc.stdout


@pytest.mark.slow
def test_solver_rule_study_pairs_each_setting_on_the_same_beds_and_resumes(tmp_path, cache_dir):
    import csv
    import tomli_w
    from bed2d.spec import quick_config
    config = tmp_path / "quick.toml"
    config.write_text(tomli_w.dumps(quick_config().to_dict()))
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    script = str(STUDIES / "resolution" / "solver_rule.py")
    args = [sys.executable, script, "--config", str(config), "--out", str(tmp_path / "out"), "--seeds", "1", "2",
            "--speeds", "2", "--workers", "1", "--vary", "dt", "1e-4", "5e-5"]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    csv_path = tmp_path / "out" / "solver_rule.csv"
    ref, half = csv.DictReader(csv_path.open())
    assert float(ref["change"]) == 0.0 and ref["n_beds"] == half["n_beds"] == "2"
    assert float(half["v dt/d"]) == pytest.approx(float(ref["v dt/d"]) / 2)
    assert float(half["final_depth/D_b"]) > 0 and np.isfinite(float(half["change_se"]))
    assert "5e-05 | 60 | 2 |" in proc.stdout and str(csv_path) in proc.stdout
    # the drops at dt/2 start from the reference's very grains, and a second call computes nothing again
    beds = [sorted(np.load(f)["position"].tobytes() for f in (tmp_path / "out" / "beds" / f"dt-{dt}").glob("*.npz"))
            for dt in ("0.0001", "5e-05")]
    again = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert again.returncode == 0 and "started" not in again.stderr and csv_path.read_text().count("\n") == 3
    assert len(beds[0]) == 2 and beds[0] == beds[1]
    # iterations pair the same way, here at another dt than the beds settled with; the reference is the rule's
    its = subprocess.run([*args[:-3], "iterations", "auto", "120", "--drop-set", "solver.dt=5e-5"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert its.returncode == 0, its.stderr[-2000:]
    auto, doubled = csv.DictReader(csv_path.open())
    assert (auto["iterations"], doubled["iterations"], auto["dt"], doubled["dt"]) == ("60", "120", "5e-05", "5e-05")
    assert float(auto["final_depth/D_b"]) == float(half["final_depth/D_b"])  # the very drops of dt = 5e-5
    assert sorted(np.load(f)["position"].tobytes()
                  for f in (tmp_path / "out" / "beds" / "iterations-120").glob("*.npz")) == beds[0]
    for vary, rule in ((["dt", "1e-4"], "--vary dt 1e-4: a field of dt, iterations, then at least two values"),
                       (["iterations", "auto", "1.5"], "--vary iterations 1.5: each an integer > 0 or 'auto'"),
                       (["dt", "1e-4", "-1"], "--vary dt -1: each > 0 [s]"),
                       (["dt", "1e-4", "5e-5", "--drop-set", "bed.seed=3"],
                        "--drop-set bed.seed=3: only solver fields (solver.FIELD=VALUE)"),
                       (["dt", "1e-4", "5e-5", "--drop-set", "solver.dt"],
                        "--drop-set 'solver.dt': must look like section.field=value")):
        bad = subprocess.run([*args[:-4], "--vary", *vary], capture_output=True, text=True, env=env, timeout=60)
        assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [f"error: {rule}"]


def test_rest_time_study_cuts_each_drop_where_a_shorter_rest_ends_it(tiny_runs):
    from convergence import rest_time as module
    run = tiny_runs[0.3]
    whole, n = module.cut(run, run.config.drop.rest_time)
    assert abs(n - len(run.trajectory.t)) <= 2  # the recorded rule, to within the bias velocity's step or two
    short, m = module.cut(run, run.config.drop.rest_time / 2)
    steps = round(run.config.drop.rest_time / 2 / run.config.solver.dt)
    assert m <= n - steps + 2  # it ends at the first rest half as long: at the latest, half-way into the last
    assert np.all(np.abs(short.v[-steps:]) < run.trajectory.rest_speed)
    assert np.array_equal(short.z, run.trajectory.z[:m])  # a prefix of the same drop


def test_stop_time_in_t_c_and_v_c_does_not_see_gravity(tiny_runs):
    # the same drop in time units twice as short (4 g): in T_c and V_c the stop-time rule reads one t_stop/T_c
    import math
    from dataclasses import replace
    from types import SimpleNamespace
    from bed2d import Config
    from scaling import stop_time_units as study
    d_b, g0 = Config().projectile.diameter, Config().bed.gravity
    t_c0, v_c0 = study.default_scales()
    tr = replace(tiny_runs[0.3].trajectory, diameter=d_b, gravity=g0, a_smooth=None)
    fast = replace(tr, t=tr.t / 2, v=tr.v * 2, a=tr.a * 4, gravity=4 * g0, smoothing_time=tr.smoothing_time / 2,
                   height=tr.height, a_smooth=None)
    one, four = (study.stop_times(SimpleNamespace(trajectory=t), t_c0, v_c0) for t in (tr, fast))
    assert one[0] == one[1]  # at g0 and the default's D_b the two rules are one
    assert math.isclose(one[1], four[1], rel_tol=1e-9) and math.isclose(one[2], four[2], rel_tol=1e-9)
    assert not math.isclose(one[0], four[0], rel_tol=1e-6)  # the SI rule reads the same drop otherwise


def test_entry_transient_pairs_each_impact_point_and_errs_over_beds():
    from types import SimpleNamespace
    from convergence import entry_transient as study

    def e(ratio):
        return SimpleNamespace(speed_ratio=ratio, duration=1e-3, depth=1e-3, peak=100.0)
    # two impact points on each of two beds; the arm keeps 10 % more speed at x = 0, 30 % more at x = 0.01
    ref = {(s, x, 1.0): e(0.5) for s in (1, 2) for x in (0.0, 0.01)}
    arm = {(s, x, 1.0): e(0.5 * (1.1 if x == 0 else 1.3) + 0.001 * s) for s in (1, 2) for x in (0.0, 0.01)}
    (row,) = study.paired_changes(ref, arm)
    assert row["n_pairs"] == 4 and row["n_realizations"] == 2  # the second point is not overwritten
    assert row["speed_ratio_change"] == pytest.approx(0.203, abs=1e-3)
    assert study.verdict(0.01, 0.01) == "within 5 %"
    assert study.verdict(0.2, 0.02) == "moves"
    assert study.verdict(0.01, 0.2) == "not resolved"  # a large error never reads as converged
    assert study.verdict(0.01, float("nan")) == "not resolved"


@pytest.mark.slow
def test_engine_agreement_pairs_box2d_with_pymunk_and_the_dem_on_the_same_beds(tmp_path, cache_dir):
    import csv
    import tomli_w
    from bed2d.spec import quick_config
    config = tmp_path / "quick.toml"
    config.write_text(tomli_w.dumps(quick_config().to_dict()))
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(STUDIES / "convergence" / "drop_solver.py"), "--config", str(config),
                           "--out", str(out), "--seeds", "1", "2", "3", "--heights", "3", "--arms", "box2d",
                           "--depths", "0.25", "0.5", "--workers", "1"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    drops = list(csv.DictReader((out / "drop_solver_drops.csv").open()))
    # a DEM table whose bed2d rows are the reference's drops and whose LAMMPS goes 10 % deeper
    dem = tmp_path / "dem.csv"
    with dem.open("w") as fh:
        w = csv.writer(fh)
        w.writerow(["engine", "seed", "impact_speed", "final_depth", "stop_time", "peak_decel", "wall_time"])
        for d in (d for d in drops if d["arm"] == "reference"):
            for engine, scale in (("bed2d", 1.0), ("lammps", 1.1)):
                w.writerow([engine, d["seed"], d["impact_speed"], float(d["final_depth"]) * scale, d["stop_time"], 1, 1])
    table = tmp_path / "engines.csv"
    table.write_text("engine,arm,configuration,seed,impact_speed,final_depth,stop_time,wall_time\n"
                     "pymunk,reference,other,1,0.5,0.01,0.1,10\n")
    proc = subprocess.run([sys.executable, str(STUDIES / "engines" / "run.py"), str(out),
                           "--dem", str(dem), "--csv", str(table), "--configuration", "quick", "--depths", "0.25", "0.5"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "drops found in the reference: 9" in proc.stdout  # 3 beds x 3 speeds, checked against the DEM table
    reference = proc.stdout.split("## reference")[1].split("## box2d")[0]
    lines = [ln for ln in reference.splitlines() if ln.startswith("| ") and "v0/V_c" not in ln]
    assert len(lines) == 3
    for ln in lines[1:]:  # pymunk against itself: ratio 1; LAMMPS 10 % deeper (to the CSV's 6 digits)
        cells = [c.strip() for c in ln.strip("|").split("|")]
        assert cells[3] == "1.000 +- 0.000" and cells[6].startswith("1.100 +- 0.000"), ln
    assert "paper_entry" not in proc.stdout and "F0/(m g)" in proc.stdout and "peak_overlap/d" in proc.stdout
    assert (out / "engine_agreement.png").stat().st_size > 10_000
    rows = list(csv.DictReader(table.open()))
    assert [r["configuration"] for r in rows].count("other") == 1  # other configurations' rows are kept
    quick = [r for r in rows if r["configuration"] == "quick"]
    assert len(quick) == 18 and {r["engine"] for r in quick} == {"pymunk", "box2d"}
    again = subprocess.run([sys.executable, str(STUDIES / "engines" / "run.py"), str(out),
                            "--csv", str(table), "--configuration", "quick", "--depths", "0.25", "0.5"],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and len(list(csv.DictReader(table.open()))) == 19  # replaced, not appended
    bad = subprocess.run([sys.executable, str(STUDIES / "engines" / "run.py"), str(out),
                          "--arms", "box2d_hertz_10k"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--arms: no drops of box2d_hertz_10k" in bad.stderr


def test_the_resettle_study_finds_a_frictionless_bed_at_rest_at_the_drop_friction(cache_dir):
    # a packing made at a lower friction stays at rest at a higher one (one made above it bed2d settles
    # again: tests/test_preparation.py); a bad field exits 2 with one line
    script = STUDIES / "packing" / "resettle.py"
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, str(script), "--quick", "--set", "bed.pour_friction=0", "--seeds", "1"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    seed, bulk, _, under, _, move = proc.stdout.splitlines()[1].split(" | ")
    before, after = (float(x) for x in bulk.split(" -> "))
    assert seed == "1" and abs(after - before) < 0.005 and "not settled" not in proc.stdout
    bad = subprocess.run([sys.executable, str(script), "--set", "bed.pour_friction=-1"], capture_output=True,
                         text=True, env=env, timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "bed.pour_friction" in bad.stderr
