"""Every subcommand's success path and options, on tiny beds: analyze, animate, reproduce, drop --gif, bed, sweep."""

import json
import math
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bed2d.cli import build_parser, main
from bed2d.record import Run
from conftest import TINY_REPRODUCE, tiny_config


@pytest.fixture(scope="module")
def tiny_toml(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    path.write_text(tiny_config().to_toml())
    return path


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory, tiny_toml, cache_dir):
    """A sweep with impact points and a recording stride as its axis: 2 seeds x 2 points x 4 speeds x 2 strides."""
    path = tiny_toml.parent / "sweep.toml"
    path.write_text(tiny_toml.read_text() + '\n[sweep]\nseeds = [1, 2]\nspeeds = 4\nmax_speed = 6.0\n'
                    'x_offsets = [0.0, 0.003]\n[sweep.axes]\n"drop.record_stride" = [1, 2]\n')
    out = tmp_path_factory.mktemp("sweep")
    code = main(["sweep", "--config", str(path), "--out", str(out), "--quiet", "--workers", "2",
                 "--cache-dir", str(cache_dir), "--bootstrap", "20"])
    return code, out


@pytest.mark.slow
def test_sweep_writes_runs_and_groups(tiny_sweep):
    code, out = tiny_sweep
    assert code == 0
    rows = (out / "runs.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header[:5] == ["key", "drop.record_stride", "bed.seed", "projectile.x_offset", "drop.height"]
    assert len(rows) == 1 + 32 and {r.split(",")[3] for r in rows[1:]} == {"0.0", "0.003"}
    groups = (out / "groups.csv").read_text().splitlines()
    assert groups[0].startswith("drop.record_stride,n_drops,n_ok,d1_m") and len(groups) == 3
    for line in groups[1:]:
        stride, n, n_ok, d1 = line.split(",")[:4]
        assert stride in ("1", "2") and n == "16" and 0 < float(d1) < 1, line


def test_a_stride_records_every_nth_step_of_the_same_drop(tiny_sweep):
    _, out = tiny_sweep
    runs = [Run.load(p.parent) for p in (out / "runs").glob("*/run.json")]
    key = lambda r: (r.config.bed.seed, r.config.projectile.x_offset, r.config.drop.height)
    by = {(key(r), r.config.drop.record_stride): r for r in runs}
    one, two = by[((1, 0.003, max(k[0][2] for k in by)), 1)], by[((1, 0.003, max(k[0][2] for k in by)), 2)]
    # the same steps, recorded every second one (t counts from first contact in both)
    np.testing.assert_array_equal(two.trajectory.z, one.trajectory.z[1::2][:len(two.trajectory.z)])
    assert math.isclose(two.trajectory.dt, 2 * one.trajectory.dt)


def test_analyze_reads_recorded_runs_with_its_options(tiny_sweep, tmp_path, capsys):
    _, out = tiny_sweep
    one_stride = tmp_path / "stride-1"
    for p in (out / "runs").glob("*/run.json"):
        if Run.load(p.parent).config.drop.record_stride == 1:
            shutil.copytree(p.parent, one_stride / p.parent.name)
    code = main(["analyze", str(one_stride), "--out", str(tmp_path), "--acceleration", "contact",
                 "--depths", "0.25", "0.5", "--bootstrap", "20"])
    assert code == 0, capsys.readouterr().err
    assert capsys.readouterr().out.startswith("d1 = ")
    j = json.loads((tmp_path / "forcelaw.json").read_text())
    assert j["options"]["acceleration"] == "contact" and j["options"]["depths_in_diameters"] == [0.25, 0.5]
    assert [p["depth/D_b"] for p in j["fixed_depths"]] == [-0.25, -0.5] and j["n_drops"] == 16
    assert "acceleration: contact" in (tmp_path / "summary.md").read_text()


def test_analyze_refuses_two_experiments_in_one_folder(tiny_sweep, tmp_path, capsys):
    """The sweep's two strides record the same 16 drops twice: they are not 32 drops of one experiment."""
    _, out = tiny_sweep
    assert main(["analyze", str(out), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "drop.record_stride takes 1, 2" in err and len(err.strip().splitlines()) == 1


def test_analyze_refuses_drops_of_two_projectile_diameters(tiny_runs, tmp_path, capsys):
    for h, run in tiny_runs.items():
        run.save(tmp_path / f"small-{h}")
        big = run.config.replace(projectile={"diameter": 1.25 * run.config.projectile.diameter})
        Run(config=big, trajectory=run.trajectory).save(tmp_path / f"big-{h}")
    assert main(["analyze", str(tmp_path), "--out", str(tmp_path / "a")]) == 2
    assert "projectile.diameter takes 0.012, 0.015" in capsys.readouterr().err


def test_analyze_reads_a_sweep_folder_through_its_listing(tiny_sweep, tmp_path):
    """A run folder the store no longer lists (an earlier configuration) is not read."""
    from bed2d.record import load_runs, run_folders
    _, out = tiny_sweep
    store = tmp_path / "store"
    shutil.copytree(out, store)
    listed = run_folders(store)
    stale = store / "runs" / "0123456789abcdef"
    shutil.copytree(listed[0], stale)
    assert run_folders(store) == listed and stale not in run_folders(store)
    assert len(load_runs(store)) == 32
    (store / "runs.csv").unlink()  # not a store any more: every folder counts
    assert stale in run_folders(store)


def test_analyze_on_runs_none_of_which_came_to_rest_exits_2(tiny_runs, tmp_path, capsys):
    for h, run in tiny_runs.items():
        stuck = Run(config=run.config, trajectory=replace(run.trajectory, status="time_limit"))
        stuck.save(tmp_path / f"h{h}")
    assert main(["analyze", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bed2d: error: DIR ") and "0 of 3 runs at rest" in err and err.count("\n") == 1


def test_a_bug_inside_the_analysis_is_not_reported_as_bad_input(tiny_sweep, tmp_path, monkeypatch):
    import bed2d.execution.pipelines as pipelines
    _, out = tiny_sweep

    def broken(*args, **kwargs):
        raise ValueError("a bug deep inside numpy")
    monkeypatch.setattr(pipelines, "analyze", broken)
    with pytest.raises(ValueError, match="a bug deep inside numpy"):
        main(["analyze", str(out / "runs"), "--out", str(tmp_path)])


@pytest.mark.slow
def test_reproduce_with_no_cache_leaves_the_cache_untouched(tiny_toml, tmp_path, capsys):
    cache = tmp_path / "cache"
    cache.mkdir()
    out = tmp_path / "out"
    code = main(["reproduce", "--config", str(tiny_toml), "--out", str(out), "--seeds", "3", "4", "--heights", "4",
                 "--max-speed", "6", "--bootstrap", "20", "--quiet", "--no-cache", "--cache-dir", str(cache),
                 "--workers", "2"])
    printed = capsys.readouterr().out
    assert code == 0
    assert list(cache.iterdir()) == []  # neither the drops' beds nor the GIF's
    assert "8 drops (8 computed, 0 reused, 0 failed)" in printed
    j = json.loads((out / "forcelaw.json").read_text())
    summary = (out / "summary.md").read_text()
    # summary.md says what forcelaw.json holds, for this run: no numbers of another configuration
    assert f"{j['n_drops']} drops on 2 bed realization(s) (seeds [3, 4])" in summary
    assert f"| drag length d1 | {j['drag']['d1'] * 1e2:.3g} cm |" in summary
    assert f"| friction k/m | {j['friction']['k_over_m']:.4g} s^-2 |" in summary
    assert "Only 2 bed realization(s)" in summary and "37 %" not in summary
    with Image.open(out / "impact.gif") as gif:
        assert gif.n_frames > 3
    for name in ("figure1.png", "figure2.png", "figure3.png", "runs.csv", "impact.gif"):
        assert name in printed


@pytest.mark.slow
def test_reproduce_without_the_gif_reuses_its_drops_and_gives_the_same_numbers(tiny_reproduce, tiny_toml, cache_dir,
                                                                                  capsys):
    out = tiny_reproduce.out
    law = (out / "forcelaw.json").read_text()
    assert not (out / "impact.gif").exists()
    args = ["reproduce", "--config", str(tiny_toml), "--out", str(out), *TINY_REPRODUCE, "--quiet", "--no-gif",
            "--cache-dir", str(cache_dir), "--workers", "1"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "12 drops (0 computed, 12 reused, 0 failed)" in printed and "impact.gif" not in printed
    assert (out / "forcelaw.json").read_text() == law and not (out / "impact.gif").exists()


def test_drop_with_a_gif_and_its_options(tiny_toml, tmp_path, cache_dir, capsys):
    gif = tmp_path / "g" / "impact.gif"
    code = main(["drop", "--config", str(tiny_toml), "--height", "0.05", "--out", str(tmp_path / "run"),
                 "--gif", str(gif), "--color", "speed", "--whole-bed", "--no-force-chains",
                 "--frame-interval", "0.004", "--playback", "1", "--quiet", "--cache-dir", str(cache_dir)])
    out = capsys.readouterr().out
    assert code == 0 and (tmp_path / "run" / "run.json").exists()
    frames = int(re.search(r"(\d+) frames", out).group(1))
    with Image.open(gif) as im:
        assert im.n_frames == frames and im.size[0] == 480
        width, height = im.size
    cfg = tiny_config()
    assert width / height > cfg.bed.width / (2 * cfg.bed.fill_depth)  # the whole bed: wider than tall
    run = Run.load(tmp_path / "run")
    # a frame every 4 ms up to a little past rest
    assert frames <= run.summary.stop_time / 0.004 + 0.02 / 0.004 + 3


def test_animate_writes_a_gif(tiny_toml, tmp_path, cache_dir, capsys):
    path = tmp_path / "a.gif"
    assert main(["animate", "--config", str(tiny_toml), "--height", "0.1", "--out", str(path), "--quiet",
                 "--cache-dir", str(cache_dir)]) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    with Image.open(path) as im:
        assert im.n_frames > 3


@pytest.mark.parametrize("args, needle", [
    (["--frame-interval", "1"], "--frame-interval 1.0: must be between solver.dt and 0.05 s"),
    (["--playback", "100"], "--playback 100.0: must be between 0.5 and 60 s"),
    (["--out", "x.png"], "must end in .gif")])
def test_animate_bad_options_exit_2(tiny_toml, tmp_path, args, needle, capsys):
    argv = ["animate", "--config", str(tiny_toml), "--out", str(tmp_path / "a.gif"), *args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_bed_command_settles_then_loads(tiny_toml, tmp_path, capsys):
    args = ["bed", "--config", str(tiny_toml), "--seed", "7", "--cache-dir", str(tmp_path), "--quiet"]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert first.startswith("bed (built):")
    assert main(args) == 0
    second = capsys.readouterr().out
    assert second.startswith("bed (cache):") and "loaded from cache" in second
    grains = lambda text: re.search(r"grains\s+(\d+)", text).group(1)
    assert grains(first) == grains(second)


def test_bidisperse_bed_settles_with_two_sizes(tmp_path):
    from bed2d.sim.cache import get_bed
    cfg = tiny_config(bed={"size_distribution": "bidisperse", "size_ratio": 1.5, "large_fraction": 0.3})
    bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=tmp_path)
    sizes = np.unique(np.round(bed.radius, 12))
    assert len(sizes) == 2 and math.isclose(sizes[1] / sizes[0], 1.5)
    assert 0.2 < np.mean(bed.radius == bed.radius.max()) < 0.4 and bed.settled
    assert 0.70 < bed.stats["area_fraction"] < 0.92


def test_force_runs_an_oversized_bed_with_a_warning(tiny_toml, cache_dir, monkeypatch, capsys):
    import bed2d.cli as cli
    monkeypatch.setattr(cli, "MAX_SETTLE_ESTIMATE_S", 1e-9)  # the tiny bed now counts as too large
    args = ["bed", "--config", str(tiny_toml), "--cache-dir", str(cache_dir), "--quiet"]
    assert main(args) == 2 and "--force" in capsys.readouterr().err
    with pytest.warns(UserWarning, match=r"bed: about 116 grains, settling would take"):
        assert main([*args, "--force"]) == 0
    assert capsys.readouterr().out.startswith("bed (")


def test_tree_broadphase_reaches_pymunk(tmp_path, tiny_bed, tiny):
    from bed2d.sim.cache import get_bed
    from bed2d.sim.drop import drop
    cfg = tiny.replace(solver={"broadphase": "tree"})
    bed, _ = get_bed(cfg.bed, cfg.solver, cache_dir=tmp_path)
    # another contact order, so another packing of the same grains
    np.testing.assert_array_equal(bed.radius, tiny_bed.radius)
    assert not np.allclose(bed.position, tiny_bed.position)
    a, b = (drop(bed, cfg.replace(drop={"height": 0.05})) for _ in range(2))
    assert a.ok and np.array_equal(a.trajectory.z, b.trajectory.z)


def test_a_drop_that_never_rests_is_a_time_limit(tiny_toml, tmp_path, cache_dir, capsys):
    out = tmp_path / "run"
    assert main(["drop", "--config", str(tiny_toml), "--height", "0.2", "--set", "drop.max_time=0.01",
                 "--out", str(out), "--quiet", "--cache-dir", str(cache_dir)]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "time_limit" and meta["partial"] is False and meta["stop_time"] is None
    assert "time_limit" in capsys.readouterr().out


def test_config_takes_only_what_it_uses(capsys):
    for flag in (["--cache-dir", "x"], ["--no-cache"], ["--force"], ["--quiet"]):
        with pytest.raises(SystemExit) as exc:
            main(["config", *flag])
        assert exc.value.code == 2
        assert "unrecognized arguments" in capsys.readouterr().err


def test_every_subcommand_and_option_appears_in_a_test():
    text = "".join(p.read_text() for p in Path(__file__).parent.glob("test_*.py"))
    missing = []
    for name, sub in build_parser()._subparsers._group_actions[0].choices.items():
        if f'"{name}"' not in text:
            missing.append(name)
        for action in sub._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag != "--help" and f'"{flag}"' not in text:
                    missing.append(f"{name} {flag}")
    assert not missing, missing


def test_the_simulator_never_loads_matplotlib_and_the_rest_never_pymunk():
    code = ("import sys, importlib; import bed2d.sim.world, bed2d.sim.bed, bed2d.sim.cache, bed2d.sim.drop, "
            "bed2d.sim.writers; a = 'matplotlib' in sys.modules; "
            "import bed2d.record, bed2d.analysis, bed2d.analysis.trends, bed2d.output.figures, "
            "bed2d.output.animation, bed2d.output.report; print(a)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"
    code = ("import sys, bed2d.record, bed2d.analysis, bed2d.analysis.trends, bed2d.output.figures, "
            "bed2d.output.animation, bed2d.output.report, bed2d.execution.pipelines; print('pymunk' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"
