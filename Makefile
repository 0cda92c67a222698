# motionbase: `make demo` and `make test` set everything up themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
BUILT := $(VENV)/.built

.PHONY: venv test lint codegen demo bench clean

venv: $(BUILT)

# the package's dependencies and test tools, and the package itself
$(STAMP): pyproject.toml setup.py
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "setuptools==80.9.0" wheel
	$(PY) -m pip install --quiet -e '.[test,dev]'
	touch $(STAMP) $(BUILT)

# the compiled kernels: generated/ and the binding, rebuilt when either changes
$(BUILT): $(STAMP) src/motionbase/_kernels.c $(wildcard generated/*)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(BUILT)

test: venv
	$(PY) -m pytest

lint: venv
	$(VENV)/bin/ruff check src model codegen tests benchmarks
	$(VENV)/bin/ruff format --check src model codegen tests benchmarks
	$(VENV)/bin/mypy

# regenerate the C kernels from model/ (and docs/matrices.md), then rebuild the extension
codegen: $(STAMP)
	$(PY) -m codegen.generate
	$(PY) -m model.report > docs/matrices.md
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(BUILT)

demo: venv
	$(VENV)/bin/motionbase simulate --scenario paper --out results

# timings against peers in one process; results in benchmarks/results.json
bench: venv
	$(PY) benchmarks/bench_kernels.py
	$(PY) benchmarks/bench_controller.py
	$(PY) benchmarks/bench_scenario.py
	$(PY) benchmarks/bench_batch.py

clean:
	rm -rf $(VENV) build src/*.egg-info src/motionbase/*.so
