"""The docs match the code: sizes, commands that parse, tolerances from the constants, no work history."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from bed2d.analysis import trends
from bed2d.cli import build_parser

ROOT = Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()


def tracked_files():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.stdout.splitlines() if (ROOT / p).suffix in (".py", ".md", ".toml", "")]


def test_readme_and_reports_stay_readable():
    assert len(README.splitlines()) <= 350
    validation = (ROOT / "docs" / "validation.md").read_text()
    assert len(validation.splitlines()) <= 600
    assert re.findall(r"^## .*", validation, re.M)[0] == "## Claims"  # opens with the claims table
    for path in (ROOT / "bed2d").rglob("*.py"):
        assert len(path.read_text().splitlines()) <= 450, path


# numbered work steps and sessions; "stops 3.9 % shallower" and "stop time" are physics
HISTORY = re.compile(r"\b(?:stop|round|session)s? \d+(?:-\d+)?\b(?!\s*(?:%|ms|s\b|T_c|cm|mm|D_b)|\.\d)"
                     r"|/tmp/s\d+|\bearlier (?:round|session|stop)s?\b|whoever plan", re.I)


def test_no_tracked_file_speaks_of_the_history_of_the_work():
    found = []
    for path in tracked_files():
        if path.name == "test_docs.py" or not path.is_file():
            continue
        for n, line in enumerate(path.read_text(errors="ignore").splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    assert not found, "\n".join(found)


def readme_commands():
    for line in README.splitlines():
        m = re.match(r"\s+(?:\$ )?(bed2d \S.*)", line)
        if m:
            yield m.group(1)


@pytest.mark.parametrize("line", list(readme_commands()))
def test_every_readme_command_parses(line):
    command = re.sub(r"\[[^\]]*\]", "", line.split("  #")[0]).strip()  # drop comments and [optional] parts
    command = command.replace("N | --scheduler", "2 --scheduler")
    argv = shlex.split(command)[1:]
    args = build_parser().parse_args(argv)  # exits 2 on an option that does not exist
    assert args.command == argv[0]


def test_readme_states_the_trend_rules_of_the_code():
    rules = ["the joint coefficient's 95 % interval excludes 0",
             "no fixed depth's 95 % interval lies wholly below 0",
             f"spread by less than {trends.FAST_SPREAD_MAX:.0%}".replace("%", " %"),
             f"more than {trends.JUMP_SLOPE_SIGMAS:g} standard errors above 0",
             f"R^2 >= {trends.DEPTH_SPEED_R2_MIN}"]
    for rule in rules:
        assert rule in README, rule


def test_readme_paths_exist():
    for path in re.findall(r"(?:experiments|docs|benchmarks)/[\w/]+\.(?:py|md)", README):
        assert (ROOT / path).exists(), path


DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "experiments").rglob("README.md"))]
SCRIPT_COMMAND = re.compile(r"python (experiments/[\w/]+\.py|benchmarks/\w+\.py)([^`\n]*)")
HELP_OF_EACH = """
import contextlib, io, json, runpy, sys
out = {}
for script in sys.argv[1:]:
    buf = io.StringIO()
    sys.argv, path = [script, "--help"], list(sys.path)
    sys.path.insert(0, script.rpartition("/")[0])  # as `python SCRIPT` puts its folder first
    with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
        runpy.run_path(script, run_name="__main__")
    sys.path[:] = path
    out[script] = buf.getvalue()
print(json.dumps(out))
"""


def test_every_script_command_in_the_docs_exists_with_its_options():
    """README.md's, docs/'s and the studies' READMEs' `python experiments/...py --option ...` lines name a
    script that exists and options its --help lists (every script's --help in one interpreter)."""
    commands = []
    for doc in DOCUMENTS:
        for n, line in enumerate(doc.read_text().splitlines(), 1):
            for script, rest in SCRIPT_COMMAND.findall(line):
                if "FOLDER" not in script:
                    options = re.findall(r"(?<![\w-])--[a-z][\w-]*", rest)
                    commands.append((f"{doc.relative_to(ROOT)}:{n}", script, options))
    scripts = sorted({script for _, script, _ in commands})
    missing = [f"{where}: {script}" for where, script, _ in commands if not (ROOT / script).is_file()]
    assert not missing, "\n".join(missing)
    proc = subprocess.run([sys.executable, "-c", HELP_OF_EACH, *scripts], cwd=ROOT, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    helps = json.loads(proc.stdout.splitlines()[-1])
    unknown = [f"{where}: {script} {option}" for where, script, options in commands for option in options
               if option not in helps[script]]
    assert not unknown, "\n".join(unknown)
    assert len(scripts) >= 20


def test_the_readme_sweep_table_is_a_valid_sweep(tmp_path):
    from bed2d.execution.sweep import load_sweep
    (tmp_path / "sweep.toml").write_text(re.search(r"```toml\n(.*?)```", README, re.S).group(1))
    cfg, spec = load_sweep(tmp_path / "sweep.toml")
    # 3 seeds x 8 speeds x 2 impact points x 2 diameters x 2 frictions
    assert len(spec.configs(cfg)) == 192 and spec.varied()[:2] == ["projectile.diameter", "bed.friction"]
