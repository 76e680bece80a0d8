"""The closed laws (energy-depth fits integrated back onto the drops) and the entry transient."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bed2d.analysis import DropData, forcelaw
from bed2d.analysis.closure import closure, compare_laws, energy_path, fit_law
from bed2d.analysis.laws import FORMS, FittedLaw, integrate_laws
from bed2d.analysis.transient import entry_transient
from bed2d.spec import G

from test_analysis import D1, D_B, K_OVER_M, synthetic_drops

FORM = {f.name: f for f in FORMS}


def entry_loss_drops(r=0.6, f0=3.0, k_over_m=K_OVER_M, d1=D1, seeds=(0, 1, 2), n_speeds=8, dt=1e-4):
    """Drops of the law with an entry loss: the speed falls from v0 to r v0 at contact, then
    dv/dt = g - F0 - k s - v^2/d1 (s the depth, v > 0 down); recorded as bed2d records them."""
    drops = []
    for seed in seeds:
        for v0 in np.linspace(0.0, 2.6, n_speeds):
            def rhs(t, y):
                return [y[1], G - f0 - k_over_m * y[0] - y[1] ** 2 / d1]

            def stop(t, y):
                return y[1]
            stop.terminal, stop.direction = True, -1
            sol = solve_ivp(rhs, (0, 2.0), [0.0, r * v0 + 1e-9], events=stop, dense_output=True, max_step=dt,
                            rtol=1e-10, atol=1e-12)
            t_stop = float(sol.t_events[0][0])
            t = np.arange(0.0, t_stop + 0.02, dt)
            s, v = np.where(t < t_stop, sol.sol(np.minimum(t, t_stop)), sol.sol(t_stop)[:, None])
            v = np.where(t < t_stop, v, 0.0)
            a = np.gradient(-v, t)
            drops.append(DropData(t=t, z=-s, v=-v, a=a, a_smooth=a, diameter=D_B, height=v0**2 / (2 * G),
                                  impact_speed=v0, final_depth=float(s[-1]), stop_time=t_stop, accel_jump=0.0,
                                  seed=seed))
    return drops


def test_the_paper_form_recovers_k_and_d1_and_closes_exactly():
    drops = synthetic_drops(noise=0.0, seeds=(0, 1, 2))
    law = fit_law(drops, FORM["paper"])
    p = law.parameters(D_B)
    assert p["k_over_m"] == pytest.approx(K_OVER_M, rel=0.02)
    assert p["d1"] == pytest.approx(D1, rel=0.02) and p["entry_speed_ratio"] == 1.0
    c = closure(drops, FORM["paper"], n_resamples=0)
    assert c.summary()["final_depth_in_sample"]["max"] < 0.01
    assert c.summary()["final_depth_out_of_sample"]["max"] < 0.01


def test_the_entry_form_recovers_the_entry_loss():
    # noise-free drops of the law itself: the fit gives back its numbers to the integration's accuracy
    law = fit_law(entry_loss_drops(r=0.6, f0=3.0), FORM["paper_entry"])
    p = law.parameters(D_B)
    assert p["entry_speed_ratio"] == pytest.approx(0.6, abs=1e-4)
    assert p["F0_over_m"] == pytest.approx(3.0, rel=1e-3) and p["k_over_m"] == pytest.approx(K_OVER_M, rel=1e-3)
    assert p["d1"] == pytest.approx(D1, rel=1e-3)


def test_a_held_drag_refits_the_rest_and_a_wrong_one_closes_worse():
    drops = entry_loss_drops(r=0.6, f0=3.0)
    held = fit_law(drops, FORM["paper_entry"], drag=1 / D1).parameters(D_B)
    assert held["d1"] == pytest.approx(D1, rel=1e-9) and held["entry_speed_ratio"] == pytest.approx(0.6, abs=1e-4)
    assert held["F0_over_m"] == pytest.approx(3.0, rel=1e-3) and held["k_over_m"] == pytest.approx(K_OVER_M, rel=1e-3)
    right, wrong = (closure(drops, FORM["paper_entry"], n_resamples=0, drag=c).summary()["final_depth_out_of_sample"]
                    for c in (1 / D1, 4 / D1))
    assert right["median"] < 1e-3 and wrong["median"] > 10 * right["median"]
    with pytest.raises(ValueError, match="drag = .*one c"):
        fit_law(drops, FORM["tabulated"], drag=1 / D1)


def test_the_energy_rows_hold_exactly_on_the_law_from_contact_to_rest():
    """Every row of the energy-depth equation, the first (s = 0) and the rest point (K = 0) among them,
    is satisfied by the true parameters of an exact drop."""
    r, f0 = 0.6, 3.0
    for d in entry_loss_drops(r=r, f0=f0, seeds=(0,), n_speeds=4)[1:]:
        path = energy_path(d, FORM["paper_entry"], np.zeros(0))
        residual = path.X @ np.array([r * r, f0, K_OVER_M, 1 / D1]) - path.y
        assert np.abs(residual).max() < 1e-4 * np.abs(path.y).max()
        assert path.y[-1] != 0 and len(path.y) >= 3


def test_the_tabulated_law_closes_on_the_law_it_tabulates():
    drops = entry_loss_drops(r=0.7, f0=2.0)
    c = closure(drops, FORM["tabulated"], n_resamples=20)
    s = c.summary()
    assert s["final_depth_in_sample"]["median"] < 0.02 and s["final_depth_in_sample"]["max"] < 0.06
    assert c.law.entry_speed_ratio == pytest.approx(0.7, abs=0.05)
    assert np.all(np.diff(c.law.F_coef) >= -1e-9)  # F/m never falls with depth
    band = c.profile_ci68
    assert len(band["F_over_m"][0]) == len(c.law.grid) and band["n_resamples"] == 20


def test_a_grid_point_no_drop_reaches_takes_the_c_of_the_deepest_one_reached():
    drops = entry_loss_drops(r=0.7, f0=2.0)
    law = fit_law(drops, FORM["tabulated"])
    reach = max(d.final_depth for d in drops)
    beyond = law.grid > reach
    assert beyond.sum() == 1 and law.grid[-2] < reach   # the grid's last point: below every final depth
    assert law.c_coef[-1] == law.c_coef[-2]


def test_the_paper_law_misses_drops_with_an_entry_loss():
    comp = compare_laws(entry_loss_drops(r=0.6, f0=3.0), n_resamples=0)
    paper = comp.closures["paper"].summary()["final_depth_in_sample"]["median"]
    assert paper > 0.1 and comp.best.law.form.name != "paper"


def test_law_integration_matches_the_exact_solution_and_is_converged_in_dt():
    law = FittedLaw(form=FORM["paper"], grid=np.zeros(0), F_coef=np.array([K_OVER_M]),
                    c_coef=np.array([1 / D1]), entry_speed_ratio=1.0, gravity=G)
    v0 = np.array([0.0, 1.0, 2.5])
    got = law.integrate(v0)["final_depth"]
    exact = [forcelaw.final_depth(v, K_OVER_M, D1, G) for v in v0]
    assert got == pytest.approx(exact, rel=1e-3)
    half = law.integrate(v0, dt=5e-5)["final_depth"]
    assert half == pytest.approx(got, rel=1e-4)


def test_the_written_law_is_integrable_without_bed2d():
    """forcelaw.json's "law": integrate its tables by the stated rule and get its closure back."""
    drops = entry_loss_drops(r=0.65, f0=2.0)
    written = compare_laws(drops, n_resamples=0).to_json(D_B)["law"]
    depth, F, c, r = (np.array(written[k]) for k in ("depth", "F_over_m", "c", "entry_speed_ratio"))

    def final_depth(v0):
        def rhs(t, y):  # s, v; np.interp is linear between points and constant beyond the ends
            return [y[1], G - np.interp(y[0], depth, F) - np.interp(y[0], depth, c) * y[1] ** 2]

        def stop(t, y):
            return y[1]
        stop.terminal, stop.direction = True, -1
        sol = solve_ivp(rhs, (0, 5.0), [0.0, float(r) * v0 + 1e-9], events=stop, max_step=1e-4, rtol=1e-9)
        return sol.y[0, -1]
    err = np.array([final_depth(d.impact_speed) / d.final_depth - 1 for d in drops])
    closure_ = written["closure"]
    assert np.median(np.abs(err)) == pytest.approx(closure_["final_depth_in_sample"]["median"], abs=2e-3)
    assert closure_["n_drops"] == len(drops) and closure_["n_realizations"] == 3
    assert closure_["final_depth_out_of_sample"]["median"] >= 0  # the headline, leaving one bed out
    assert written["units"] == {"depth": "m", "F_over_m": "m/s^2", "c": "1/m", "entry_speed_ratio": "1",
                                "g": "m/s^2"}
    assert written["g"] == G


def test_entry_transient_reads_the_speed_lost_at_contact():
    dt, v0 = 1e-4, 2.0
    t = np.arange(-0.001, 0.05, dt)
    v = np.where(t < 0, v0, np.where(t < 0.002, v0 - 0.4 * v0 * t / 0.002, 0.6 * v0 * (1 - (t - 0.002) / 0.048)))
    s = np.cumsum(v) * dt
    s -= s[np.searchsorted(t, 0)]
    a = -np.gradient(v, t)  # z is up: slowing on the way down is an upward acceleration
    d = DropData(t=t, z=-s, v=-v, a=a, a_smooth=a, diameter=D_B, height=v0**2 / (2 * G), impact_speed=v0,
                 final_depth=float(s[-1]), stop_time=0.05, accel_jump=0.0, seed=0)
    e = entry_transient(d)
    assert e.speed_ratio == pytest.approx(0.6, abs=0.03)
    assert e.duration == pytest.approx(0.002, abs=0.0008)
    assert e.peak == pytest.approx(0.4 * v0 / 0.002 + G, rel=0.05)
    rest = entry_transient(DropData(t=t, z=0 * t, v=0 * t, a=0 * t, a_smooth=0 * t, diameter=D_B, height=0.0,
                                    impact_speed=0.0, final_depth=0.0, stop_time=0.0, accel_jump=0.0, seed=0))
    assert math.isnan(rest.speed_ratio)


def test_a_law_that_cannot_stop_is_cut_at_its_caps():
    sinks = FittedLaw(form=FORM["paper"], grid=np.zeros(0), F_coef=np.array([0.0]), c_coef=np.array([0.0]),
                      entry_speed_ratio=1.0, gravity=G)   # nothing but gravity: it never stops
    by_depth = sinks.integrate([1.0], s_max=0.05)
    assert math.isnan(by_depth["stop_time"][0]) and 0.05 < by_depth["final_depth"][0] < 0.05 + 1.1e-4
    by_time = sinks.integrate([1.0], t_max=0.1)
    assert math.isnan(by_time["stop_time"][0])
    assert by_time["final_depth"][0] == pytest.approx(1.0 * 0.1 + G * 0.1 ** 2 / 2, rel=2e-3)


def test_drops_a_law_cannot_stop_count_against_its_z_score():
    """The z(t) rms is a median over every drop: one the law cannot stop is a failure, not left out."""
    drops = entry_loss_drops(r=0.6, f0=3.0)
    c = closure(drops, FORM["paper_entry"], n_resamples=0)
    assert c.summary()["not_stopped"] == 0 and c.summary()["z_rms/D_b_median"] < 0.01
    weak = FittedLaw(form=FORM["paper"], grid=np.zeros(0), F_coef=np.array([1.0]), c_coef=np.array([0.0]),
                     entry_speed_ratio=1.0, gravity=G)   # F = 1 m/s^2 per metre of depth: no drop stops in the caps
    from bed2d.analysis.closure import _z_rms, _z_times
    caps, t = {"t_max": 0.5, "s_max": 0.1}, _z_times(drops)
    z = _z_rms(weak.integrate([d.impact_speed for d in drops], t_out=t, **caps), drops, t)
    assert np.isinf(z).all()  # from rest too: gravity beats F within the caps
    bad = replace(c, z_rms=z)
    assert bad.summary()["not_stopped"] == int(np.isinf(z).sum())
    assert bad.summary()["z_rms/D_b_median"] == math.inf


def test_the_transient_table_errs_over_realizations_not_drops():
    """A second impact point on each bed is not another realization: the error must not shrink."""
    from bed2d.analysis.transient import transient_table
    drops = [d for d in entry_loss_drops(r=0.6, f0=3.0, seeds=(0, 1, 2), n_speeds=3) if d.impact_speed > 0]
    # the beds differ: each seed's drops lose a little more speed at entry
    drops = [replace(d, v=np.where(d.t > 0, d.v * (1 + 0.02 * d.seed), d.v)) for d in drops]
    one = transient_table(drops)
    two = transient_table(drops + [replace(d, label="x=0.003") for d in drops])
    for a, b in zip(one, two):
        assert b["n_drops"] == 2 * a["n_drops"] and b["n_realizations"] == a["n_realizations"] == 3
        assert b["speed_ratio_se"] == pytest.approx(a["speed_ratio_se"]) and a["speed_ratio_se"] > 0


def test_the_law_errs_over_realizations_by_the_fits_that_leave_one_out():
    ks = K_OVER_M * np.array([0.9, 1.0, 1.05, 1.1])   # each bed its own friction
    drops = [d for s, k in enumerate(ks) for d in entry_loss_drops(k_over_m=k, seeds=(s,), n_speeds=6)]
    c = closure(drops, FORM["paper_entry"], n_resamples=0)
    assert len(c.laws_out) == 4
    for seed, law in zip(range(4), c.laws_out):   # each fitted without its own bed, the others all in
        alone = fit_law([d for d in drops if d.seed != seed], FORM["paper_entry"])
        assert law.parameters(D_B)["k_over_m"] == pytest.approx(alone.parameters(D_B)["k_over_m"], rel=1e-9)
    k_out = np.array([law.parameters(D_B)["k_over_m"] for law in c.laws_out])
    se = c.parameters_se()
    assert se["k_over_m"] == pytest.approx(math.sqrt(3 / 4 * np.sum((k_out - k_out.mean()) ** 2)), rel=1e-9)
    naive = ks.std(ddof=1) / 2   # the beds' own spread: the jackknife is of that size, not of the drops'
    assert naive / 2.5 < se["k_over_m"] < 2.5 * naive
    same = [d for s in range(4) for d in entry_loss_drops(seeds=(s,), n_speeds=6)]
    assert max(closure(same, FORM["paper_entry"], n_resamples=0).parameters_se().values()) < 1e-6
    assert closure(drops[:12], FORM["paper_entry"], n_resamples=0).parameters_se() == {}   # 2 beds: no error


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_laws_integrated_together_give_each_law_alone(form):
    """The closure's fits that leave one bed out share one RK4 loop: each row must follow its own law."""
    drops = entry_loss_drops(r=0.6, f0=3.0, seeds=(0, 1, 2), n_speeds=5)
    grid = form.grid(drops)
    laws = [fit_law([d for d in drops if d.seed != s], form, grid) for s in (0, 1, 2)]
    laws[1] = replace(laws[1], F_coef=laws[1].F_coef * 1.5, c_coef=laws[1].c_coef * 0.5)  # laws that differ
    v0s = [np.array([0.0, 0.4, 1.1]), np.array([0.9]), np.array([0.2, 1.3])]
    t = np.linspace(0.0, 0.05, 11)
    together = integrate_laws(laws, v0s, t_out=t, s_max=0.2)
    for law, v0, got in zip(laws, v0s, together):
        alone = law.integrate(v0, t_out=t, s_max=0.2)
        for key in ("final_depth", "stop_time", "z"):
            np.testing.assert_allclose(got[key], alone[key], rtol=1e-12, atol=1e-15)
    assert together[1]["final_depth"][0] != pytest.approx(laws[0].integrate([0.9])["final_depth"][0], rel=1e-3)
    with pytest.raises(ValueError, match="one form and one depth grid"):
        integrate_laws([laws[0], fit_law(drops, FORMS[(FORMS.index(form) + 1) % len(FORMS)])], [[1.0], [1.0]])


def test_a_heavy_smoothness_straightens_the_tabulated_law():
    drops = entry_loss_drops(r=0.6, f0=3.0)
    grid = FORM["tabulated"].grid(drops)
    free = fit_law(drops, replace(FORM["tabulated"], smoothness=0.0), grid)
    stiff = fit_law(drops, replace(FORM["tabulated"], smoothness=1e4), grid)
    reached = grid <= max(d.final_depth for d in drops)   # past the deepest drop c is tied, F held by its floor
    assert np.abs(np.diff(stiff.c_coef[reached], 2)).max() * D_B < 1e-3
    assert np.abs(np.diff(stiff.F_coef[reached], 2)).max() / G < 1e-3
    assert np.abs(np.diff(free.c_coef[reached], 2)).max() > np.abs(np.diff(stiff.c_coef[reached], 2)).max()
    # the straight law F0 + k s with one c is what the drops hold: a heavy penalty still closes them
    c = closure(drops, replace(FORM["tabulated"], smoothness=1e4), n_resamples=0)
    assert c.summary()["final_depth_in_sample"]["max"] < 0.02


def test_cross_validation_picks_the_weight_that_predicts_the_beds_left_out_and_the_nested_closure_is_honest():
    from bed2d.analysis.closure import chosen_smoothness, nested_closure, smoothness_cv
    rng = np.random.default_rng(5)
    drops = [replace(d, final_depth=d.final_depth * (1 + 0.02 * rng.standard_normal()))
             for d in entry_loss_drops(r=0.6, f0=3.0, seeds=(0, 1, 2, 3), n_speeds=5)]
    rows = smoothness_cv(drops, (0.0, 0.1, 10.0))
    assert [r["smoothness"] for r in rows] == [0.0, 0.1, 10.0]
    best = min(r["out_of_sample_median"] for r in rows)
    assert chosen_smoothness(rows) in [r["smoothness"] for r in rows if r["out_of_sample_median"] == best]
    assert chosen_smoothness([{"smoothness": 0.0, "out_of_sample_median": 0.1},
                              {"smoothness": 3.0, "out_of_sample_median": 0.1}]) == 3.0   # a tie: the smoother
    nested = nested_closure(drops, (0.0, 10.0))
    assert np.isfinite(nested["depth_error_out"]).all() and set(nested["chosen"]) == {0, 1, 2, 3}
    assert nested["median"] < 0.1
    with pytest.raises(Exception, match="3 or more"):
        nested_closure([d for d in drops if d.seed < 2])
    with pytest.raises(Exception, match="2 or more"):
        smoothness_cv([d for d in drops if d.seed == 0])


def test_the_smoothness_study_writes_its_tables_and_refuses_two_beds(tmp_path, tiny_reproduce, capsys):
    import importlib
    import csv
    study = importlib.import_module("closure.run")
    drops = entry_loss_drops(r=0.6, f0=3.0, seeds=(0, 1, 2), n_speeds=5)
    from bed2d.analysis.closure import smoothness_cv
    rows = smoothness_cv(drops, (0.0, 1.0))
    n_swings = study.write_tables(drops, rows, 1.0, tmp_path)
    table = list(csv.DictReader((tmp_path / "closure_smoothness.csv").open()))
    assert [r["chosen"] for r in table] == ["False", "True"] and set(n_swings) == {"unpenalized", "default"}
    profile = list(csv.DictReader((tmp_path / "closure_profile.csv").open()))
    assert len(profile) == len(FORM["tabulated"].grid(drops)) and "c D_b default low" in profile[0]
    assert all(float(r["c D_b default low"]) <= float(r["c D_b default high"]) for r in profile)
    assert study.main(["--runs", str(tiny_reproduce.out / "runs"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "on 2 beds; needs 3" in err
