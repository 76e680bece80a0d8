"""The analysis on synthetic drops integrated from the force law with known k and d1, plus noise."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bed2d.analysis import forcelaw
from bed2d.analysis import AnalysisOptions, DropData, PooledFit, analyze, depth_drift_interval, pooled_ratios
from bed2d.record.trajectory import Trajectory, summarize

D_B = 0.016
K_OVER_M = 500.0   # 1/s^2
D1 = 0.03          # m
NOISE = 40.0       # m/s^2 per step: collisional noise on a, like the simulation's raw a


def synthetic_drops(k_over_m=K_OVER_M, d1=D1, noise=NOISE, seeds=(0, 1), n_speeds=10, dt=1e-4, g=9.81,
                    max_speed=2.6):
    drops = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        for v0 in np.linspace(0.0, max_speed, n_speeds):
            law = forcelaw.integrate(v0, k_over_m, d1, dt, g=g)
            moving = law["t"] < law["t_stop"]
            a = law["a"] + np.where(moving, rng.normal(0, noise, len(law["t"])), 0.0)
            traj = Trajectory(t=law["t"], z=law["z"], v=law["v"], a=a, f_contact=np.zeros_like(a),
                              x=np.zeros_like(a), mass=1.0, diameter=D_B, height=v0**2 / (2 * g),
                              rest_speed=0.02, smoothing_time=0.004, gravity=g)
            s = summarize(traj)
            drops.append(DropData(t=traj.t, z=traj.z, v=traj.v, a=traj.a, a_smooth=traj.a_smooth, diameter=D_B,
                                  height=traj.height, impact_speed=v0, final_depth=s.final_depth,
                                  stop_time=s.stop_time, accel_jump=s.accel_jump, seed=seed, gravity=g))
    return drops


@pytest.fixture(scope="module")
def result():
    # 4 x 10 drops: with 20, the deepest fixed depth (1.25 D_b, reached slowly) has a 6 % standard error
    return analyze(synthetic_drops(seeds=(0, 1, 2, 3)), AnalysisOptions(n_bootstrap=100))


def test_final_depth_solution_matches_integration():
    for v0 in (0.0, 1.0, 3.0):
        law = forcelaw.integrate(v0, K_OVER_M, D1, 1e-5, g=9.81)
        assert math.isclose(law["final_depth"], forcelaw.final_depth(v0, K_OVER_M, D1, g=9.81), rel_tol=1e-4)


def test_recovers_d1_and_k(result):
    assert abs(result.drag_length / D1 - 1) < 0.05, result.drag_length
    assert abs(result.k_over_m / K_OVER_M - 1) < 0.05, result.k_over_m
    lo, hi = result.to_json()["drag"]["d1_ci95"]
    assert lo < D1 < hi
    lo, hi = result.to_json()["friction"]["k_over_m_ci95"]
    assert lo < K_OVER_M < hi


def test_recovers_the_law_under_another_gravity():
    """Every a + g of the analysis uses the drops' own g: at twice Earth's it still finds k and d1."""
    res = analyze(synthetic_drops(seeds=(0, 1, 2, 3), g=2 * 9.81, k_over_m=2 * K_OVER_M),
                  AnalysisOptions(n_bootstrap=50), close=True)
    assert res.gravity == 2 * 9.81 and res.T_c == pytest.approx(math.sqrt(D_B / (2 * 9.81)))
    assert abs(res.drag_length / D1 - 1) < 0.05 and abs(res.k_over_m / (2 * K_OVER_M) - 1) < 0.05
    assert res.to_json()["friction"]["(k/m)/(g/D_b)"] == pytest.approx(res.k_over_m * D_B / (2 * 9.81))
    paper = res.closure.closures["paper"]
    assert paper.summary()["final_depth_in_sample"]["median"] < 0.05  # the law integrates under the same g
    assert res.closure.to_json(D_B)["law"]["g"] == 2 * 9.81


def test_every_law_of_the_analysis_reads_the_drops_gravity():
    """Exact-law drops at g0 and at 2 g0, alike in every dimensionless number (k/m and the impact speeds
    scaled with g): the predicted final depths and the friction form's d0 come out the same."""
    out = {}
    for g in (9.81, 2 * 9.81):
        drops = synthetic_drops(seeds=(0, 1, 2), noise=0.0, g=g, k_over_m=K_OVER_M * g / 9.81,
                                max_speed=2.6 * math.sqrt(g / 9.81))
        out[g] = analyze(drops, AnalysisOptions(n_bootstrap=20)).to_json()
    for j in out.values():
        assert j["predicted_depth_rel_error_rms"] < 0.01
    d0 = [j["friction"]["form_d0/D_b"] for j in out.values()]
    assert d0[1] == pytest.approx(d0[0], rel=0.03)


def test_drops_under_different_gravity_are_not_mixed():
    from bed2d.analysis import AnalysisError
    with pytest.raises(AnalysisError, match="bed.gravity takes 4.9, 9.81"):
        analyze(synthetic_drops(seeds=(0,), n_speeds=4) + synthetic_drops(seeds=(1,), n_speeds=4, g=4.9))


def test_per_depth_fits_agree(result):
    j = result.to_json()
    for p in j["fixed_depths"]:
        assert p["n_drops"] >= 4
        assert abs(p["c_alone"] * D1 - 1) < 0.15, p
    lo, hi = j["drag"]["depth_drift_ci95"]
    assert abs(j["drag"]["depth_drift"] - 1) < 0.15 and lo < 1 < hi, j["drag"]


def test_depth_scatter_on_the_exact_law_is_explained_by_the_errors(result):
    sc = result.to_json()["drag"]["depth_scatter"]
    assert sc["dof"] == 3 and sc["p"] > 0.05 and sc["tau_ci95"][0] == 0.0, sc


def test_depth_scatter_measures_a_spread_beyond_the_errors():
    from scipy import stats
    from bed2d.analysis import depth_scatter
    c = np.array([0.7, 0.3] * 4)
    sc = depth_scatter(c, np.full(8, 0.01))  # errors far below the spread: tau is its standard deviation
    assert abs(sc.tau / np.std(c, ddof=1) - 1) < 0.01 and sc.tau_ci95[0] < sc.tau < sc.tau_ci95[1], sc
    assert sc.p < 1e-6 and abs(sc.mean - 0.5) < 1e-9
    w = 1 / (0.01**2 + sc.tau_ci95[1] ** 2)  # the upper end is where Q falls to its 2.5 % quantile
    assert math.isclose(np.sum(w * (c - 0.5) ** 2), stats.chi2.ppf(0.025, 7), rel_tol=1e-6)
    assert depth_scatter(c, np.full(8, 1.0)).tau == 0.0  # errors that explain the spread
    assert math.isnan(depth_scatter([0.5, 0.6], [0.1, 0.1]).tau)  # fewer than 3 depths


def drifting_drops(c_of_depth, seeds=(0, 1), n_speeds=10, dt=1e-4):
    """Drops under a + g = (k/m)|z| + c(|z|) v^2: a drag that changes with depth."""
    def rhs(t, y):
        return [y[1], -9.81 + K_OVER_M * abs(y[0]) + c_of_depth(abs(y[0])) * y[1] ** 2]

    def stopped(t, y):
        return y[1]
    stopped.terminal, stopped.direction = True, 1
    drops = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        for v0 in np.linspace(0.0, 2.6, n_speeds):
            sol = solve_ivp(rhs, (0, 1), [0.0, -v0 - 1e-9], events=stopped, dense_output=True, max_step=dt,
                            rtol=1e-9, atol=1e-12)
            t_stop = float(sol.t_events[0][0])
            t = np.arange(0, t_stop + 0.02, dt)
            z, v = sol.sol(np.minimum(t, t_stop))
            moving = t < t_stop
            v = np.where(moving, v, 0.0)
            a = np.where(moving, rhs(0, [z, v])[1] + rng.normal(0, NOISE, len(t)), 0.0)
            traj = Trajectory(t=t, z=z, v=v, a=a, f_contact=np.zeros_like(a), x=np.zeros_like(a), mass=1.0,
                              diameter=D_B, height=v0**2 / (2 * 9.81), rest_speed=0.02, smoothing_time=0.004)
            s = summarize(traj)
            drops.append(DropData(t=t, z=z, v=v, a=a, a_smooth=traj.a_smooth, diameter=D_B, height=traj.height,
                                  impact_speed=v0, final_depth=s.final_depth, stop_time=s.stop_time,
                                  accel_jump=s.accel_jump, seed=seed))
    return drops


def test_a_drag_that_weakens_with_depth_shows_as_drift():
    # c falls from 1/D1 at the surface to a third of it at 1 D_b, as in the 2D beds; 20 speeds,
    # since on 10 the drift's interval (Fieller, depths independent) reaches 1
    res = analyze(drifting_drops(lambda s: (1 / D1) * np.exp(-s * math.log(3) / D_B), n_speeds=20),
                  AnalysisOptions(n_bootstrap=100))
    drift, (lo, hi) = res.depth_drift, res.depth_drift_ci95
    assert 0.3 < drift < 0.75 and hi < 1, (drift, lo, hi)
    from bed2d.analysis.trends import check_trends
    (c,) = [t for t in check_trends(res) if t.label == "(c)"]
    # a drag that weakens with depth is still a drag: (c) holds and reports the drift beside it
    assert c.passed and "deep/shallow half" in c.measured and "spread beyond errors" in c.measured, c


def test_consequences(result):
    laws = result.laws
    # Delta a = -g + (k/m) d (the paper), exact for the law
    assert abs(laws.accel_jump_vs_depth.slope / K_OVER_M - 1) < 0.1
    assert abs(laws.accel_jump_vs_depth.intercept + 9.81) < 2.0
    assert laws.predicted_depth_rel_error_rms < 0.02
    assert laws.depth_vs_speed.r2 > 0.95
    assert laws.stop_time.slowest > laws.stop_time.fast_mean
    # forcelaw.json carries the same numbers under its documented keys
    j = result.to_json()
    assert j["accel_jump_vs_depth"]["slope"] == laws.accel_jump_vs_depth.slope
    assert j["stop_time"]["fast_mean/T_c"] == laws.stop_time.fast_mean / result.T_c


def test_one_d1_and_a_depth_dependent_drag_are_told_apart():
    # the same drops, once under one d1 and once under a drag that is strong above 0.8 D_b and
    # weak below it: the per-depth fits must find one value in the first and two in the second
    speeds, seeds = 16, (0, 1)
    exact = analyze(drifting_drops(lambda s: 1 / D1, seeds=seeds, n_speeds=speeds), AnalysisOptions(n_bootstrap=60))
    step = analyze(drifting_drops(lambda s: np.where(s < 0.8 * D_B, 1.5, 0.5) / D1, seeds=seeds, n_speeds=speeds),
                   AnalysisOptions(n_bootstrap=60))
    assert exact.depth_scatter.p > 0.01 and exact.depth_drift_ci95[0] < 1 < exact.depth_drift_ci95[1]
    assert step.depth_scatter.p < 0.01 and step.depth_drift_ci95[1] < 1, (step.depth_scatter, step.depth_drift_ci95)
    shallow, deep = step.fixed_depths[0].c, step.fixed_depths[-1].c
    assert shallow > 2 * deep, (shallow, deep)


def test_needs_enough_drops():
    from bed2d.analysis import AnalysisError
    with pytest.raises(AnalysisError, match="at least 3 drops"):
        analyze(synthetic_drops(seeds=(0,), n_speeds=2))
    assert not issubclass(AnalysisError, ValueError)  # a ValueError from numpy is a bug, not bad input


@pytest.mark.slow
def test_analysis_of_real_drops(tiny_reproduce):
    """A small real set of drops on the tiny bed runs through the whole pipeline (its rerun, which reuses
    every drop and gives the same numbers: tests/test_commands.py)."""
    sweep, res, paths = tiny_reproduce.sweep, tiny_reproduce.result, tiny_reproduce.paths
    assert not sweep.failed and len(sweep.runs) == 12
    j = json.loads(paths["forcelaw.json"].read_text())
    assert j["drag"]["c"] == res.c and j["friction"]["k_over_m"] == res.k_over_m  # the file is the result
    lo, hi = j["drag"]["c_ci68"]
    assert 0 < lo <= res.c <= hi and res.k_over_m_ci68[0] <= res.k_over_m <= res.k_over_m_ci68[1]
    assert f"| drag length d1 | {res.drag_length * 1e2:.3g} cm |" in paths["summary.md"].read_text()
    for name in ("figure1.png", "figure2.png", "figure3.png", "figure4.png"):
        assert paths[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the closed law: in the file, with the closure summary.md states
    law = j["law"]
    assert law["depth"][0] == 0 and len(law["depth"]) == len(law["F_over_m"]) == len(law["c"])
    assert 0 < law["entry_speed_ratio"] <= 1 and set(j["laws"]) == {"tabulated", "paper", "paper_entry"}
    out_of_sample = law["closure"]["final_depth_out_of_sample"]
    assert f"leaving one bed out, the law '{law['fitted_form']}' gives back the final depths to " \
           f"{out_of_sample['median']:.1%} median" in paths["summary.md"].read_text()
    assert len(j["entry_transient"]["per_speed"]) == 6
    for csv_name in ("figure1.csv", "figure2.csv", "figure3a.csv", "figure3b.csv", "runs.csv"):
        assert (tiny_reproduce.out / csv_name).exists()


def test_result_does_not_depend_on_drop_order():
    drops = synthetic_drops(n_speeds=5)
    a = analyze(drops, AnalysisOptions(n_bootstrap=30)).to_json()
    b = analyze(drops[::-1], AnalysisOptions(n_bootstrap=30)).to_json()
    assert a["drag"]["c_ci68"] == b["drag"]["c_ci68"] and a["friction"]["k_over_m"] == b["friction"]["k_over_m"]


def test_error_between_realizations_sees_what_the_drop_bootstrap_misses():
    # beds that differ (d1 alternates between realizations) against beds that do not
    alike = analyze(synthetic_drops(seeds=(0, 1, 2, 3), n_speeds=8), AnalysisOptions(n_bootstrap=100)).to_json()
    differ = []
    for seed in range(4):
        differ += synthetic_drops(d1=(0.02, 0.045)[seed % 2], seeds=(seed,), n_speeds=8)
    differ = analyze(differ, AnalysisOptions(n_bootstrap=100)).to_json()
    assert alike["drag"]["n_realizations"] == differ["drag"]["n_realizations"] == 4
    true_se = np.std([1 / 0.02, 1 / 0.045] * 2, ddof=1) / 2  # of the beds' own 1/d1
    se = differ["drag"]["c_se_realizations"]
    assert 0.5 * true_se < se < 2 * true_se, (se, true_se)
    assert se > 1.5 * differ["drag"]["c_std"], differ["drag"]  # the drop bootstrap is too narrow
    assert alike["drag"]["c_se_realizations"] < se / 3, alike["drag"]
    assert differ["friction"]["k_over_m_se_realizations"] > 0
    # per depth, resampling whole realizations sees it too, and the drift's interval follows
    for a, d in zip(alike["fixed_depths"], differ["fixed_depths"]):
        assert d["c_alone_std_realizations"] > max(a["c_alone_std_realizations"], d["c_alone_std"]), (a, d)
    lo, hi = differ["drag"]["depth_drift_ci95"]
    assert lo < differ["drag"]["depth_drift"] < hi
    assert np.ptp(differ["drag"]["depth_drift_ci95"]) > np.ptp(alike["drag"]["depth_drift_ci95"])


def test_pooled_fit_of_every_realization_is_the_analysis(result):
    fit = PooledFit(result)
    assert fit.seeds == [0, 1, 2, 3]
    c, k = fit(fit.seeds)
    assert c == pytest.approx(result.joint["c"] * D_B, rel=1e-9)
    assert k == pytest.approx(result.k_over_m * D_B / 9.81, rel=1e-9)
    # a resample counts each realization as often as it is drawn
    assert np.allclose(fit([0, 0, 1, 1]), fit([0, 1]))
    assert not np.allclose(fit([0, 0, 1]), fit([0, 1]))


def test_pooled_ratios_pair_realizations_only_when_asked(result):
    unpaired = pooled_ratios(result, result, paired=False, n_resamples=200)
    lo, hi = unpaired["(k/m)/(g/D_b)_pooled_ratio_ci95"]
    assert lo < 1 < hi  # each side resamples its own realizations: the beds' noise shows
    shorter = analyze(synthetic_drops(d1=D1 / 2, seeds=(0, 1, 2, 3), dt=5e-4), AnalysisOptions(n_bootstrap=20))
    ratio = pooled_ratios(shorter, result, paired=True, n_resamples=100)
    lo, hi = ratio["D_b/d1_pooled_ratio_ci95"]
    assert 1.6 < lo < ratio["D_b/d1_pooled_ratio"] < hi < 2.4, ratio


def test_no_error_between_realizations_from_two_beds():
    j = analyze(synthetic_drops(seeds=(0, 1)), AnalysisOptions(n_bootstrap=20)).to_json()
    assert j["drag"]["n_realizations"] == 2 and math.isnan(j["drag"]["c_se_realizations"])
    assert all(math.isnan(p["c_alone_std_realizations"]) for p in j["fixed_depths"])
    # the drift's interval then rests on the bootstrap over drops alone
    assert all(math.isfinite(x) for x in j["drag"]["depth_drift_ci95"])


def test_depth_drift_interval_is_fiellers():
    z = 1.959964
    out = depth_drift_interval([1.0, 1.0, 2.0, 2.0], [0.1] * 4)
    sd = math.sqrt(0.02) / 2  # of each half's mean
    assert out["sigmas"] == pytest.approx(1.0 / math.hypot(sd, sd))
    for r in out["ci"]:  # the ends: deep - r shallow exactly z errors from 0
        assert (2.0 - r * 1.0) ** 2 == pytest.approx(z**2 * sd**2 * (1 + r**2), rel=1e-5)
    lo, hi = out["ci"]
    assert lo < 2 < hi
    # 1 inside exactly when the halves differ by less than z errors
    assert depth_drift_interval([1.0, 1.0, 1.19, 1.19], [0.1] * 4)["ci"][0] < 1  # 1.9 errors
    assert depth_drift_interval([1.0, 1.0, 1.21, 1.21], [0.1] * 4)["ci"][0] > 1  # 2.1 errors
    # the middle one of an odd number and unreached (NaN) depths take no part, as in depth_drift
    assert depth_drift_interval([1.0, 5.0, 2.0, float("nan")], [0.1, 9.0, 0.1, 0.1])["sigmas"] == \
        pytest.approx(1.0 / math.hypot(0.1, 0.1))
    assert depth_drift_interval([0.1, 0.1, 1.0, 1.0], [0.2] * 4)["ci"] == [-math.inf, math.inf]
    for c, std in (([1.0, 1.0], [0.1, float("nan")]), ([1.0], [0.1])):
        assert all(math.isnan(x) for x in depth_drift_interval(c, std)["ci"]), (c, std)


def test_depth_drift_interval_covers_the_true_ratio_95_percent_of_the_time():
    # independent per-depth values with the errors the check sees (30 % of c at the deepest depths)
    rng = np.random.default_rng(0)
    c_true, std = np.array([0.46, 0.46, 0.46, 0.46]), np.array([0.07, 0.08, 0.10, 0.14])
    misses = 0
    n = 4000
    for c in c_true + std * rng.standard_normal((n, 4)):
        lo, hi = depth_drift_interval(c, std)["ci"]
        misses += not lo <= 1 <= hi
    assert 0.035 < misses / n < 0.065, misses / n


def test_groups_csv_carries_the_error_over_realizations(result, tmp_path):
    import csv

    from bed2d.output.report import write_groups
    path = write_groups(tmp_path / "groups.csv", ["bed.friction"], [((0.5,), 40, 40, result)])
    row = next(csv.DictReader(path.open()))
    assert int(row["n_realizations"]) == result.n_realizations == 4
    assert float(row["k_over_m_se_realizations"]) == pytest.approx(result.k_over_m_se_realizations)
    assert float(row["d1_se_realizations_m"]) == pytest.approx(result.c_se_realizations / result.c ** 2)
    assert float(row["d1_se_realizations_m"]) > 0 and float(row["d1_m"]) == pytest.approx(result.drag_length)


def test_resamples_are_reproducible_draws_with_replacement_of_whole_groups():
    from bed2d.analysis import resamples
    seeds = [3, 5, 7, 11]
    draws = list(resamples(50, 1, seeds, range(9)))
    assert draws == list(resamples(50, 1, seeds, range(9)))          # a seed means the same resamples
    assert all(len(a) == 4 and len(b) == 9 for a, b in draws)
    assert {x for a, _ in draws for x in a} == set(seeds)              # every group drawn, nothing else
    assert any(len(set(a)) < 4 for a, _ in draws)                      # with replacement
    assert [a for a, _ in draws] != [a for (a,) in resamples(50, 1, seeds)]  # one generator for all groups
    assert all(len(a) == 2 for (a,) in resamples(5, 0, seeds, size=2))
