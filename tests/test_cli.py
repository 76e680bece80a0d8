import json
import math
import subprocess
import sys
import tomllib

import pytest

from bed2d.cli import main
from bed2d.spec import Config

BAD_SETTINGS = [
    "bed.grain_diameter=0", "bed.grain_diameter=-0.002", "bed.grain_diameter=nan", "bed.grain_diameter=inf",
    "bed.grain_diameter='big'", "bed.polydispersity=1.0", "bed.polydispersity=-0.1", "bed.friction=-1",
    "bed.friction=3", "bed.wall_friction=nan", "bed.restitution=2", "bed.grain_density=0", "bed.thickness=-1",
    "bed.width=0", "bed.fill_depth=0.001", "bed.seed=-1", "bed.seed=1.5", "bed.size_ratio=0.5",
    "bed.large_fraction=1.5", "bed.size_distribution='normal'", "bed.settle_speed=0",
    "projectile.diameter=0", "projectile.diameter=0.2", "projectile.density=-7800", "projectile.friction=-0.2",
    "projectile.x_offset=1.0", "drop.height=-0.1", "drop.height=nan", "drop.rest_time=0", "drop.max_time=inf",
    "drop.record_stride=0", "drop.freeze_beyond=-1", "solver.dt=0", "solver.dt=-1e-4", "solver.iterations=0", "solver.iterations=10.5",
    "solver.collision_slop=0.5", "solver.overlap_relaxation_time=0", "solver.broadphase='octree'",
    "projectile.diamter=0.02", "bedd.width=0.1", "nodot=1",
]


@pytest.mark.parametrize("setting", BAD_SETTINGS)
def test_bad_setting_exits_2_with_one_line(setting, capsys):
    assert main(["config", "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("bed2d: error: ") and "\n" not in err
    key = setting.split("=")[0]
    section = key.split(".")[0]
    # the whole field, or the section where the section itself is unknown, or the item that is malformed
    named = key if section in Config().to_dict() else (section if "." in key else setting)
    assert named in err, err


def test_config_prints_complete_toml(capsys):
    assert main(["config"]) == 0
    assert Config.from_dict(tomllib.loads(capsys.readouterr().out)) == Config()


def test_config_file_errors(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[bed\nwidth = 1\n")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[bed]\nwidht = 0.1\n")
    for args, needle in [([str(tmp_path / "missing.toml")], "cannot read"), ([str(bad)], "line 1"),
                         ([str(unknown)], "did you mean 'width'")]:
        assert main(["config", "--config", *args]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1


def test_out_path_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["drop", "--out", str(f), "--height", "0.1"]) == 2
    assert "--out" in capsys.readouterr().err


def test_no_traceback_from_the_installed_command(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "bed2d", "drop", "--height", "-1", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") == 0
    assert "drop.height" in proc.stderr


def test_drop_command_writes_files(tmp_path, cache_dir, capsys):
    import conftest
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(conftest.tiny_config().to_toml())
    out = tmp_path / "run"
    assert main(["drop", "--config", str(cfg), "--height", "0.1", "--out", str(out), "--quiet",
                 "--cache-dir", str(cache_dir)]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["config"]["drop"]["height"] == 0.1 and meta["status"] == "ok"
    assert (out / "trajectory.csv").read_text().startswith("t,z,v,a,a_smooth,f_contact")
    assert "final depth" in capsys.readouterr().out


def _numeric_fields():
    for section, values in Config().to_dict().items():
        for name, value in values.items():
            if not isinstance(value, str):
                yield f"{section}.{name}"


# values a field's own rule allows but another field's rule then refuses (Config.__post_init__)
REFUSED_WITH_THE_DEFAULTS = {("bed.friction", "0"), ("projectile.x_offset", "-1")}


def _field_rule_allows(field: str, raw: str) -> bool:
    """What the field's documented rule says of the value, read from its metadata, not from the CLI."""
    import dataclasses
    section, name = field.split(".")
    meta = next(f.metadata for f in dataclasses.fields(type(getattr(Config(), section))) if f.name == name)
    value = {"0": 0.0, "-1": -1.0, "nan": math.nan, "inf": math.inf}.get(raw)
    if value is None or not math.isfinite(value):
        return False
    return (meta["kind"] is not int or value.is_integer()) and meta["check"](value)


@pytest.mark.parametrize("field", list(_numeric_fields()))
@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "'abc'"])
def test_every_field_runs_or_exits_2_naming_it(field, value, capsys):
    code = main(["config", "--set", f"{field}={value}"])
    out, err = capsys.readouterr()
    expected = 0 if _field_rule_allows(field, value) and (field, value) not in REFUSED_WITH_THE_DEFAULTS else 2
    assert code == expected, (code, err)
    if code == 2:
        assert err.strip().startswith("bed2d: error: ") and err.strip().count("\n") == 0
        assert field in err, err
    else:
        assert f"{field.split('.')[1]} = " in out and not err


def test_huge_bed_needs_force(capsys):
    args = ["bed", "--set", "bed.width=2.0", "--set", "bed.fill_depth=1.0"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--force" in err and "grains" in err and err.count("\n") == 1


def test_output_piped_into_a_reader_that_stops_early_is_no_traceback():
    # `true` exits at once, before the interpreter has started: every write meets a closed pipe
    proc = subprocess.run(f"{sys.executable} -m bed2d config | true", shell=True, capture_output=True, text=True)
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
