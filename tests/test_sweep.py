"""Sweeps: the [sweep] table, the same answer in process / pool / Dask, failures as data, resume after SIGKILL."""

import csv
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bed2d.cli import main
from bed2d.record import RUN_FILE, Run, atomic_write
from bed2d.execution.sweep import FAILED_DIR, RUNS_DIR, SweepSpec, load_sweep, run_drops, run_key, run_sweep
from bed2d.spec import ConfigError
from conftest import tiny_config


def read_table(path):
    """runs.csv as a list of rows (strings)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))

SPEC = SweepSpec(seeds=(1,), speeds=3, max_speed=5.0, axes={"bed.friction": (0.3, 0.5)})


def sweep_toml(path, spec_lines: str):
    path.write_text(tiny_config().to_toml() + "\n[sweep]\n" + spec_lines)
    return path


@pytest.mark.parametrize("table, needle", [
    ({"seeds": []}, "sweep.seeds"),
    ({"seeds": [1.5]}, "sweep.seeds"),
    ({"speeds": 0}, "sweep.speeds"),
    ({"max_speed": 20}, "sweep.max_speed"),
    ({"heights": [-1.0]}, "sweep.heights"),
    ({"seedz": [1]}, "did you mean 'seeds'"),
    ({"axes": {"bed.frction": [0.3]}}, "did you mean 'bed.friction'"),
    ({"axes": {"bed.friction": []}}, "non-empty list"),
    ({"axes": {"bed.seed": [1, 2]}}, "use sweep.seeds"),
])
def test_sweep_table_errors_name_the_field(table, needle):
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.").replace("'", ".")):
        SweepSpec.from_dict(table)


def test_axis_values_are_validated_like_any_field():
    with pytest.raises(ConfigError, match="bed.friction"):
        SweepSpec(axes={"bed.friction": (0.3, -1.0)}).configs(tiny_config())


def test_product_and_nested_tables(tmp_path):
    path = sweep_toml(tmp_path / "s.toml", "seeds = [1, 2]\nheights = [0.0, 0.1]\n"
                                           "[sweep.axes.projectile]\ndiameter = [0.010, 0.012]\n")
    cfg, spec = load_sweep(path)
    configs = spec.configs(cfg)
    assert len(configs) == 8 and len({run_key(c) for c in configs}) == 8
    assert {c.projectile.diameter for c in configs} == {0.010, 0.012}
    assert cfg.bed.grain_diameter == 0.004  # the rest of the file is the base configuration


def test_speeds_scale_with_each_projectile():
    configs = SweepSpec(seeds=(1,), speeds=2, max_speed=4.0,
                        axes={"projectile.diameter": (0.007, 0.014)}).configs(tiny_config())
    tops = {c.projectile.diameter: c.drop.height for c in configs if c.drop.height > 0}
    assert tops[0.014] == pytest.approx(2 * tops[0.007])  # v0 = 4 sqrt(g D_b): h ~ D_b


def test_cli_sweep_bad_input(tmp_path, capsys):
    bad = sweep_toml(tmp_path / "bad.toml", 'axes = { "projectile.diameter" = [0.012, -1] }\n')
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "projectile.diameter" in err and err.count("\n") == 1
    assert main(["sweep", "--out", str(tmp_path / "o")]) == 2
    assert "--config" in capsys.readouterr().err


def test_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    import bed2d.execution.executors
    monkeypatch.setattr(bed2d.execution.executors, "CONNECT_TIMEOUT", "1s")
    path = sweep_toml(tmp_path / "s.toml", "seeds = [1]\nheights = [0.0]\n")
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "o"), "--quiet",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "--scheduler tcp://127.0.0.1:1: cannot connect" in err and err.count("\n") == 1


@pytest.fixture(scope="module")
def serial(tmp_path_factory, cache_dir):
    out = tmp_path_factory.mktemp("serial")
    return out, run_sweep(tiny_config(), SPEC, out, workers=1, cache_dir=cache_dir)


def _values(runs):
    return {run_key(r.config): (r.trajectory.z, r.trajectory.v) for r in runs}


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k][0], b[k][0])
        np.testing.assert_array_equal(a[k][1], b[k][1])


def test_pool_gives_the_serial_trajectories(serial, tmp_path, cache_dir):
    out, ref = serial
    pool = run_sweep(tiny_config(), SPEC, tmp_path, workers=2, cache_dir=cache_dir)
    assert pool.backend == "2 processes" and pool.computed == 6 and not pool.failed
    _same(_values(ref.runs), _values(pool.runs))
    rows = read_table(tmp_path / "runs.csv")
    assert len(rows) == 6 and {r["bed.friction"] for r in rows} == {"0.3", "0.5"}
    # a kill after a run folder's rename and before the table's rewrite: the run folders are the record
    (tmp_path / "runs.csv").write_text((tmp_path / "runs.csv").read_text().splitlines()[0] + "\n")
    again = run_sweep(tiny_config(), SPEC, tmp_path, workers=2, cache_dir=cache_dir)
    assert again.computed == 0 and again.reused == 6
    assert read_table(tmp_path / "runs.csv") == rows


@pytest.fixture(scope="module")
def dask_cluster():
    import distributed  # in the test extra: a missing install fails here rather than skipping
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        yield cluster


def test_dask_gives_the_serial_runs(serial, dask_cluster, tmp_path, cache_dir):
    out, ref = serial
    res = run_sweep(tiny_config(), SPEC, tmp_path, scheduler=dask_cluster.scheduler_address, cache_dir=cache_dir)
    assert res.backend.startswith("dask") and res.computed == 6 and not res.failed
    _same(_values(ref.runs), _values(res.runs))
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]
    assert strip(read_table(tmp_path / "runs.csv")) == strip(read_table(out / "runs.csv"))


def _die_once(marker):
    """Kill the worker process the first time it runs; succeed the second time."""
    from pathlib import Path
    if not Path(marker).exists():
        Path(marker).write_text("died")
        os._exit(1)
    return os.getpid()


def test_dask_retries_a_task_whose_worker_died(dask_cluster, tmp_path):
    from bed2d.execution.executors import open_backend
    with open_backend(scheduler=dask_cluster.scheduler_address) as backend:
        assert backend.executor.submit(_die_once, str(tmp_path / "marker")).result(timeout=60) > 0
    assert (tmp_path / "marker").read_text() == "died"


def test_a_drop_that_raises_is_recorded_and_retried(tmp_path, cache_dir, monkeypatch):
    import bed2d.sim.drop as drop_module
    real = drop_module.drop

    def flaky(bed, cfg, *a, **k):
        if cfg.drop.height > 0.1:
            raise RuntimeError("boom")
        return real(bed, cfg, *a, **k)

    spec = SweepSpec(seeds=(1,), heights=(0.0, 0.2))
    monkeypatch.setattr(drop_module, "drop", flaky)
    res = run_sweep(tiny_config(), spec, tmp_path, workers=1, cache_dir=cache_dir)
    assert len(res.runs) == 1 and len(res.failed) == 1 and "RuntimeError: boom" in res.failed[0][1]
    rows = {r["drop.height"]: r for r in read_table(tmp_path / "runs.csv")}
    assert rows["0.2"]["status"] == "failed: RuntimeError: boom" and rows["0.0"]["status"] == "ok"
    assert "Traceback" in (tmp_path / FAILED_DIR / f"{res.failed[0][0]}.txt").read_text()
    monkeypatch.setattr(drop_module, "drop", real)
    again = run_sweep(tiny_config(), spec, tmp_path, workers=1, cache_dir=cache_dir)
    assert again.computed == 1 and not again.failed and not list((tmp_path / FAILED_DIR).iterdir())


def test_one_worker_stores_each_drop_before_the_next_starts(tmp_path, cache_dir, monkeypatch):
    """In process, as with a pool: an interrupt during the second drop keeps the first one on disk."""
    import bed2d.sim.drop as drop_module
    real, calls = drop_module.drop, []

    def interrupted(bed, cfg, *a, **k):
        calls.append(cfg.drop.height)
        if len(calls) == 2:
            assert len(list((tmp_path / RUNS_DIR).glob(f"*/{RUN_FILE}"))) == 1
            raise KeyboardInterrupt
        return real(bed, cfg, *a, **k)

    monkeypatch.setattr(drop_module, "drop", interrupted)
    spec = SweepSpec(seeds=(1,), heights=(0.0, 0.05, 0.1))
    with pytest.raises(KeyboardInterrupt):
        run_sweep(tiny_config(), spec, tmp_path, workers=1, cache_dir=cache_dir)
    assert len(calls) == 2
    assert [r["status"] for r in read_table(tmp_path / "runs.csv")] == ["ok"]
    monkeypatch.setattr(drop_module, "drop", real)
    assert run_sweep(tiny_config(), spec, tmp_path, workers=1, cache_dir=cache_dir).computed == 2


def test_numerical_failure_exits_1_and_keeps_going(tmp_path, cache_dir, capsys):
    path = sweep_toml(tmp_path / "s.toml", "seeds = [1]\nheights = [0.0, 2.0]\n")
    args = ["sweep", "--config", str(path), "--out", str(tmp_path / "o"), "--quiet", "--no-groups",
            "--cache-dir", str(cache_dir), "--workers", "1", "--set", "solver.dt=0.002", "--set", "solver.iterations=1"]
    assert main(args) == 1
    out = capsys.readouterr().out
    assert "1 failed" in out or "2 failed" in out
    assert len(read_table(tmp_path / "o" / "runs.csv")) == 2


def _two_worker_sweep(tmp_path, name, cache_dir):
    """A sweep of 8 tiny drops on 2 workers: its TOML, its --out and the command that runs it."""
    path = sweep_toml(tmp_path / "s.toml", "seeds = [1, 2]\nspeeds = 4\nmax_speed = 5.0\n")
    out = tmp_path / name
    cmd = [sys.executable, "-m", "bed2d", "sweep", "--config", str(path), "--out", str(out), "--quiet",
           "--no-groups", "--workers", "2", "--cache-dir", str(cache_dir)]
    return path, out, cmd


@pytest.mark.slow
def test_sigkill_mid_sweep_then_resume(tmp_path, cache_dir):
    """A sweep killed with SIGKILL loses no finished run; run again, it finishes with each run exactly once."""
    path, out, cmd = _two_worker_sweep(tmp_path, "killed", cache_dir)
    proc = subprocess.Popen(cmd, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((out / RUNS_DIR).glob(f"*/{RUN_FILE}"))) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
    proc.wait()
    done_before = {p.parent.name for p in (out / RUNS_DIR).glob(f"*/{RUN_FILE}")}
    assert 3 <= len(done_before) < 8, "the sweep must be killed mid-run for this test to mean anything"
    for key in done_before:
        Run.load(out / RUNS_DIR / key)  # every finished run is complete and readable
    # runs.csv is rewritten after each run folder is renamed into place: a kill between the two
    # leaves at most the one drop being stored out of the table (the next start lists it again)
    before = read_table(out / "runs.csv")
    listed = {r["key"] for r in before}
    assert listed <= done_before and len(done_before - listed) <= 1
    assert all(r["status"] == "ok" for r in before)

    assert subprocess.run(cmd, timeout=300).returncode == 0
    keys = [row["key"] for row in read_table(out / "runs.csv")]
    assert len(keys) == 8 and len(set(keys)) == 8
    assert done_before <= set(keys)
    folders = sorted(p.name for p in (out / RUNS_DIR).iterdir())
    assert folders == sorted(keys)  # no leftover temporary folders
    assert not list(out.glob(".*.tmp"))
    cfg, spec = load_sweep(path)
    ref = run_drops(spec.configs(cfg), tmp_path / "ref", workers=1, cache_dir=cache_dir)
    _same(_values(ref.runs), _values([Run.load(out / RUNS_DIR / k) for k in keys]))


@pytest.mark.slow
def test_pool_workers_exit_when_the_sweep_is_killed(tmp_path, cache_dir):
    """SIGKILL to the sweep's process alone (as `kill -9 PID` sends it): its workers must not run on."""
    _, out, cmd = _two_worker_sweep(tmp_path, "orphans", cache_dir)
    proc = subprocess.Popen(cmd, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((out / RUNS_DIR).glob(f"*/{RUN_FILE}")):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)  # anyone left in the sweep's process group?
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("the sweep's workers outlived it by 20 s")


def test_a_sweep_over_the_iteration_count_shares_one_bed(tmp_path, cache_dir):
    # the drop phase's iterations are not part of the bed: every drop runs on the one bed
    from bed2d.execution.sweep import SweepSpec
    spec = SweepSpec(seeds=(1,), speeds=1, axes={"solver.iterations": [10, 20]})
    res = run_sweep(tiny_config(), spec, tmp_path, workers=1, cache_dir=cache_dir)
    assert res.computed == 2 and not res.failed, res.failed
    assert sorted(r.config.solver.iterations for r in res.runs) == [10, 20]
    # the very same settled bed under both: one cache entry, the same settling record
    a, b = res.runs
    assert a.bed_stats == b.bed_stats and a.bed_stats["settle_wall_time"] > 0
    from bed2d.sim.cache import cache_path
    assert cache_path(a.config.bed, a.config.solver, cache_dir) == cache_path(b.config.bed, b.config.solver, cache_dir)


def test_atomic_write_makes_its_folder_and_leaves_nothing_on_error(tmp_path):
    path = tmp_path / "new" / "table.csv"
    with atomic_write(path) as fh:
        fh.write("a\n")
    assert path.read_text() == "a\n"
    with pytest.raises(RuntimeError), atomic_write(path) as fh:
        fh.write("b\n")
        raise RuntimeError("crash mid-write")
    assert path.read_text() == "a\n" and sorted(p.name for p in path.parent.iterdir()) == ["table.csv"]


def test_an_edit_to_one_engine_keeps_the_other_engines_keys(tmp_path):
    """Each engine's module keys only the beds and drops it computes; pyb2d3's version keys Box2D's."""
    import shutil

    import bed2d.execution.sweep as sweep
    import bed2d.sim.source as source
    copy = tmp_path / "pkg"
    shutil.copytree(source.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    box2d_py = copy / source.ENGINE_MODULES["box2d"]
    box2d_py.write_text(box2d_py.read_text() + "\n# an edit\n")

    def digests(root):
        return {(e, b): source.source_digest(source.DROP_MODULES + source.engine_modules(e, b), root)
                for e in source.ENGINE_MODULES for b in source.ENGINE_MODULES}
    before, after = digests(source.PACKAGE), digests(copy)
    assert after[("pymunk", "pymunk")] == before[("pymunk", "pymunk")] == source.drop_source()
    assert all(after[k] != before[k] for k in before if "box2d" in k)
    assert source.drop_source("box2d", "pymunk") == source.drop_source("pymunk", "box2d") != source.drop_source()
    cfg = tiny_config()
    assert "pyb2d3" not in source.drop_versions(cfg.solver) and source.drop_versions(cfg.solver) == source.drop_versions()
    box2d = cfg.replace(solver={"engine": "box2d", "bed_engine": "pymunk"})
    assert source.drop_versions(box2d.solver)["pyb2d3"] == source.engine_versions("box2d")["pyb2d3"]
    assert run_key(box2d) != run_key(cfg)


def test_drops_of_another_bed2d_or_pymunk_version_are_computed_again(tmp_path, cache_dir, monkeypatch):
    import bed2d.execution.sweep as sweep
    configs = SPEC.configs(tiny_config())[:2]
    first = run_drops(configs, tmp_path, workers=1, cache_dir=cache_dir)
    assert first.computed == 2
    assert run_drops(configs, tmp_path, workers=1, cache_dir=cache_dir).reused == 2
    for other in ({**sweep.drop_versions(), "bed2d": "0.0.1"}, {**sweep.drop_versions(), "pymunk": "6.0.0"}):
        monkeypatch.setattr(sweep, "drop_versions", lambda solver=None, other=other: other)
        again = run_drops(configs, tmp_path, workers=1, cache_dir=cache_dir)
        assert (again.computed, again.reused) == (2, 0), other
        assert {run_key(c) for c in configs} == {p.name for p in (tmp_path / RUNS_DIR).iterdir()} & {
            run_key(c) for c in configs}


def test_a_corrupt_bed_cache_entry_warns_on_the_sweep_path(tmp_path):
    from bed2d.sim.cache import cache_path
    cfg = tiny_config()
    cache_path(cfg.bed, cfg.solver, tmp_path).write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="bed cache entry .* is unreadable .*; rebuilding it"):
        res = run_drops([cfg.replace(drop={"height": 0.05})], tmp_path / "out", workers=1, cache_dir=tmp_path)
    assert res.computed == 1 and not res.failed


def test_an_edit_to_the_simulator_source_changes_the_store_and_cache_keys(tmp_path, cache_dir, monkeypatch):
    """An editable checkout keeps its version number through every edit: the keys hash the source too."""
    import shutil

    import bed2d.sim.cache as cache
    import bed2d.sim.source as source
    copy = tmp_path / "pkg"
    shutil.copytree(source.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    pymunk = source.engine_modules("pymunk")
    assert source.source_digest(source.DROP_MODULES + pymunk, copy) == source.drop_source()
    drop_py = copy / "sim" / "drop.py"
    drop_py.write_text(drop_py.read_text().replace("MAX_OVERLAP_FRACTION = 0.25", "MAX_OVERLAP_FRACTION = 0.3"))
    edited = source.source_digest(source.DROP_MODULES + pymunk, copy)
    assert edited != source.drop_source()
    assert source.source_digest(source.BED_MODULES + pymunk, copy) == source.bed_source()  # not the bed

    cfg = tiny_config()
    configs = SPEC.configs(cfg)[:1]
    out = tmp_path / "store"
    first = run_drops(configs, out, workers=1, cache_dir=cache_dir)
    assert first.computed == 1 and first.runs[0].versions["simulator_source"] == source.drop_source()
    assert run_drops(configs, out, workers=1, cache_dir=cache_dir).reused == 1
    monkeypatch.setattr(source, "drop_source", lambda *engines: edited)
    again = run_drops(configs, out, workers=1, cache_dir=cache_dir)
    assert (again.computed, again.reused) == (1, 0)

    key = cache.cache_key(cfg.bed, cfg.solver)
    monkeypatch.setattr(cache, "bed_source", lambda engine: "edited")
    assert cache.cache_key(cfg.bed, cfg.solver) != key
    monkeypatch.undo()
    real = cache.metadata.version
    monkeypatch.setattr(cache.metadata, "version", lambda name: "0.0" if name == "numpy" else real(name))
    assert cache.cache_key(cfg.bed, cfg.solver) != key  # beds come from numpy's generators
