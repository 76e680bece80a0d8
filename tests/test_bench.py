"""The benchmark script's measurements do what they say (no timing targets here: those are the script's)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pymunk
import pytest

from bed2d.sim.drop import drop


@pytest.fixture(scope="module")
def bench():
    path = Path(__file__).parents[1] / "benchmarks" / "bench.py"
    spec = importlib.util.spec_from_file_location("bench", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_overhead_accounting_counts_every_step_and_restores_pymunk(bench, tiny, tiny_bed):
    step = pymunk.Space.step
    result = bench.drop_overhead(tiny_bed, tiny, repeats=2)
    assert pymunk.Space.step is step
    assert result["steps"] == drop(tiny_bed, tiny).steps
    for loop in result["loop"]:
        assert loop["in_step_s"] > 0 and loop["outside_step_s"] > 0
    assert len(result["callback"]) == 2  # one measurement per repeat
    assert math.isclose(1 + result["overhead_over_bare"],
                        (1 + result["outside_step_overhead"]) * (1 + result["force_callback_overhead"]))


def test_tiled_bed_doubles_and_cuts_the_bed(bench, tiny_bed):
    wide = bench.tiled_bed(tiny_bed, 2.0)
    inside = int(np.sum(tiny_bed.position[:, 0] + tiny_bed.radius <= tiny_bed.spec.width))
    assert wide.n_grains == tiny_bed.n_grains + inside  # the copy's grains that press into the wall are cut
    assert wide.spec.width == pytest.approx(2 * tiny_bed.spec.width)
    cut = bench.tiled_bed(tiny_bed, 0.75)
    assert 0 < cut.n_grains < tiny_bed.n_grains
    assert np.all(cut.position[:, 0] + cut.radius <= cut.spec.width)


def test_compare_pairs_drops_and_ignores_those_that_did_not_move(bench):
    ref = {"wall_s": 10.0, "steps": 1000, "depth": np.array([0.0, 0.01, 0.02]),
           "t_stop": np.array([0.1, 0.1, 0.2]), "d1/D_b": 1.0, "(k/m)/(g/D_b)": 2.0}
    faster = {**ref, "wall_s": 4.0, "steps": 800, "depth": np.array([0.005, 0.011, 0.022]),
              "t_stop": np.array([0.1, 0.1, 0.2]), "d1/D_b": 1.5, "(k/m)/(g/D_b)": 1.0, "ok": 3}
    c = bench.compare(ref, faster)
    assert c["speedup_per_drop"] == pytest.approx(2.5)
    assert c["speedup_per_step"] == pytest.approx(2.0)
    assert c["final_depth_mean_change"] == pytest.approx(0.1)
    assert c["d1_change"] == pytest.approx(0.5) and c["k_over_m_change"] == pytest.approx(-0.5)


def test_interleaved_speedup_runs_both_arms_on_one_bed(bench, tiny, tiny_bed, cache_dir, monkeypatch):
    monkeypatch.setenv("BED2D_CACHE_DIR", str(cache_dir))
    lever = tiny.replace(solver={"iterations": 8})
    calls = []

    class Timed:  # a drop that takes 2 s in the reference arm and 1 s with the lever, over 100 steps
        def __init__(self, bed, cfg):
            calls.append((cfg.drop_iterations, cfg.drop.height, bed.position.tobytes()))
            self.wall_time, self.steps = (1.0 if cfg.drop_iterations == 8 else 2.0), 100
    monkeypatch.setattr(bench, "drop", Timed)
    result = bench.interleaved_speedup(tiny, lever, seed=tiny.bed.seed, heights=(0.0, 0.05, 0.1))
    # alternating order, each height once in each arm, every drop on the same grains
    assert [(it, h) for it, h, _ in calls] == [(60, 0.0), (8, 0.0), (8, 0.05), (60, 0.05), (60, 0.1), (8, 0.1)]
    assert len({grains for *_, grains in calls}) == 1
    assert result["per_drop"] == 2.0 and result["per_step_range"] == [2.0, 2.0]


@pytest.fixture(scope="module")
def memory_bench():
    import sys
    path = str(Path(__file__).parents[1] / "benchmarks")
    sys.path.insert(0, path)  # the fresh processes import the module by name, as bench.py does
    try:
        import memory
        yield memory
    finally:
        sys.path.remove(path)


@pytest.mark.slow
def test_memory_benchmark_measures_each_bed_in_a_fresh_process(memory_bench, tiny):
    result = memory_bench.memory(tiny, grains=(2 * 120,), sweep_drops=4, sweep_max_time=0.005)
    small, large = sorted(result["rows"], key=lambda r: r["grains"])
    assert small["default_bed"] and not large["default_bed"]
    assert 1.5 < large["grains"] / small["grains"] < 2.5
    for row in result["rows"]:
        for task in ("settle", "drop"):
            m = row[task]
            # a fresh process: the peak before the task is the imports', and the task adds to it
            assert 0 < m["imports_peak_rss_MB"] <= m["peak_rss_MB"]
            assert m["steps"] > 0 and m["wall_s"] > 0
        assert row["drop"]["iterations"] == tiny.drop_iterations
    assert result["sweep"]["drops"] == 4
    assert math.isfinite(result["drop_ms_per_step_exponent"])


def test_threaded_spaces_are_built_inside_the_context_only(bench, tiny, tiny_bed):
    import bed2d.sim.world as world
    plain = world.pymunk.Space
    with bench._ThreadedSpaces(2):
        space = world.make_space(tiny.bed, tiny.solver)
        assert space.threads == 2
    assert world.pymunk.Space is plain
    assert world.make_space(tiny.bed, tiny.solver).threads == 1


def test_depth_scaling_gives_each_pile_the_rules_iterations(bench, tiny, cache_dir, monkeypatch):
    monkeypatch.setenv("BED2D_CACHE_DIR", str(cache_dir))
    fills = (tiny.bed.fill_depth, 2 * tiny.bed.fill_depth)
    cfg = tiny.replace(drop={"max_time": 0.01})
    result = bench.depth_scaling(cfg, fills=fills)
    shallow, deep = result["rows"]
    assert deep["layers"] == pytest.approx(2 * shallow["layers"])
    assert deep["iterations"] == cfg.replace(bed={"fill_depth": fills[1]}).drop_iterations
    assert deep["grains"] > 1.5 * shallow["grains"]
    assert math.isfinite(result["drop_cost_exponent_in_layers"])


def test_the_store_benchmark_stores_and_lists_every_drop(bench):
    result = bench.store_scaling(sizes=(20, 40))
    assert [r["drops"] for r in result["rows"]] == [20, 40]
    assert all(r["store_ms_per_drop"] > 0 and r["load_ms_per_drop"] > 0 for r in result["rows"])
    assert math.isfinite(result["total_time_exponent"])


def test_the_engines_step_cost_runs_both_engines_on_the_same_beds(bench, tiny, tiny_bed):
    result = bench.engine_step_cost(tiny_bed, tiny, factors=(1.0, 2.0), steps=10)
    assert 0 < result["rows"][0]["grains"] <= tiny_bed.n_grains < result["rows"][1]["grains"]
    for row in result["rows"]:
        assert row["pymunk_ms_per_step"] > 0 and row["box2d_ms_per_step"] > 0
    assert math.isfinite(result["pymunk_exponent"]) and math.isfinite(result["box2d_exponent"])
