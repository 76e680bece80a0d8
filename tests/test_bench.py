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
