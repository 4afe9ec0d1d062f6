# The README's two commands: `make demo` and `make test`. Both create .venv when it is missing.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# rendering without a display: EGL first (see README); tests that need GL skip when it is absent
export MUJOCO_GL ?= egl
export PYTHONHASHSEED := 0

.PHONY: test test-slow demo bench tables lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch pinned explicitly so no other package can pull a different (CUDA) build
	$(PY) -m pip install -q "torch==2.13.*" -e ".[dev,learn,distributed]"
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

test-slow: $(STAMP)
	$(PY) -m pytest -m slow

demo: $(STAMP)
	$(VENV)/bin/slung demo paper-sim2 --out out/demo

# the documented set (docs/benchmarks.md, "How the figures are made"): JSON to
# benchmarks/results, then the README's and docs' tables rendered from it
bench: $(STAMP)
	$(PY) benchmarks/model_speed.py --out benchmarks/results/model_speed.json
	$(PY) benchmarks/planner.py --json benchmarks/results/planner.json --plot out/bench/planner.png
	$(PY) benchmarks/env_speed.py --json benchmarks/results/env_speed.json
	$(PY) benchmarks/tables.py

tables: $(STAMP)
	$(PY) benchmarks/tables.py

# ruff (style, pyflakes) and mypy (basic mode, config in pyproject.toml) over the sources
lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(PY) -m mypy

clean:
	rm -rf $(VENV) out .pytest_cache
