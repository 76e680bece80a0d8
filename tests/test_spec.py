import math
import tomllib

import pytest

from bed2d.spec import Config, ConfigError

from bed2d.spec_toml import load_config, with_overrides


def test_defaults_are_valid_and_documented():
    cfg = Config()
    text = cfg.to_toml()
    assert Config.from_dict(tomllib.loads(text)) == cfg
    for line in text.splitlines():
        if "=" in line:
            assert "#" in line, f"field without a comment: {line}"


@pytest.mark.parametrize("override, field", [
    ("bed.grain_diameter=0", "bed.grain_diameter"),
    ("bed.grain_diameter=-1", "bed.grain_diameter"),
    ("bed.grain_density=nan", "bed.grain_density"),
    ("solver.dt=inf", "solver.dt"),
    ("solver.iterations=2.5", "solver.iterations"),
    ("solver.iterations=0", "solver.iterations"),
    ("bed.polydispersity=1", "bed.polydispersity"),
    ("bed.friction=-0.1", "bed.friction"),
    ("bed.restitution=1.5", "bed.restitution"),
    ("bed.size_distribution='gaussian'", "bed.size_distribution"),
    ("drop.height=-0.1", "drop.height"),
    ("projectile.diameter=0.2", "projectile.diameter"),
    ("bed.fill_depth=0.02", "bed.fill_depth"),
    ("bed.width='wide'", "bed.width"),
    ("bed.seed=true", "bed.seed"),
    ("solver.overlap_relaxation_time=0.001", "solver.overlap_relaxation_time"),
])
def test_bad_values_name_the_field(override, field):
    with pytest.raises(ConfigError) as err:
        with_overrides(Config(), [override])
    msg = str(err.value)
    assert msg.startswith(field) and "\n" not in msg


def test_unknown_field_suggests_the_right_one():
    with pytest.raises(ConfigError, match="did you mean 'diameter'"):
        with_overrides(Config(), ["projectile.diamter=0.02"])


def test_toml_file_and_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[projectile]\ndiameter = 0.02\n")
    cfg = load_config(path, ["drop.height=0.3"])
    assert cfg.projectile.diameter == 0.02 and cfg.drop.height == 0.3
    assert cfg.bed == Config().bed


def test_malformed_toml_gives_its_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[bed]\nwidth = = 3\n")
    with pytest.raises(ConfigError, match="malformed TOML.*line 2"):
        load_config(path)


def test_missing_file():
    with pytest.raises(ConfigError, match="cannot read"):
        load_config("/nonexistent/x.toml")


def test_frictionless_grains_need_frictionless_partners():
    with pytest.raises(ConfigError, match="bed.friction"):
        Config().replace(bed={"friction": 0.0})
    cfg = Config().replace(bed={"friction": 0.0, "wall_friction": 0.0}, projectile={"friction": 0.0})
    assert cfg.bed.friction == 0.0


def test_bidisperse_mean_diameter():
    import numpy as np
    from bed2d.sim.bed import grain_diameters
    spec = Config().replace(bed={"size_distribution": "bidisperse", "size_ratio": 1.4}).bed
    d = grain_diameters(spec, 20000, np.random.default_rng(0))
    assert len(np.unique(d)) == 2
    assert math.isclose(d.mean(), spec.grain_diameter, rel_tol=0.01)
    assert math.isclose(d.max() / d.min(), 1.4)


def test_drop_iterations_follow_the_bed_unless_given():
    import warnings
    from bed2d.spec import drop_iterations_rule, grain_layers
    cfg = Config()
    assert cfg.solver.iterations == "auto" and grain_layers(cfg.bed) == 36 and cfg.drop_iterations == 60
    deep = cfg.replace(bed={"fill_depth": 2 * cfg.bed.fill_depth})
    assert deep.drop_iterations == 2 * cfg.drop_iterations == 120
    assert cfg.replace(bed={"fill_depth": 0.108}).drop_iterations == 90
    assert drop_iterations_rule(cfg.bed.__class__(fill_depth=0.03)) == 60  # never fewer than 60
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert deep.replace(solver={"iterations": 150}).drop_iterations == 150  # at or above the rule: silent
    with pytest.warns(UserWarning, match=r"solver.iterations = 60 is below the 120 that a pile 72 grain layers"):
        assert deep.replace(solver={"iterations": 60}).drop_iterations == 60
    assert with_overrides(cfg, ["solver.iterations=auto"]).solver.iterations == "auto"
    with pytest.raises(ConfigError, match=r"solver.iterations = 'many': must be 'auto' or a number"):
        with_overrides(cfg, ["solver.iterations='many'"])


def test_a_time_step_too_long_for_the_grains_warns_with_the_one_that_keeps_to_the_rule():
    import warnings
    cfg = Config()
    fine = {"grain_diameter": 0.016 / 12, "fill_depth": 0.0827}  # 12 grains across: 0.21 grain diameters a step
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Config()  # the default moves 0.139 a step
        cfg.replace(bed=fine, solver={"dt": 6.667e-5})
        cfg.replace(bed=fine, solver={"engine": "box2d"})  # the rule is pymunk's
    with pytest.warns(UserWarning, match=r"solver.dt = 0.0001 s: a projectile at 7 sqrt\(g D_b\) moves 0.21 grain "
                                         r"diameters a step, more than the 0.14 converged in dt; solver.dt = 6.73e-05 s"):
        cfg.replace(bed=fine)
    with pytest.warns(UserWarning, match=r"moves 0.20 grain diameters"):  # g doubled: V_c up by sqrt(2)
        cfg.replace(bed={"gravity": 2 * cfg.bed.gravity})
