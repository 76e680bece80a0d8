"""The scaling study (experiments/studies/scaling/run.py): its settings, its power-law fits, and its pipeline on a tiny grid."""

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import STUDIES

from scaling.study import (CONTROLS, FLOOR_CLEARANCE_IN_DB, MIN_WIDTH_IN_DB, collapse_points,  # noqa: E402
                                collapse_scatter, control_values, deepened, expected_depth, fit_power_law,
                                height_exponents, setting_config)

from types import SimpleNamespace  # noqa: E402

from bed2d import Config  # noqa: E402


def test_a_power_law_is_recovered_with_an_interval_that_holds_it():
    x = np.array([1.5, 3.0, 6.0, 12.0])
    rng = np.random.default_rng(0)
    y = 2.0 * x ** 0.5 * (1 + 0.02 * rng.standard_normal(4))
    fit = fit_power_law(x, y, 0.02 * y, n_drops=96)
    assert fit.ci95[0] < 0.5 < fit.ci95[1] and abs(fit.exponent - 0.5) < 0.05
    assert fit.n_settings == 4 and fit.n_drops == 96
    assert fit_power_law(x[:2], y[:2], y[:2] * 0.02, 48) is None  # two points: no interval


def test_the_exponent_interval_holds_the_true_exponent_95_percent_of_the_time():
    rng = np.random.default_rng(2)
    x, held = np.array([1.5, 3.0, 6.0]), 0
    for _ in range(1000):
        beds = 2.0 * x ** 0.5 * (1 + 0.1 * rng.standard_normal((4, 3)))  # 4 beds, 10 % scatter each
        fit = fit_power_law(x, beds.mean(0), beds.std(0, ddof=1) / 2, 12, error_dof=3)
        held += fit.ci95[0] < 0.5 < fit.ci95[1]
    assert 950 <= held <= 995


def _drops(ratio: float, beta: float, seeds=(1, 2)) -> list:
    """Drops that obey d/D_b = 0.4 (rho_b/rho_g)^0.5 (H/D_b)^beta exactly, H = h + d."""
    base = Config()
    d_b, out = base.projectile.diameter, []
    for seed in seeds:
        for H in np.array([1.0, 2.0, 4.0, 8.0]) * d_b:
            d = 0.4 * ratio ** 0.5 * (H / d_b) ** beta * d_b
            cfg = base.replace(bed={"seed": seed}, drop={"height": H - d},
                               projectile={"density": ratio * base.bed.grain_density})
            out.append(SimpleNamespace(config=cfg, summary=SimpleNamespace(final_depth=d)))
    return out


def test_the_height_exponent_and_the_collapse_recover_an_exact_scaling():
    light, heavy = _drops(1.5, 0.4), _drops(6.0, 0.4)
    assert height_exponents(light) == pytest.approx([0.4, 0.4], abs=1e-9)
    right = [collapse_points(runs, {"density": 0.5, "beta": 0.4}) for runs in (light, heavy)]
    wrong = [collapse_points(runs, {"density": 0.0, "beta": 0.4}) for runs in (light, heavy)]
    assert collapse_scatter(right) < 1e-9 < 0.1 < collapse_scatter(wrong)


def measured_depths() -> dict[tuple[str, float], float]:
    """(control, value) -> the mean d/D_b at 7 sqrt(g D_b) that the study measured (docs/scaling.md's table)."""
    symbols = {c.symbol: name for name, c in CONTROLS.items()}
    out = {}
    for line in (Path(__file__).parents[1] / "docs" / "scaling.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 13 and " = " in cells[0] and cells[0].split(" = ")[0] in symbols:
            symbol, value = cells[0].split(" = ")
            out[(symbols[symbol], float(value))] = float(cells[8].split(" ± ")[0])
    for name, control in CONTROLS.items():   # the base is one configuration, listed once (as g/g0 = 1)
        base = control_values(Config())[name]
        if base in control.values:
            out.setdefault((name, base), out[("gravity", 1.0)])
    return out


def test_every_setting_gets_a_box_wide_and_deep_enough():
    """Against what the study measured, not against the guess itself: every setting's pile leaves the
    clearance below the mean measured depth (the deepest bed then needs at most one deepening)."""
    base = Config()
    measured = measured_depths()
    assert len(measured) == sum(len(c.values) for c in CONTROLS.values())
    for control in CONTROLS.values():
        for value in control.values:
            cfg = setting_config(base, control, value, 7.0)
            d_b = cfg.projectile.diameter
            assert cfg.bed.width >= MIN_WIDTH_IN_DB * d_b - 1e-12
            clearance = cfg.bed.fill_depth / d_b - measured[(control.name, value)]
            assert clearance >= FLOOR_CLEARANCE_IN_DB, (control.name, value, clearance)
            assert expected_depth(cfg, 7.0) == pytest.approx(measured[(control.name, value)], rel=0.1)
            assert cfg.drop_iterations >= 60
    heavy = setting_config(base, CONTROLS["density"], 12.0, 7.0)
    assert heavy.projectile.density == 12 * heavy.bed.grain_density and heavy.bed.fill_depth > base.bed.fill_depth
    loose = setting_config(base, CONTROLS["friction"], 0.1, 7.0)
    assert loose.bed.friction == loose.bed.wall_friction == 0.1 and loose.projectile.friction == 0.5


def test_a_setting_gets_the_time_step_rule_where_its_projectile_would_move_too_far_a_step():
    """The studies apply the drop's dt rule themselves (at most MAX_STEP_TRAVEL grain diameters a step at
    TOP_SPEED): the default keeps 1e-4 s, a larger projectile or stronger gravity gets the rule's shorter dt."""
    import warnings
    from bed2d.solver_rules import MAX_STEP_TRAVEL, TOP_SPEED, rule_dt
    from scaling.study import relative_cost
    base = Config()

    def travel(cfg):
        return TOP_SPEED * math.sqrt(cfg.bed.gravity * cfg.projectile.diameter) * cfg.solver.dt / cfg.bed.grain_diameter
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # the rule's setting warns of nothing
        big = setting_config(base, CONTROLS["size"], 12.0, 7.0)
        strong = setting_config(base, CONTROLS["gravity"], 2.0, 7.0)
        default = setting_config(base, CONTROLS["size"], 8.0, 7.0)
    assert default.solver.dt == base.solver.dt == 1e-4
    for cfg in (big, strong):
        assert cfg.solver.dt == rule_dt(cfg.bed, cfg.projectile) < 1e-4
        assert MAX_STEP_TRAVEL * 0.99 < travel(cfg) <= MAX_STEP_TRAVEL
    assert big.solver.dt == pytest.approx(8.24e-5) and strong.solver.dt == pytest.approx(7.13e-5)
    finer = base.replace(solver={"dt": 5e-5})
    assert setting_config(finer, CONTROLS["size"], 12.0, 7.0).solver.dt == 5e-5   # a shorter dt is kept
    box2d = base.replace(solver={"engine": "box2d", "substeps": 8})
    assert setting_config(box2d, CONTROLS["size"], 12.0, 7.0).solver.dt == 1e-4   # the rule is pymunk's
    with pytest.warns(UserWarning, match="grain diameters a step"):
        assert setting_config(base, CONTROLS["size"], 12.0, 7.0, box_rules=False).solver.dt == 1e-4
    # its cost counts the steps: half the dt, twice the drop
    assert relative_cost(big.replace(solver={"dt": big.solver.dt / 2}), base) == pytest.approx(2 * relative_cost(big, base))


def test_a_setting_whose_drops_come_near_the_floor_is_deepened_past_the_clearance():
    cfg = setting_config(Config(), CONTROLS["density"], 6.0, 7.0)
    d_b = cfg.projectile.diameter
    deepest = cfg.bed.fill_depth - 1.2 * d_b
    near = [_run("ok", deepest, ok=True)]
    deeper = deepened(cfg, near)
    assert deeper.bed.fill_depth - deepest >= (FLOOR_CLEARANCE_IN_DB + 0.5) * d_b - 1e-12
    assert deeper.bed.width == cfg.bed.width and deeper.projectile == cfg.projectile
    assert deepened(deeper, near) is None


def _run(status, deepest, ok=False):
    z = np.array([0.0, -deepest, -0.9 * deepest])
    return SimpleNamespace(ok=ok, status=status, wall_time=1.0, trajectory=SimpleNamespace(z=z),
                           summary=SimpleNamespace(final_depth=0.9 * deepest), config=None)


def test_failed_drops_through_or_against_the_floor_deepen_the_pile():
    cfg = setting_config(Config(), CONTROLS["density"], 6.0, 7.0)
    d_b, fill = cfg.projectile.diameter, cfg.bed.fill_depth
    shallow = _run("ok", fill - 3 * d_b, ok=True)
    assert deepened(cfg, [shallow]) is None
    through = _run("failed: projectile passed through the floor at step 900", 0.5 * fill)
    assert deepened(cfg, [shallow, through]).bed.fill_depth >= fill + (FLOOR_CLEARANCE_IN_DB + 0.5) * d_b - 1e-12
    stuck = _run("time_limit", fill - 0.5 * d_b)  # never came to rest, against the floor
    assert deepened(cfg, [shallow, stuck]) is not None


def test_deepening_stops_at_its_limit_and_says_so(monkeypatch):
    import scaling.study as study
    piles = []

    def sweep(cfg, spec, out, **kwargs):  # every drop goes through the floor, however deep the pile
        piles.append(cfg.bed.fill_depth)
        return SimpleNamespace(runs=[_run("failed: projectile passed through the floor at step 10", 0.0)],
                               failed=[])
    monkeypatch.setattr(study, "run_sweep", sweep)
    cfg = setting_config(Config(), CONTROLS["density"], 6.0, 7.0)
    row, runs = study.run_setting(cfg, None, Path("density-6"), None)
    assert len(piles) == study.MAX_DEEPENINGS + 1 and piles == sorted(piles) and len(set(piles)) == len(piles)
    assert row["deepening_limit"] and row["deepened"] == study.MAX_DEEPENINGS and row["n_failed"] == 1
    assert runs == [] and "analysis" in row


def test_an_unknown_control_is_a_one_line_error_and_the_plan_runs_nothing(tmp_path):
    script = str(STUDIES / "scaling" / "run.py")
    proc = subprocess.run([sys.executable, script, "--controls", "temperature", "--plan"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--controls temperature" in proc.stderr
    proc = subprocess.run([sys.executable, script, "--controls", "gravity", "--plan", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "gravity-0.5" in proc.stdout and not any(tmp_path.iterdir())
    proc = subprocess.run([sys.executable, script, "--controls", "gravity", "--skip", "gravity-2", "--plan"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "gravity-2" not in proc.stdout and "gravity-0.5" in proc.stdout
    proc = subprocess.run([sys.executable, script, "--skip", "gravity-3", "--plan"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "--skip gravity-3: not a setting" in proc.stderr
    assert setting_config(Config(), CONTROLS["gravity"], 2.0, 7.0).bed.gravity == 2 * 9.81


def test_the_base_configuration_runs_once_though_every_control_holds_it():
    proc = subprocess.run([sys.executable, str(STUDIES / "scaling" / "run.py"), "--plan"],
                          capture_output=True, text=True, timeout=60)
    lines = proc.stdout.splitlines()
    reused = [line.split(":")[0] for line in lines if "drops reused" in line]
    assert proc.returncode == 0 and reused == ["friction-0.5", "gravity-1"]
    assert "the configuration of size-8" in lines[[line.split(":")[0] for line in lines].index("gravity-1")]


@pytest.mark.slow
def test_the_tiny_study_writes_a_csv_and_exponents_that_agree(tmp_path, cache_dir):
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, str(STUDIES / "scaling" / "run.py"), "--quick", "--controls", "density",
                           "--out", str(tmp_path)], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert str(tmp_path) in proc.stdout and "Traceback" not in proc.stderr   # it says where its output is
    rows = list(csv.DictReader((tmp_path / "scaling.csv").open()))
    assert [float(r["value"]) for r in rows] == list(CONTROLS["density"].quick_values)
    assert all(int(r["n_drops"]) == 12 and int(r["n_beds"]) == 3 for r in rows)
    fits = {f["quantity"]: f for f in csv.DictReader((tmp_path / "exponents.csv").open())}
    for quantity in ("final_depth/D_b", "(k/m)/(g/D_b)"):
        values = [float(r[quantity]) for r in rows]
        errors = [float(r[f"{quantity}_se"]) for r in rows]
        again = fit_power_law([float(r["value"]) for r in rows], values, errors, 36, error_dof=2)  # 3 beds
        assert float(fits[quantity]["exponent"]) == pytest.approx(again.exponent, rel=1e-4)
        assert int(fits[quantity]["drops"]) == 36 and int(fits[quantity]["settings"]) == 3
        lo, hi = float(fits[quantity]["ci95_low"]), float(fits[quantity]["ci95_high"])
        assert lo < again.exponent < hi and math.isfinite(hi - lo)
    # a heavier projectile goes deeper: the final depth grows with the density ratio on this grid too
    assert float(fits["final_depth/D_b"]["exponent"]) > 0
    text = (tmp_path / "scaling.md").read_text()
    assert f"{float(fits['final_depth/D_b']['exponent']):.2f} [" in text
    assert "rms" in text.split("Collapse")[1] and all(0 < float(r["beta"]) < 1 for r in rows)
    law = text.split("The closed law of each setting")[1].split("\n\n")[1].splitlines()[2:]
    assert [line.split(" | ")[2] for line in law] == [f"{float(r['law (k/m)/(g/D_b)']):.3g} ± "
                                                      f"{float(r['law (k/m)/(g/D_b)_se']):.2g}" for r in rows]
    assert (tmp_path / "collapse.png").exists() and (tmp_path / "scaling.png").exists()
