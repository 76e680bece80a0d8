# Two commands do all the set-up on a machine with Python 3.11+:
#   make demo   installs bed2d in .venv and runs its main job on the embedded default
#   make test   installs the test extra and runs the test suite (all but the physics trend suite) on every core
#   make coverage  the test suite under coverage (a quarter slower)
#   make test-trends  the physics trend suite: `bed2d check --scaling --shapes --intrusion` on the default, one test per trend
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out/demo

.PHONY: demo test test-trends test-fast coverage venv clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

venv: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .

demo: venv
	$(BIN)/bed2d reproduce --out $(OUT)

test: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m pytest -n auto --dist loadgroup -m "not trends"

coverage: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m pytest -n auto --dist loadgroup -m "not trends" --cov=bed2d --cov-report=term:skip-covered

test-trends: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m pytest -m trends

test-fast: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m pytest -n auto --dist loadgroup -m "not slow"

clean:
	rm -rf $(VENV) out
