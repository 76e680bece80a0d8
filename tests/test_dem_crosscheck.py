"""The DEM cross-check (experiments/dem_crosscheck.py): its soft model, its bed import, its record, its tables."""

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXPERIMENTS = Path(__file__).parents[1] / "experiments"
sys.path.insert(0, str(EXPERIMENTS))

from dem import soft_sphere  # noqa: E402
from dem.soft_sphere import SoftModel, dem_trajectory, touching_radii  # noqa: E402

from bed2d.sim.bed import Bed, with_stats  # noqa: E402
from bed2d.spec import G, Config, quick_config  # noqa: E402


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
    rows = "\n".join(f"{a} {b} {c} 0.0" for a, b, c in zip(t, y, v))
    (tmp_path / "trajectory.txt").write_text("t y vy fy\n" + rows + "\n")
    traj = dem_trajectory(cfg, tmp_path, surface, v0)
    first_below = np.nonzero(traj.z < 0)[0][0]
    assert traj.t[first_below - 1] == 0.0                  # t = 0 at the start of the interval of contact
    assert traj.z[0] == pytest.approx(0.002)
    assert traj.a[0] == pytest.approx(0.0, abs=1e-9)       # it started at -v0
    assert np.allclose(traj.f_contact, traj.mass * G)      # fy holds gravity; f_contact does not


def test_bad_arguments_are_one_line_errors():
    proc = subprocess.run([sys.executable, str(EXPERIMENTS / "dem_crosscheck.py"), "--overlap", "0"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: --overlap = 0.0: must be in (0, 0.2)"


@pytest.mark.slow
def test_a_short_crosscheck_runs_end_to_end_and_repeats_itself(tmp_path, cache_dir):
    """One seed, one speed, both engines: the tables hold both, and a second run of the same gives the same."""
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    tables = []
    for name in ("a", "b"):
        proc = subprocess.run([sys.executable, str(EXPERIMENTS / "dem_crosscheck.py"), "--quick", "--speeds", "3",
                               "--ranks", "1", "--out", str(tmp_path / name)], capture_output=True, text=True,
                              env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        rows = list(csv.DictReader((tmp_path / name / "dem_crosscheck.csv").open()))
        assert [r["engine"] for r in rows] == ["bed2d", "lammps"]
        assert list(rows[0]) == ["engine", "seed", "impact_speed", "final_depth", "stop_time", "peak_decel",
                                 "wall_time"]
        for r in rows:
            assert float(r["impact_speed"]) == pytest.approx(3 * math.sqrt(G * 0.012), rel=1e-6)
            assert 0 < float(r["final_depth"]) < 0.03 and float(r["stop_time"]) > 0 and float(r["peak_decel"]) > 0
        beds = list(csv.DictReader((tmp_path / name / "dem_beds.csv").open()))
        assert abs(float(beds[0]["area_fraction"]) - float(beds[1]["area_fraction"])) < 0.01
        tables.append([{k: v for k, v in r.items() if k != "wall_time"} for r in rows])
        assert (tmp_path / name / "dem_crosscheck.png").exists() and "| 3.00 | lammps |" in proc.stdout
    assert tables[0] == tables[1]


def test_the_dem_pour_starts_from_bed2d_pour_of_the_same_grains(cache_dir):
    import bed2d
    cfg = quick_config()
    poured, fall_time = soft_sphere.poured_bed(cfg)
    settled, _ = bed2d.get_bed(cfg.bed, cfg.solver, cache_dir=cache_dir)
    assert np.array_equal(poured.radius, settled.radius)  # the same grains, in the same order
    assert poured.position[:, 1].max() > settled.position[:, 1].max() and fall_time > 0
