import time
import warnings

import numpy as np
import pytest

from bed2d.sim.cache import cache_path, get_bed, share_beds
from conftest import tiny_config


def test_bed_statistics(tiny, tiny_bed):
    s = tiny_bed.stats
    assert tiny_bed.settled
    assert s["n_grains"] == tiny_bed.n_grains > 50
    assert 0.70 < s["area_fraction"] < 0.90
    assert abs(s["surface_height"] - tiny.bed.fill_depth) < 0.25 * tiny.bed.fill_depth
    assert 0 < s["surface_roughness"] < tiny.bed.grain_diameter
    assert s["max_grain_speed"] < tiny.bed.settle_speed
    assert (tiny_bed.position[:, 0] > 0).all() and (tiny_bed.position[:, 0] < tiny.bed.width).all()
    d = 2 * tiny_bed.radius
    assert d.min() >= tiny.bed.grain_diameter * 0.8 - 1e-12 and d.max() <= tiny.bed.grain_diameter * 1.2 + 1e-12


def test_second_use_is_served_from_cache(tiny, tiny_bed, cache_dir):
    start = time.perf_counter()
    bed, source = get_bed(tiny.bed, tiny.solver, cache_dir=cache_dir)
    assert source == "cache"
    assert time.perf_counter() - start < 1.0
    np.testing.assert_array_equal(bed.position, tiny_bed.position)
    np.testing.assert_array_equal(bed.radius, tiny_bed.radius)


@pytest.mark.parametrize("damage", ["garbage", "truncate", "stale"])
def test_bad_cache_entry_is_rebuilt_with_a_warning(tmp_path, tiny, tiny_bed, cache_dir, damage):
    path = cache_path(tiny.bed, tiny.solver, cache_dir)
    target = cache_path(tiny.bed, tiny.solver, tmp_path)
    target.parent.mkdir(parents=True, exist_ok=True)
    if damage == "garbage":
        target.write_bytes(b"not a bed")
    elif damage == "truncate":
        target.write_bytes(path.read_bytes()[:200])
    else:  # an entry of another spec under this spec's name
        other = tiny_config(bed={"seed": 99}).bed
        get_bed(other, tiny.solver, cache_dir=tmp_path / "o")
        target.write_bytes(cache_path(other, tiny.solver, tmp_path / "o").read_bytes())
    with pytest.warns(UserWarning, match="rebuilding"):
        bed, source = get_bed(tiny.bed, tiny.solver, cache_dir=tmp_path)
    assert source == "built"
    np.testing.assert_array_equal(bed.position, tiny_bed.position)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert get_bed(tiny.bed, tiny.solver, cache_dir=tmp_path)[1] == "cache"


def test_another_seed_is_another_bed(tiny, tiny_bed, cache_dir):
    other, _ = get_bed(tiny_config(bed={"seed": 2}).bed, tiny.solver, cache_dir=cache_dir)
    assert other.n_grains != tiny_bed.n_grains or not np.array_equal(other.radius, tiny_bed.radius)


def test_the_drop_phase_iterations_do_not_change_the_bed(tiny, tiny_bed, cache_dir):
    # settling runs with settle_iterations: the drop phase's count is not part of the bed's key
    more = tiny.replace(solver={"iterations": 2 * tiny.drop_iterations})
    assert cache_path(more.bed, more.solver, cache_dir) == cache_path(tiny.bed, tiny.solver, cache_dir)
    bed, source = get_bed(more.bed, more.solver, cache_dir=cache_dir)
    assert source == "cache" and bed.solver == more.solver
    np.testing.assert_array_equal(bed.position, tiny_bed.position)
    slower = tiny.replace(solver={"settle_iterations": 2 * tiny.solver.settle_iterations})
    assert cache_path(slower.bed, slower.solver, cache_dir) != cache_path(tiny.bed, tiny.solver, cache_dir)


def test_shared_beds_carry_the_same_grains_under_another_solver(tmp_path, tiny, tiny_bed, cache_dir):
    finer = tiny.replace(solver={"dt": tiny.solver.dt / 2})
    share_beds([finer], tiny.solver, tmp_path / "shared", cache_dir=cache_dir)
    bed, source = get_bed(finer.bed, finer.solver, cache_dir=tmp_path / "shared")
    assert source == "cache"
    assert bed.solver == finer.solver
    np.testing.assert_array_equal(bed.position, tiny_bed.position)
    np.testing.assert_array_equal(bed.radius, tiny_bed.radius)


def test_shared_beds_never_go_into_the_bed_cache_itself(tiny, cache_dir):
    with pytest.raises(ValueError, match="into = .*must not be the bed cache itself"):
        share_beds([tiny.replace(solver={"iterations": 30})], tiny.solver, cache_dir, cache_dir=cache_dir)


def test_expected_grains_is_what_a_bed_pours(tiny, tiny_bed):
    from bed2d.spec import Config
    from bed2d.sim.bed import pour_diameters
    from bed2d.sim.geometry import expected_grains
    assert abs(expected_grains(tiny.bed) / tiny_bed.n_grains - 1) < 0.02
    for bed in (Config().bed, Config().bed.__class__(size_distribution="bidisperse", large_fraction=0.3)):
        poured = len(pour_diameters(bed, np.random.default_rng(bed.seed)))
        assert abs(expected_grains(bed) / poured - 1) < 0.02, (bed.size_distribution, expected_grains(bed), poured)
