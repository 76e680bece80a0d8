"""Every quick-experiment script runs with --quick, as a user would start it, and says what it wrote."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).parents[1] / "experiments"
SCRIPTS = sorted(p for p in EXPERIMENTS.glob("*.py") if not p.name.startswith("_"))


def test_there_are_quick_experiments_and_each_is_short():
    assert len(SCRIPTS) >= 5
    for path in [*SCRIPTS, *EXPERIMENTS.glob("_*.py")]:
        assert len(path.read_text().splitlines()) < 100, path.name


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_script_runs_quick(script, tmp_path, cache_dir):
    env = {**os.environ, "BED2D_CACHE_DIR": str(cache_dir)}
    proc = subprocess.run([sys.executable, str(script), "--quick", "--out", str(tmp_path)], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written, "wrote nothing"
    assert str(tmp_path) in proc.stdout  # it tells the user where its output is
