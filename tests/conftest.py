"""Shared fixtures: a tiny bed (about 120 grains) that settles in a few seconds, cached per test session."""

import os
import sys
from pathlib import Path

import pytest

from bed2d.spec import Config, quick_config

EXPERIMENTS = Path(__file__).parents[1] / "experiments"
STUDIES = EXPERIMENTS / "studies"
sys.path.insert(0, str(STUDIES))  # a study folder is a package, as its entry points import it


def tiny_config(**sections) -> Config:
    """A small, fast configuration: 4 mm grains in a 6 cm box, a 1.2 cm projectile (bed2d.spec.quick_config)."""
    return quick_config(**sections)


SHARED_FIXTURES = ("tiny_sweep", "tiny_reproduce")
"""Fixtures that simulate for seconds: the tests that use one run on one xdist worker (make test's
``--dist loadgroup``), so that each is built once, not once a worker."""


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(items):
    for item in items:
        for name in SHARED_FIXTURES:
            if name in getattr(item, "fixturenames", ()):
                item.add_marker(pytest.mark.xdist_group(name))
    # the long simulations first: on several workers (make test's -n auto) none is left to run alone at the end
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    """One bed cache for the session, shared by its xdist workers: a bed settles once, not once a worker
    (entries are written atomically, so two workers settling the same bed leave one good file)."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the workers' basetemps sit side by side in one folder
    path = root / "bedcache"
    path.mkdir(exist_ok=True)
    return path


@pytest.fixture(scope="session")
def tiny():
    return tiny_config()


@pytest.fixture(scope="session")
def tiny_bed(tiny, cache_dir):
    from bed2d.sim.cache import get_bed
    bed, _ = get_bed(tiny.bed, tiny.solver, cache_dir=cache_dir)
    return bed


TINY_REPRODUCE = ["--seeds", "1", "2", "--heights", "6", "--max-speed", "6", "--bootstrap", "50"]
"""`bed2d reproduce`'s options for the tiny reproduce: 2 beds x 6 impact speeds, 0-6 sqrt(g D_b)."""


@pytest.fixture(scope="session")
def tiny_reproduce(tmp_path_factory, cache_dir):
    """The main job on the tiny bed without its GIF, once a session (the Python API of `bed2d reproduce
    TINY_REPRODUCE --no-gif`): its folder, sweep, result and paths, for the tests that read a real reproduce."""
    from types import SimpleNamespace

    from bed2d.analysis import AnalysisOptions
    from bed2d.execution.pipelines import reproduce
    from bed2d.execution.sweep import SweepSpec
    out = tmp_path_factory.mktemp("tiny_reproduce")
    sweep, res, paths = reproduce(tiny_config(), out, SweepSpec(seeds=(1, 2), speeds=6, max_speed=6), workers=2,
                                  cache_dir=cache_dir, options=AnalysisOptions(n_bootstrap=50), gif=False)
    return SimpleNamespace(out=out, sweep=sweep, result=res, paths=paths)


@pytest.fixture(scope="session")
def tiny_runs(tiny, tiny_bed):
    """Drops from 0, 0.05 and 0.3 m on the tiny bed."""
    from bed2d.sim.drop import drop
    return {h: drop(tiny_bed, tiny.replace(drop={"height": h})) for h in (0.0, 0.05, 0.3)}
