"""The resolution study (experiments/studies/resolution/run.py): its settings, its limit fits, its solver arms, its pipeline."""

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

from resolution.study import GRAINS, SIZE, arm_spec, fit_saturating, in_order, kept, limits, stored_in  # noqa: E402
from scaling.study import MIN_WIDTH_IN_DB, setting_config, write_csv  # noqa: E402

from bed2d import Config  # noqa: E402
from bed2d.analysis import paired_depth_changes  # noqa: E402
from bed2d.execution.sweep import RUNS_DIR, SweepSpec, run_key  # noqa: E402

SCRIPT = str(STUDIES / "resolution" / "run.py")


def test_the_grains_family_keeps_the_projectile_and_the_size_family_the_grains():
    fine = setting_config(Config(), GRAINS, 16.0, 7.0)
    assert fine.projectile.diameter == Config().projectile.diameter and fine.bed.grain_diameter == pytest.approx(1e-3)
    assert fine.bed.width >= MIN_WIDTH_IN_DB * fine.projectile.diameter - 1e-12
    assert fine.drop_iterations > Config().drop_iterations   # the rule follows the finer pile's layers
    big = setting_config(Config(), SIZE, 12.0, 7.0)
    assert big.bed.grain_diameter == Config().bed.grain_diameter and big.projectile.diameter == pytest.approx(0.024)
    assert setting_config(Config(), GRAINS, 8.0, 7.0) == setting_config(Config(), SIZE, 8.0, 7.0)  # the base


def test_the_limit_at_p_one_is_a_weighted_line_and_its_interval_holds_the_truth():
    rng = np.random.default_rng(5)
    x = 1 / np.array([5.0, 8.0, 12.0, 16.0])
    se = np.array([0.04, 0.04, 0.04, 0.01])
    truth = 3.4 - 6.5 * x
    fit = fit_saturating(x, truth + rng.normal(0, se), se, p=1.0)
    assert fit["p"] == 1.0 and fit["ci95"][0] < 3.4 < fit["ci95"][1] and fit["ci95"][1] - fit["ci95"][0] < 0.5
    exact = fit_saturating(x, truth, se, p=1.0)
    assert exact["y_inf"] == pytest.approx(3.4) and exact["A"] == pytest.approx(-6.5) and exact["reduced_chi2"] < 1e-20
    bent = fit_saturating(x, 3.4 - 6.5 * x ** 0.5, se, p=1.0)   # a curve the line does not follow: chi^2 says so
    assert bent["reduced_chi2"] > 2
    assert fit_saturating(x[:2], truth[:2], se[:2], p=1.0) is None   # 2 settings leave no degree of freedom
    rows = [{"family": "grains", "value": 1 / v, "n_drops": 24, "n_beds": 4, "final_depth/D_b": t,
             "final_depth/D_b_se": e} for v, t, e in zip(x, truth, se)]
    row = {f["quantity"]: f for f in limits(rows, 8.0)}["final_depth/D_b"]
    assert row["y_inf p=1"] == pytest.approx(3.4) and row["y_inf p=1_ci95_low"] <= 3.4 <= row["y_inf p=1_ci95_high"]
    assert row["default_from_limit p=1"] == pytest.approx((3.4 - 6.5 / 8) / 3.4 - 1)


def test_the_saturating_form_recovers_its_limit_with_an_interval_that_holds_it():
    rng = np.random.default_rng(3)
    ratio = np.array([5.0, 8.0, 12.0, 16.0, 24.0])
    x = 1 / ratio
    truth = 1.8 - 4.0 * x ** 1.5
    se = np.full_like(x, 0.01)
    fit = fit_saturating(x, truth + rng.normal(0, 0.01, len(x)), se)
    assert fit["y_inf"] == pytest.approx(1.8, abs=0.05) and fit["p"] == pytest.approx(1.5, abs=0.5)
    assert fit["ci95"][0] < 1.8 < fit["ci95"][1] and fit["ci95"][1] - fit["ci95"][0] < 0.5
    assert fit_saturating(x[:3], truth[:3], se[:3]) is None   # 3 settings cannot pin 3 parameters
    rows = [{"family": "grains", "value": r, "n_drops": 24, "n_beds": 4, "final_depth/D_b": y,
             "final_depth/D_b_se": 0.01} for r, y in zip(ratio, truth)]
    row = {f["quantity"]: f for f in limits(rows, 8.0)}["final_depth/D_b"]
    assert row["y_inf"] == pytest.approx(1.8, abs=1e-3) and row["y_inf_ci95_low"] < 1.8 < row["y_inf_ci95_high"]
    assert row["default_from_limit"] == pytest.approx((1.8 - 4.0 / 8 ** 1.5) / 1.8 - 1, abs=1e-3)
    assert row["grains exponent"] > 0 and math.isnan(row["size exponent"])   # no size rows
    rows += [{"family": "size", "value": r, "n_drops": 24, "n_beds": 4, "final_depth/D_b": 1.0 * r ** 0.3,
              "final_depth/D_b_se": 0.01} for r in (5.0, 12.0)]   # with the base's row, 3 settings: a power law
    sized = {f["quantity"]: f for f in limits(rows, 8.0)}["final_depth/D_b"]
    assert math.isfinite(sized["size exponent"]) and sized["y_inf"] == pytest.approx(1.8, abs=1e-3)


def _run(seed, height, depth, speed=None):
    cfg = Config().replace(bed={"seed": seed}, drop={"height": height})
    v = speed if speed is not None else math.sqrt(2 * 9.81 * height)
    return SimpleNamespace(config=cfg, summary=SimpleNamespace(final_depth=depth, impact_speed=v))


def test_an_arm_is_compared_drop_by_drop_with_the_same_bed_and_speed():
    ref = [_run(s, h, 0.02 * (1 + s) * (1 + h)) for s in (1, 2, 3) for h in (0.05, 0.2)]
    arm = [_run(s, h, 0.02 * (1 + s) * (1 + h) * (1.01 if h == 0.05 else 1 + 0.03 * s)) for s in (1, 2, 3)
           for h in (0.05, 0.2)]
    out = paired_depth_changes(arm, ref)
    slow, fast = out["by_speed"].values()
    assert slow[0] == pytest.approx(0.01) and slow[1] == pytest.approx(0.0, abs=1e-12) and slow[2] == 3
    assert fast[0] == pytest.approx(0.06) and fast[1] == pytest.approx(0.03 / math.sqrt(3))
    assert out["largest"] == pytest.approx(0.06)
    spec = SweepSpec(seeds=(1, 2), speeds=6)
    heights = sorted({c.drop.height for c in arm_spec(spec, Config()).configs(Config())})
    all_heights = sorted({c.drop.height for c in spec.configs(Config())})
    assert heights == all_heights[1::2] and len(arm_spec(spec, Config()).configs(Config())) == 6


def test_a_setting_another_study_holds_is_found_by_its_drops(tmp_path):
    spec = SweepSpec(seeds=(1, 2), speeds=2)
    cfg = setting_config(Config(), SIZE, 5.0, 7.0)
    held = tmp_path / "scaling" / "size-5"
    for c in spec.configs(cfg)[:-1]:
        (held / RUNS_DIR / run_key(c)).mkdir(parents=True)
    assert stored_in(cfg, spec, [held]) is None   # one drop missing: not this folder
    (held / RUNS_DIR / run_key(spec.configs(cfg)[-1])).mkdir()
    assert stored_in(cfg, spec, [tmp_path / "nowhere", held]) == held
    assert stored_in(setting_config(Config(), SIZE, 12.0, 7.0), spec, [held]) is None


def test_the_plan_prints_every_setting_and_its_cost_and_bad_input_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, SCRIPT, "--plan", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=60)
    names = [line.split(":")[0] for line in proc.stdout.splitlines()[:-1]]
    assert proc.returncode == 0 and names == ["grains-5", "grains-8", "grains-12", "grains-16", "grains-24",
                                              "size-5", "size-12"]
    assert "solver arms" in proc.stdout.splitlines()[3] and "core-hours" in proc.stdout.splitlines()[-1]
    assert "dt 0.0001 s" in proc.stdout.splitlines()[1] and "dt 6.73e-05 s" in proc.stdout.splitlines()[2]  # the rule
    assert sum("solver arms" in line for line in proc.stdout.splitlines()) == 1   # the grains family's only
    assert not any(tmp_path.iterdir())   # the plan runs nothing
    arms = [subprocess.run([sys.executable, SCRIPT, "--plan", "--ratios", "12", "--sizes", "12", "--arms-at", "12",
                            *chosen], capture_output=True, text=True, timeout=60).stdout.splitlines()[0]
            for chosen in ([], ["--arms", "iterations-x2"])]
    both, one = (float(line.split("solver arms ")[1].split()[0]) for line in arms)
    assert both == pytest.approx(2 * one, rel=0.01)   # one arm: half the arms' cost
    for args, message in ((["--ratios", "1"], "--ratios/--sizes 1"), (["--skip", "grains-7"], "--skip grains-7"),
                          (["--set", "bed.frction=1"], "bed.frction"), (["--merge", str(tmp_path)], "--merge")):
        proc = subprocess.run([sys.executable, SCRIPT, "--plan", *args], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and message in proc.stderr


def test_merging_keeps_the_earlier_settings_and_arms_that_do_not_run_again(tmp_path):
    earlier = [{"family": "grains", "value": 5.0, "n_drops": 24, "final_depth/D_b": 2.1},
               {"family": "grains", "value": 8.0, "n_drops": 24, "final_depth/D_b": 2.5},
               {"family": "size", "value": 5.0, "n_drops": 24, "final_depth/D_b": 2.2}]
    write_csv(tmp_path / "resolution.csv", earlier)
    arms = [{"setting": "grains-8", "arm": "dt-half", "change": 0.01},
            {"setting": "grains-8", "arm": "iterations-x2", "change": 0.02}]
    write_csv(tmp_path / "resolution_arms.csv", arms)
    rows, kept_arms = kept(tmp_path, [("grains", 8.0), ("size", 12.0)], [("grains-8", "dt-half")])
    assert [(r["family"], r["value"]) for r in rows] == [("grains", 5), ("size", 5)]   # grains-8 runs again
    assert kept_arms == [arms[1]]   # the other arm of the same setting is kept
    assert kept(tmp_path, [], [])[1] == arms and (tmp_path / "resolution.csv").is_file()
    (tmp_path / "resolution_arms.csv").unlink()
    assert kept(tmp_path, [], [])[1] == []   # no arms table: none kept
    new = [{"family": "size", "value": 12.0}, {"family": "grains", "value": 12.0}, {"family": "grains", "value": 5}]
    assert [(r["family"], r["value"]) for r in in_order(new)] == [("grains", 5), ("grains", 12.0), ("size", 12.0)]


@pytest.mark.slow
def test_the_quick_study_writes_every_setting_its_limits_and_its_arms(tmp_path, cache_dir):
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, SCRIPT, "--quick", "--out", str(tmp_path)], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert str(tmp_path) in proc.stdout and "Traceback" not in proc.stderr
    rows = list(csv.DictReader((tmp_path / "resolution.csv").open()))
    assert [(r["family"], float(r["value"])) for r in rows] == [("grains", v) for v in GRAINS.quick_values] + \
        [("size", v) for v in SIZE.quick_values]
    assert all(int(r["n_drops"]) == 6 and int(r["n_beds"]) == 2 for r in rows)
    counts = [int(r["n_grains"]) for r in rows if r["family"] == "grains"]
    assert counts == sorted(counts) and counts[-1] > 2 * counts[0]   # finer grains in the same box
    fits = {f["quantity"]: f for f in csv.DictReader((tmp_path / "limits.csv").open())}
    depth = fits["final_depth/D_b"]
    assert math.isfinite(float(depth["grains exponent"]))
    low, high = float(depth["grains exponent_ci95_low"]), float(depth["grains exponent_ci95_high"])
    assert low < float(depth["grains exponent"]) < high   # numbers, as the scaling study's exponents.csv
    arms = list(csv.DictReader((tmp_path / "resolution_arms.csv").open()))
    assert {a["arm"] for a in arms} == {"iterations-x2", "dt-half"}
    assert {a["setting"] for a in arms} == {f"grains-{max(GRAINS.quick_values):g}"}
    assert all(int(a["n_beds"]) == 2 and math.isfinite(float(a["change"])) for a in arms)
    assert (tmp_path / "resolution.png").exists() and "| grains | 4 |" in (tmp_path / "resolution.md").read_text()
    # one setting and one arm again, merged into the very folder: the table comes back whole and unchanged
    table, arms_table = ((tmp_path / f).read_text() for f in ("resolution.csv", "resolution_arms.csv"))
    finest = f"{max(GRAINS.quick_values):g}"
    size = f"{SIZE.quick_values[0]:g}"
    again = subprocess.run([sys.executable, SCRIPT, "--quick", "--ratios", finest, "--sizes", size, "--skip",
                            f"size-{size}", "--arms", "dt-half", "--merge", str(tmp_path), "--out", str(tmp_path)],
                           capture_output=True, text=True, env=env, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (tmp_path / "resolution.csv").read_text() == table
    assert sorted((tmp_path / "resolution_arms.csv").read_text().splitlines()) == sorted(arms_table.splitlines())
