"""The DEM cross-check (experiments/studies/dem/run.py): its soft model, its bed import, its record, its tables."""

import csv
import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import STUDIES

SCRIPT = STUDIES / "dem" / "run.py"

from dem import soft_sphere  # noqa: E402
from dem.soft_sphere import SoftModel, came_to_rest, dem_record, touching_radii  # noqa: E402

from bed2d.sim.bed import Bed, with_stats  # noqa: E402
from bed2d.spec import G, Config, ConfigError, quick_config  # noqa: E402


def test_the_stiffness_gives_the_stated_overlap_and_the_step_resolves_the_contact():
    cfg = Config()
    v = 7 * math.sqrt(G * cfg.projectile.diameter)
    model = SoftModel.for_config(cfg, overlap=0.01, overlap_speed=v, stiffness=1.0, restitution=0.1)
    areal = cfg.bed.grain_density * cfg.bed.thickness
    mass = areal * math.pi * cfg.bed.grain_diameter ** 2 / 4
    # a mean grain stopped by the spring at speed v: (1/2) m v^2 = (1/2) kn overlap^2
    assert v * math.sqrt(mass / model.kn) == pytest.approx(0.01 * cfg.bed.grain_diameter)
    smallest = areal * math.pi * cfg.bed.min_grain_diameter ** 2 / 4
    assert model.dt <= math.pi * math.sqrt(smallest / 2 / model.kn) / 30
    assert model.dt * model.record_every == pytest.approx(cfg.solver.dt)
    stiffer = SoftModel.for_config(cfg, overlap=0.01, overlap_speed=v, stiffness=4.0, restitution=0.1)
    assert stiffer.kn == pytest.approx(4 * model.kn) and stiffer.dt < model.dt


def test_each_pair_gets_its_configured_friction():
    cfg = Config().replace(bed={"friction": 0.3, "wall_friction": 0.7}, projectile={"friction": 0.9})
    model = SoftModel.for_config(cfg, 0.01, 2.0, 1.0, 0.1)
    text = soft_sphere.common_setup(cfg, model, "all")
    lines = {ln.split()[0] + " " + " ".join(ln.split()[1:3]): ln for ln in text.splitlines() if ln.startswith("pair_coeff")}
    assert lines["pair_coeff 1 1"].split()[10] == "0.3"
    assert lines["pair_coeff 1 2"].split()[10] == "0.9"
    walls = [ln for ln in text.splitlines() if "wall/gran" in ln]
    assert len(walls) == 2 and all(ln.split()[12] == "0.7" for ln in walls)


def test_the_dem_settles_at_the_pour_friction_and_drops_at_the_beds():
    cfg = Config().replace(bed={"pour_friction": 0.0})
    model = SoftModel.for_config(cfg, 0.01, 2.0, 1.0, 0.1)

    def frictions(text):
        """(what, friction) of each grain-grain and wall contact law, in the order the script sets them."""
        return [(ln.split()[1], ln.split()[12 if "wall/gran" in ln else 10]) for ln in text.splitlines()
                if ln.startswith("pair_coeff 1 1") or "wall/gran" in ln]

    settle = soft_sphere.settle_script(cfg, model, 1)
    first, then = settle.split("\nrun ")[2].split("\n", 1)    # the run at the pour friction, then the rest
    assert round(int(first) * model.dt, 6) == soft_sphere.POUR_FRICTION_TIME
    assert frictions(settle.split(then)[0]) == [("1", "0"), ("walls", "0"), ("floor", "0")]   # as bed2d poured
    assert frictions(then) == [("1", "0.5"), ("walls", "0.5"), ("floor", "0.5")] and "label settle" in then
    assert {f for _, f in frictions(soft_sphere.drop_script(cfg, model, 1, (0.1, 0.1), 1.0, 10, 0.05))} == {"0.5"}
    default = soft_sphere.settle_script(Config(), model, 1)
    assert {f for _, f in frictions(default)} == {"0.5"} and default.count("\nrun ") == 2   # no pour phase
    above = soft_sphere.settle_script(Config().replace(bed={"pour_friction": 2.0}), model, 1)
    assert {f for _, f in frictions(above)} == {"0.5"} and above.count("\nrun ") == 2   # bed2d settled it again


def _bed(position, radius):
    spec = quick_config().bed  # 6 cm wide
    n = len(radius)
    return with_stats(Bed(spec=spec, solver=quick_config().solver, radius=np.array(radius, float),
                          position=np.array(position, float), angle=np.zeros(n), velocity=np.zeros((n, 2)),
                          angular_velocity=np.zeros(n), settle_time=0.0, settle_wall_time=0.0, settled=True))


def test_grains_are_shrunk_just_enough_to_touch():
    # a row of three disks overlapping by 10 and 4 um, the first also 3 um into the left wall
    r = 0.002
    bed = _bed([[r - 3e-6, r], [3 * r - 13e-6, r], [5 * r - 17e-6, r]], [r, r, r])
    radius = touching_radii(bed)
    assert (radius <= bed.radius).all()
    gaps = [np.hypot(*(bed.position[i] - bed.position[j])) - radius[i] - radius[j] for i, j in ((0, 1), (1, 2))]
    assert min(gaps) > -1e-12 and bed.position[0, 0] - radius[0] > -1e-12
    # the least total shrink: the middle pair's 10 um (shared so that the first clears the wall and
    # the middle one its 4 um with the last); more would be wasted
    assert (bed.radius - radius).sum() == pytest.approx(10e-6, rel=1e-6)
    apart = _bed([[0.005, 0.003], [0.012, 0.003]], [0.002, 0.002])
    assert np.array_equal(touching_radii(apart), apart.radius)


def test_the_dem_record_reads_as_a_bed2d_trajectory(tmp_path):
    cfg = quick_config().replace(drop={"height": 0.05})
    surface, dt, v0 = 0.03, 1e-4, 1.0
    t = np.arange(0, 0.02, dt)
    v = np.where(t < 0.005, -v0, -v0 * np.clip(1 - (t - 0.005) / 0.01, 0, 1))
    y = surface + cfg.projectile.diameter / 2 + 0.002 + np.concatenate([[0], np.cumsum(v[1:] * dt)])
    rows = "\n".join(f"{a} {b} 0.0 {c} 0.0" for a, b, c in zip(t, y, v))
    (tmp_path / "trajectory.txt").write_text("t y vx vy fy\n" + rows + "\n")
    traj, speed = dem_record(cfg, tmp_path, surface, v0)
    first_below = np.nonzero(traj.z < 0)[0][0]
    assert traj.t[first_below - 1] == 0.0                  # t = 0 at the start of the interval of contact
    assert traj.z[0] == pytest.approx(0.002)
    assert traj.a[0] == pytest.approx(0.0, abs=1e-9)       # it started at -v0
    assert np.allclose(traj.f_contact, traj.mass * G)      # fy holds gravity; f_contact does not
    assert np.allclose(speed, -v)


def test_the_dem_status_is_bed2d_rest_test_at_the_dem_checks(tmp_path):
    """A record that ends slow for less than rest_time has not come to rest; one slow for longer has."""
    cfg = quick_config()
    model = SoftModel.for_config(cfg, 0.01, 1.0, 1.0, 0.1)
    dt = model.record_every * model.dt
    n_rest = math.ceil(cfg.drop.rest_time / dt)
    for slow_records, at_rest in ((n_rest // 2, False), (2 * n_rest, True)):
        n = 200 + slow_records
        z = np.concatenate([[0.001], -1e-3 * np.arange(1, n)])
        speed = np.where(np.arange(n) < 200, 0.5, 0.1 * cfg.drop.rest_speed)
        traj = SimpleNamespace(z=z)
        assert came_to_rest(traj, speed, cfg, model) is at_rest


def test_a_packing_target_is_reached_on_bed2ds_beds_that_the_dem_then_settles(cache_dir, monkeypatch):
    monkeypatch.setenv("BED2D_CACHE_DIR", str(cache_dir))
    from bed2d.sim.cache import get_bed
    from bed2d.sim.bed import packing_under
    base = quick_config(bed={"packing_fraction": 0.80, "packing_tolerance": 0.01})
    beds = soft_sphere.seed_configs(base, [1, 2])
    for seed, cfg in beds.items():
        assert cfg.bed.seed == seed and cfg.bed.pour_friction != "same"   # the search chose this bed's pour
        bed, _ = get_bed(cfg.bed, cfg.solver)
        assert packing_under(bed, cfg.bed.width / 2, cfg.projectile.diameter)["packing_fraction"] == \
            pytest.approx(0.80, abs=0.01)
    assert soft_sphere.seed_configs(quick_config(), [3])[3] == quick_config(bed={"seed": 3})  # no target
    with pytest.raises(ConfigError, match=r"bed.packing_fraction = 0.8: .*--preparation bed2d, not pour"):
        soft_sphere.seed_configs(base, [1], "pour")


def test_bad_arguments_are_one_line_errors(cache_dir):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--overlap", "0"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: --overlap = 0.0: must be in (0, 0.2)"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--set",
                           "projectile.shape=plate"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "the DEM drops a freely turning disk" in proc.stderr
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--set",
                           "bed.packing_fraction=0.95"], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "BED2D_CACHE_DIR": str(cache_dir)})
    *searched, error = proc.stderr.strip().splitlines()   # the search's progress, then one line
    assert proc.returncode == 2 and error.startswith("error: bed.packing_fraction = 0.95: bed seed 1 reaches")
    assert searched and all(line.startswith("settling ") for line in searched), proc.stderr


def _crosscheck(out, env, *args):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--speeds", "3",
                           "--out", str(out), *args], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout, list(csv.DictReader((out / "dem_crosscheck.csv").open()))


@pytest.mark.slow
def test_a_short_crosscheck_runs_end_to_end_and_repeats_itself(tmp_path, cache_dir):
    """One seed, one speed, both engines: the tables hold both, the engines agree loosely on the quick bed,
    a second run of the same gives the same, and another --set into the same folder is computed anew."""
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    tables = []
    for name in ("a", "b"):
        stdout, rows = _crosscheck(tmp_path / name, env)
        assert str(tmp_path / name) in stdout                  # it says where its output is
        assert [r["engine"] for r in rows] == ["bed2d", "lammps"] and {r["status"] for r in rows} == {"ok"}
        assert list(rows[0]) == ["engine", "seed", "impact_speed", "status", "final_depth", "stop_time",
                                 "peak_decel", "wall_time"]
        for r in rows:
            assert float(r["impact_speed"]) == pytest.approx(3 * math.sqrt(G * 0.012), rel=1e-6)
            assert float(r["stop_time"]) > 0 and float(r["peak_decel"]) > 0
        depth = {r["engine"]: float(r["final_depth"]) for r in rows}
        assert depth["lammps"] == pytest.approx(depth["bed2d"], rel=0.25)  # the same bed, the same drop
        beds = list(csv.DictReader((tmp_path / name / "dem_beds.csv").open()))
        assert abs(float(beds[0]["area_fraction"]) - float(beds[1]["area_fraction"])) < 0.01
        tables.append([{k: v for k, v in r.items() if k != "wall_time"} for r in rows])
        assert (tmp_path / name / "dem_crosscheck.png").exists() and "| 3.00 | lammps |" in stdout
    assert tables[0] == tables[1]
    assert "0 drops to run" in _crosscheck(tmp_path / "a", env)[0]  # nothing new: everything reused
    stdout, rows = _crosscheck(tmp_path / "a", env, "--set", "bed.friction=0.3", "--set", "bed.wall_friction=0.3")
    assert "2 drops to run" in stdout  # another configuration: computed, not read from the first's folders
    assert len(rows) == 2 and [r["final_depth"] for r in rows] != [r["final_depth"] for r in tables[0]]
    stdout, rows = _crosscheck(tmp_path / "b", env, "--engines", "bed2d", "box2d")
    assert "1 drops to run" in stdout and [r["engine"] for r in rows] == ["bed2d", "box2d", "lammps"]
    depth = {r["engine"]: float(r["final_depth"]) for r in rows}
    assert depth["box2d"] == pytest.approx(depth["bed2d"], rel=0.25)  # Box2D on bed2d's very bed


def test_the_dem_pour_starts_from_bed2d_pour_of_the_same_grains(cache_dir):
    import bed2d
    cfg = quick_config()
    poured, fall_time = soft_sphere.poured_bed(cfg)
    settled, _ = bed2d.get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir)
    assert np.array_equal(poured.radius, settled.radius)  # the same grains, in the same order
    assert poured.position[:, 1].max() > settled.position[:, 1].max() and fall_time > 0


def test_run_folders_are_keyed_by_the_whole_setup():
    """--quick, --set, the soft model, the preparation and the ranks each get folders of their own."""
    base = quick_config()
    model = SoftModel.for_config(base, 0.01, 2.0, 1.0, 0.1)

    def folders(cfg=base, m=model, preparation="bed2d", ranks=1):
        return soft_sphere.bed2d_folder(cfg), soft_sphere.dem_folder(cfg, m, "lammps", preparation, ranks)
    reference = folders()
    assert folders() == reference  # the same command finds its runs again
    for other in (folders(Config()), folders(base.replace(bed={"friction": 0.3})),
                  folders(m=SoftModel.for_config(base, 0.02, 2.0, 1.0, 0.1)), folders(preparation="pour"),
                  folders(ranks=2)):
        assert other[1] != reference[1]
    assert folders(base.replace(bed={"friction": 0.3}))[0] != reference[0]
    assert folders(ranks=2)[0] == reference[0]  # bed2d's runs do not depend on the DEM's ranks
    assert {soft_sphere.folder_label(f) for f in reference} == {"bed2d", "lammps"}
    assert soft_sphere.folder_label("lammps") is None  # a folder of no setup key is never read


def test_the_tables_read_this_configuration_only_and_leave_out_runs_not_at_rest(tiny_runs, tmp_path):
    from dataclasses import replace

    from dem.report import TABLE_COLUMNS, write_tables

    from bed2d.record import Run
    base = tiny_runs[0.05].config
    other = base.replace(bed={"friction": 0.3})
    for seed in (1, 2):
        for h, run in tiny_runs.items():
            cfg = run.config.replace(bed={"seed": seed})
            Run(config=cfg, trajectory=run.trajectory, bed_stats=run.bed_stats).save(
                tmp_path / soft_sphere.bed2d_folder(base) / f"{seed}-{h}")
            stuck = replace(run.trajectory, status="time_limit") if (seed, h) == (2, 0.3) else run.trajectory
            Run(config=cfg, trajectory=stuck, bed_stats=run.bed_stats).save(tmp_path / f"lammps-{'a' * 12}" / f"{seed}-{h}")
            Run(config=cfg.replace(bed={"friction": 0.3}), trajectory=run.trajectory, bed_stats=run.bed_stats).save(
                tmp_path / soft_sphere.bed2d_folder(other) / f"{seed}-{h}")
    write_tables(tmp_path, base)
    rows = list(csv.DictReader((tmp_path / "dem_crosscheck.csv").open()))
    assert tuple(rows[0]) == TABLE_COLUMNS and len(rows) == 12  # the friction-0.3 runs are another experiment
    assert sum(r["status"] == "time_limit" for r in rows) == 1
    text = (tmp_path / "dem_crosscheck.md").read_text()
    assert "1 run(s) never came to rest" in text and "lammps seed 2" in text
    rows_at = {ln.split(" | ")[0]: ln.split(" | ")[2] for ln in text.splitlines() if " | lammps | " in ln[:20]}
    assert rows_at["| 0.00"] == "2" and rows_at[max(rows_at)] == "1"  # at the top speed one lammps bed is left
