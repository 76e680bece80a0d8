"""The physics trend suite: `bed2d check` on the default configuration, one test per trend.

The drops (`bed2d check --scaling --shapes --intrusion`'s default set: 6 bed realizations x 8 impact
speeds, twice, the second time by a projectile half as dense, a 30-degree nose from the 2 highest heights
and the disk driven at 3 constant speeds on the same beds; about 22 minutes on 2 cores) are computed once
per test session through the command line, exactly as a user's CI would.
"""

import importlib
import json
import math
import re

import numpy as np
from scipy import stats
import pytest

from bed2d.analysis import AnalysisOptions, analyze
from bed2d.cli import main
from bed2d.analysis.trends import check_trends, format_table

from test_analysis import synthetic_drops

LABELS = ["runs", "(a)", "(b)", "(c)", "(d)", "(e)", "(f)"]

@pytest.fixture(scope="session")
def default_check(tmp_path_factory, cache_dir):
    out = tmp_path_factory.mktemp("check")
    code = main(["check", "--out", str(out), "--quiet", "--cache-dir", str(cache_dir), "--scaling",
                 "--shapes", "--intrusion"])
    trends = {t["label"]: t for t in json.loads((out / "check.json").read_text())}
    return code, trends


@pytest.mark.trends
@pytest.mark.slow
@pytest.mark.parametrize("label", LABELS + ["(g)", "(i)", "(j)"])
def test_default_configuration_trend(default_check, label):
    _, trends = default_check
    t = trends[label]
    assert t["passed"], f"{t['label']} {t['name']}: {t['measured']} (rule: {t['rule']})"


@pytest.mark.trends
@pytest.mark.slow
def test_check_exit_status_matches_the_table(default_check):
    code, trends = default_check
    assert code == (0 if all(t["passed"] for t in trends.values()) else 1)


def test_every_trend_passes_on_the_exact_law():
    res = analyze(synthetic_drops(noise=5.0), AnalysisOptions(n_bootstrap=100))
    trends = check_trends(res)
    assert [t.label for t in trends] == LABELS
    failed = [str(t) for t in trends if not t.passed]
    assert not failed, failed


def test_drag_check_fails_only_on_a_depth_wholly_below_zero():
    from dataclasses import replace
    from bed2d.analysis.trends import drag_exists_at_every_depth
    res = analyze(synthetic_drops(noise=5.0), AnalysisOptions(n_bootstrap=50))
    assert drag_exists_at_every_depth(res).passed
    depths = list(res.fixed_depths)
    c = res.c
    # negative, but its 95 % interval reaches 0: weakly determined, not a contradiction
    depths[3] = replace(depths[3], c=-0.5 * c, c_std=0.3 * c, c_std_realizations=float("nan"))
    assert drag_exists_at_every_depth(res, depths).passed
    # the interval over realizations is the wider one and still reaches 0
    depths[3] = replace(depths[3], c=-0.5 * c, c_std=0.1 * c, c_std_realizations=0.3 * c)
    assert drag_exists_at_every_depth(res, depths).passed
    depths[3] = replace(depths[3], c_std_realizations=float("nan"))  # now wholly below 0
    t = drag_exists_at_every_depth(res, depths)
    assert not t.passed and "(x)" in t.measured
    # a depth no drop reached is reported, not failed
    depths[3] = replace(depths[3], c=float("nan"))
    t = drag_exists_at_every_depth(res, depths)
    assert t.passed and "not reached" in t.measured


def test_drag_check_fails_without_drag():
    res = analyze(synthetic_drops(d1=1e6, noise=5.0, seeds=(0, 1, 2)), AnalysisOptions(n_bootstrap=50))
    t = {t.label: t for t in check_trends(res)}["(c)"]
    assert not t.passed, t.measured
    assert "over 3 realizations" in t.measured


def test_joint_interval_is_the_wider_of_drops_and_realizations():
    from bed2d.analysis.trends import joint_c_interval
    res = analyze(synthetic_drops(noise=5.0, seeds=(0, 1, 2)), AnalysisOptions(n_bootstrap=50))
    lo, hi = joint_c_interval(res)
    b_lo, b_hi = res.c_ci95
    half = stats.t.isf(0.025, 2) * res.c_se_realizations
    assert lo == pytest.approx(min(b_lo, res.c - half)) and hi == pytest.approx(max(b_hi, res.c + half))
    two = analyze(synthetic_drops(noise=5.0, seeds=(0, 1)), AnalysisOptions(n_bootstrap=50))
    assert joint_c_interval(two) == two.c_ci95  # below 3 realizations: the bootstrap over drops


def test_depth_falling_with_height_fails_with_its_numbers():
    from dataclasses import replace
    drops = synthetic_drops(noise=5.0)
    heights = sorted({d.height for d in drops})
    flipped = [replace(d, height=heights[::-1][heights.index(d.height)]) for d in drops]
    trends = {t.label: t for t in check_trends(analyze(flipped, AnalysisOptions(n_bootstrap=50)))}
    assert not trends["(a)"].passed and "mean d/D_b by height" in trends["(a)"].measured
    assert "FAIL" in format_table(list(trends.values()))


def test_check_exits_1_on_a_coarse_configuration(tmp_path, cache_dir, capsys):
    # a projectile of 3 grain diameters: too coarse for the continuum force law
    from conftest import tiny_config
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_config().to_toml())
    code = main(["check", "--config", str(path), "--out", str(tmp_path / "o"), "--seeds", "1", "2", "--heights", "6",
                 "--quiet", "--workers", "1", "--bootstrap", "50", "--cache-dir", str(cache_dir)])
    out = capsys.readouterr().out
    table = {t["label"]: t for t in json.loads((tmp_path / "o" / "check.json").read_text())}
    assert list(table) == LABELS
    # every drop rests and friction still rises with depth; a 3-grain projectile is no continuum:
    # its final depth is far from linear in v0 (R^2 about 0.7)
    assert table["runs"]["passed"] and table["(d)"]["passed"] and not table["(f)"]["passed"], table
    n_pass = sum(t["passed"] for t in table.values())
    assert code == 1 and f"{n_pass} of 7 passed; {7 - n_pass} FAILED" in out
    for label, t in table.items():
        assert re.search(rf"^{re.escape(label)} .*{'PASS' if t['passed'] else 'FAIL'}", out, re.M), label


def test_check_reliability_runs_the_checks_on_each_disjoint_seed_set():
    module = importlib.import_module("reliability.check_reliability")
    assert module.seed_groups([5, 1, 3, 2, 4, 1, 7], 2) == [(1, 2), (3, 4), (5, 7)]
    assert module.seed_groups([1, 2], 3) == []
    rows = module.check_groups(synthetic_drops(noise=5.0, seeds=(0, 1, 2, 3, 4)), 2, AnalysisOptions(n_bootstrap=50))
    assert [r["seeds"] for r in rows] == ["0-1", "2-3"]  # seed 4 is a remainder
    assert all(r[x] for r in rows for x in LABELS), [r["measured"] for r in rows]
    assert "2 of 2" in module.to_markdown(rows, ["synthetic"])
    whole = module.check_groups(synthetic_drops(noise=5.0, seeds=(0, 1, 2, 3, 4)), 4, AnalysisOptions(n_bootstrap=50))
    text = module.to_markdown(rows + whole, ["synthetic"])
    # one row per set size in the summary: 2 sets of 2 seeds, 1 set of 4
    assert "| 2 | 2 | " in text and "| 4 | 1 | " in text and "## Sets of 4 realizations" in text, text


def test_check_reliability_refuses_a_set_size_below_one(tmp_path, capsys):
    module = importlib.import_module("reliability.check_reliability")
    with pytest.raises(SystemExit) as exc:
        module.main([str(tmp_path), "--group", "6", "0"])
    assert exc.value.code == 2 and "--group: must be at least 1, got 0" in capsys.readouterr().err


def test_check_null_sets_recover_one_drag_coefficient_without_noise():
    null = importlib.import_module("reliability.check_null")
    exact = null.NullSpec(force_noise=0.0, bed_spread_c=0.0, bed_spread_k=0.0, step_noise=0.0, n_bootstrap=20)
    row = null.check_set(0, exact)
    # the surface excess ends at 0.5 D_b: below it the law has one c, and the fits find it
    for z in ("0.5", "0.75", "1", "1.25"):
        assert abs(row[f"c_{z}"] / (null.C * null.D_B) - 1) < 0.02, row
    assert all(row[x] for x in LABELS), row
    noisy = null.NullSpec(n_bootstrap=20)
    first = null.synthetic_set(3, noisy)
    assert len(first) == 48 and all(np.array_equal(a.a, b.a) for a, b in zip(first, null.synthetic_set(3, noisy)))
    with pytest.raises(ValueError, match="pattern = 'flat': must be one of"):
        null.NullSpec(pattern="flat")
    with pytest.raises(ValueError, match="beds = 2: must be >= 3"):
        null.NullSpec(beds=2)


def test_check_null_main_writes_the_table_of_its_spec(tmp_path):
    null = importlib.import_module("reliability.check_null")
    assert null.main(["--sets", "1", "--workers", "1", "--bootstrap", "20", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "check_null_none.md").read_text()
    assert "step noise 20 m/s^2" in text and "5% in k, 8% in c" in text and "| (c) |" in text
    assert len((tmp_path / "check_null_none.csv").read_text().splitlines()) == 2


def test_ensembles_resampled_interval_narrows_with_the_ensemble():
    ens = importlib.import_module("reliability.run")
    assert ens.realizations_needed(0.2, 8) == 32 and ens.realizations_needed(math.inf, 8) is None
    drops = []
    for seed in range(8):  # beds that differ: d1 alternates between realizations
        drops += synthetic_drops(d1=(0.02, 0.045)[seed % 2], seeds=(seed,), n_speeds=8, dt=5e-4)
    res = analyze(drops, AnalysisOptions(n_bootstrap=20))
    rows = ens.summarize(res, sizes=(2, 4, 16), n_resamples=200)
    assert [r["ensemble_size"] for r in rows] == [2, 4, 8] * 2  # 16 > the 8 run: the 8 instead
    width = {r["ensemble_size"]: r["ci95_half_width_rel"] for r in rows if r["quantity"] == "d1/D_b"}
    assert width[2] > width[4] > width[8]
    assert 1.5 < width[2] / width[8] < 2.7, width  # about sqrt(4) = 2
    d1 = rows[0]
    assert d1["pooled"] == pytest.approx(1 / (res.c * res.diameter))
    assert d1["needed_from_resampling"] == ens.realizations_needed(width[8], 8)
    assert "| d1/D_b |" in ens.to_markdown(rows, res, "synthetic", n_resamples=200)


def test_convergence_only_picks_fields_and_values_and_pairs_shared_beds():
    conv = importlib.import_module("convergence.run")
    assert conv.parse_only(["bed.width=0.512", "bed.fill_depth"]) == {"bed.width": (0.512,), "bed.fill_depth": None}
    assert conv.parse_only(["solver.iterations=30", "solver.iterations=120"]) == {"solver.iterations": (30, 120)}
    for bad, why in (("bed.foo", "unknown field"), ("bed.width=0.3", "not one of the values"),
                     ("bed.width=wide", "must be a number")):
        with pytest.raises(ValueError, match=why):
            conv.parse_only([bad])
    from bed2d.spec import Config
    base = Config()
    assert conv.shares_beds(conv.vary(base, "solver.iterations", 120), base.replace(bed={"seed": 7}))
    assert not conv.shares_beds(conv.vary(base, "solver.dt", 5e-5), base)
    assert not conv.shares_beds(conv.vary(base, "bed.width", 0.512), base)
    fill = next(v for v in conv.VARIATIONS if v.field == "bed.fill_depth")
    deep = fill.configure(base, 0.144)  # the deeper bed takes the iterations it needs; the default stays itself
    assert (deep.bed.fill_depth, deep.solver.iterations) == (0.144, 120) and fill.configure(base, 0.072) == base
    assert fill.label(0.144) == "fill_depth=0.144 (iterations=120)"
    assert [conv.ratio_verdict(*x) for x in ((0.97, 1.04), (0.9, 0.98), (0.9, 1.03))] == [
        "within 5 %", "changes", "not resolved"]


def test_check_on_drops_that_cannot_carry_the_analysis_fails_with_its_reason(tmp_path, cache_dir, capsys):
    from conftest import tiny_config
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_config().to_toml())
    code = main(["check", "--config", str(path), "--out", str(tmp_path / "o"), "--seeds", "1", "--heights", "3",
                 "--quiet", "--workers", "1", "--cache-dir", str(cache_dir)])
    out = capsys.readouterr().out
    assert code == 1 and re.search(r"^analysis .*FAIL .*fewer than 2 fixed depths are reached", out, re.M), out
    table = json.loads((tmp_path / "o" / "check.json").read_text())
    assert [t["label"] for t in table] == ["analysis"] and not table[0]["passed"]


def test_depth_grows_with_density_reads_the_exponent_of_paired_drops():
    from bed2d.analysis.trends import depth_grows_with_density
    rng = np.random.default_rng(1)
    heights = [0.0, 0.05, 0.1, 0.2]
    light = [(seed, h, 0.01 + 0.05 * h) for seed in (1, 2, 3, 4) for h in heights]
    heavy = [(seed, h, d * 2 ** 0.7 * (1 + 0.03 * rng.standard_normal())) for seed, h, d in light]
    t = depth_grows_with_density(heavy, light, 2.0)
    b, lo, hi = map(float, re.findall(r"-?\d+\.\d+", t.measured)[:3])
    assert t.passed and lo < 0.7 < hi and abs(b - 0.7) < 0.05 and "over 4 beds" in t.measured
    same = [(seed, h, d * (1 + 0.03 * rng.standard_normal())) for seed, h, d in light]
    assert not depth_grows_with_density(same, light, 2.0).passed  # no density dependence: b about 0
    assert not depth_grows_with_density(heavy[:4], light, 2.0).passed  # one bed: no interval


def test_denser_bed_check_reads_the_depth_ratio_of_paired_drops_on_denser_beds():
    from bed2d.analysis.trends import denser_bed_stops_shallower
    rng = np.random.default_rng(2)
    heights = [0.0, 0.05, 0.1, 0.2]
    loose = [(seed, h, 0.01 + 0.05 * h, 0.80) for seed in (1, 2, 3, 4) for h in heights]
    dense = [(seed, h, d * 0.7 * (1 + 0.03 * rng.standard_normal()), 0.84) for seed, h, d, _ in loose]
    t = denser_bed_stops_shallower(loose, dense)
    ratio, lo, hi = map(float, re.findall(r"\d+\.\d+", t.measured)[:3])
    assert t.passed and lo < 0.7 < hi and abs(ratio - 0.7) < 0.03 and "0.840 against 0.800" in t.measured
    same = [(seed, h, d * (1 + 0.03 * rng.standard_normal()), p) for seed, h, d, p in dense]
    assert not denser_bed_stops_shallower(loose, [(s, h, d / 0.7, p) for s, h, d, p in same]).passed  # no effect
    looser = [(s, h, d, 0.78) for s, h, d, _ in dense]
    assert not denser_bed_stops_shallower(loose, looser).passed    # shallower, but not on a denser bed
    assert not denser_bed_stops_shallower(loose, dense[:4]).passed  # one bed: no interval


def test_sharper_nose_check_reads_the_depth_ratio_of_paired_drops_and_only_those_pairs():
    from bed2d.analysis.trends import paired_log_ratio, sharper_nose_goes_deeper
    rng = np.random.default_rng(3)
    heights = [0.0, 0.1, 0.2]
    disk = [(seed, h, 0.01 + 0.05 * h) for seed in (1, 2, 3) for h in heights]
    nose = [(seed, h, d * 1.4 * (1 + 0.03 * rng.standard_normal())) for seed, h, d in disk]
    t = sharper_nose_goes_deeper(disk, nose)
    ratio, lo, hi = map(float, re.findall(r"\d+\.\d+", t.measured)[:3])
    assert t.passed and lo < 1.4 < hi and abs(ratio - 1.4) < 0.05 and "over 3 beds" in t.measured
    assert not sharper_nose_goes_deeper(disk, [(s, h, d * 0.9) for s, h, d in disk]).passed   # shallower
    assert not sharper_nose_goes_deeper(disk, nose[:3]).passed   # one bed: no interval
    # only pairs from the same bed and height count, and only from h > 0: a lone drop or a height 0 changes nothing
    extra = nose + [(4, 0.1, 1.0), (1, 0.3, 1.0), (2, 0.0, 1.0)]
    assert paired_log_ratio(disk, extra) == paired_log_ratio(disk, nose)


def test_the_intrusion_check_reads_each_speed_against_the_next_on_the_same_beds():
    from bed2d.analysis.trends import force_grows_with_speed
    rng = np.random.default_rng(4)
    speeds = (0.1, 0.4, 1.0)
    forces = [(seed, v, (1 + 3 * v**2) * (1 + 0.05 * rng.standard_normal())) for seed in (1, 2, 3, 4) for v in speeds]
    t = force_grows_with_speed(forces, v_c=0.1)
    assert t.passed and t.label == "(j)" and t.measured.count("over 4 beds") == 2 and "F(4 V_c)/F(1 V_c)" in t.measured
    flat = [(s, v, f if v < 1.0 else f / 4) for s, v, f in forces]   # the fastest speed pushes less
    assert not force_grows_with_speed(flat, v_c=0.1).passed
    assert not force_grows_with_speed([f for f in forces if f[0] == 1], v_c=0.1).passed   # one bed: no interval
    assert not force_grows_with_speed([], v_c=0.1).passed


def test_the_nose_check_with_no_disk_at_rest_fails_without_a_drop(tmp_path):
    from conftest import tiny_config
    from bed2d.execution.pipelines import shape_trend
    from bed2d.execution.sweep import SweepSpec
    t = shape_trend(tiny_config(), [], SweepSpec(seeds=(1, 2)), tmp_path / "nose")
    assert not t.passed and t.label == "(i)" and "no drop of the disk at rest" in t.measured
    assert not (tmp_path / "nose").exists()


def test_an_arm_with_a_drop_not_at_rest_fails_its_row_and_counts_the_drops(tmp_path):
    from types import SimpleNamespace
    from bed2d.execution.pipelines import failed_arm
    from bed2d.execution.sweep import SweepResult
    at_rest, stuck = SimpleNamespace(ok=True), SimpleNamespace(ok=False)
    assert failed_arm(SweepResult([at_rest, at_rest], [], 2, 0), "(i)", "n", "the nose's", tmp_path) is None
    t = failed_arm(SweepResult([at_rest, stuck], [("k", "raised")], 2, 0), "(i)", "n", "the nose's", tmp_path)
    assert not t.passed and t.label == "(i)" and t.measured == f"2 of the nose's drops failed (in {tmp_path})"


def test_check_with_every_arm_drops_a_lighter_projectile_denser_beds_a_nose_and_a_driven_disk_beside_it(
        tmp_path, cache_dir, capsys):
    from conftest import tiny_config
    from bed2d.analysis.intrusion import intrusion_records, mean_force
    from bed2d.analysis.trends import (INTRUSION_SPEEDS, INTRUSION_WINDOW, NOSE_HALF_ANGLE, denser_bed_stops_shallower,
                                       depth_grows_with_density, force_grows_with_speed, sharper_nose_goes_deeper)
    from bed2d.record import load_runs
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_config().to_toml())
    code = main(["check", "--config", str(path), "--out", str(tmp_path / "o"), "--seeds", "1", "2", "3",
                 "--heights", "4", "--quiet", "--bootstrap", "50", "--cache-dir", str(cache_dir), "--scaling",
                 "--packing", "--shapes", "--intrusion", "--workers", "1"])
    table = {t["label"]: t for t in json.loads((tmp_path / "o" / "check.json").read_text())}
    assert list(table) == LABELS + ["(g)", "(h)", "(i)", "(j)"]
    assert code == (0 if all(t["passed"] for t in table.values()) else 1)  # exit 1 exactly when a row fails
    runs = load_runs(tmp_path / "o")
    light = load_runs(tmp_path / "o-lighter")
    assert {r.config.projectile.density for r in light} == {tiny_config().projectile.density / 2}
    drops = [[(r.config.bed.seed, r.config.drop.height, r.summary.final_depth) for r in rs] for rs in (runs, light)]
    assert table["(g)"]["measured"] == depth_grows_with_density(*drops, 2.0).measured
    dense = load_runs(tmp_path / "o-denser")
    assert {r.config.bed.pour_friction for r in dense} == {0.0} and {r.config.bed.seed for r in dense} == {1, 2, 3}
    drops = [[(r.config.bed.seed, r.config.drop.height, r.summary.final_depth, r.bed_stats["packing_fraction"])
              for r in rs] for rs in (runs, dense)]
    assert table["(h)"]["measured"] == denser_bed_stops_shallower(*drops).measured
    nose = load_runs(tmp_path / "o-nose")   # the same beds, from the two highest heights
    assert {(r.config.projectile.shape, r.config.projectile.half_angle, r.config.projectile.rotation)
            for r in nose} == {("nose", NOSE_HALF_ANGLE, "fixed")}
    assert sorted({r.config.drop.height for r in nose}) == sorted({r.config.drop.height for r in runs})[-2:]
    assert {r.config.bed.seed for r in nose} == {1, 2, 3} and len(nose) == 6
    drops = [[(r.config.bed.seed, r.config.drop.height, r.summary.final_depth) for r in rs] for rs in (runs, nose)]
    assert table["(i)"]["measured"] == sharper_nose_goes_deeper(*drops).measured
    assert table["(i)"]["passed"]   # on the tiny bed too the nose goes deeper (test_shapes: 18.6 mm against 7.5)
    driven = intrusion_records(load_runs(tmp_path / "o-driven"))   # the same beds, at each speed, to 1.5 D_b
    v_c = math.sqrt(tiny_config().bed.gravity * tiny_config().projectile.diameter)
    assert sorted({round(r.speed / v_c, 6) for r in driven}) == list(INTRUSION_SPEEDS) and len(driven) == 9
    d_b = tiny_config().projectile.diameter
    forces = [(r.seed, r.speed, mean_force(r, INTRUSION_WINDOW[0] * d_b, INTRUSION_WINDOW[1] * d_b)) for r in driven]
    assert table["(j)"]["measured"] == force_grows_with_speed(forces, v_c).measured
    printed = capsys.readouterr().out
    assert "(g)" in printed and "(h)" in printed and "(i)" in printed and "(j)" in printed
    frictionless = tiny_config(bed={"friction": 0.0, "wall_friction": 0.0}, projectile={"friction": 0.0})
    path.write_text(frictionless.to_toml())
    assert main(["check", "--config", str(path), "--out", str(tmp_path / "f"), "--packing", "--quiet"]) == 2
    assert "bed.friction = 0: check --packing pours denser beds at friction 0" in capsys.readouterr().err
    path.write_text(tiny_config(projectile={"shape": "plate", "aspect": 0.25}).to_toml())
    assert main(["check", "--config", str(path), "--out", str(tmp_path / "p"), "--shapes", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "projectile.shape = 'plate': check --shapes compares a nose with" in err
    path.write_text(tiny_config(solver={"engine": "box2d"}).to_toml())
    assert main(["check", "--config", str(path), "--out", str(tmp_path / "b"), "--intrusion", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "solver.engine = 'box2d', projectile.shape = 'disk': check --intrusion" in err
