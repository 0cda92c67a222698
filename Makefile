# motionbase: `make demo` and `make test` set everything up themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test lint codegen demo bench clean

venv: $(STAMP)

# the package (compiling generated/ into motionbase._kernels) and its test tools
$(STAMP): pyproject.toml setup.py src/motionbase/_kernels.c $(wildcard generated/*)
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,dev]'
	touch $(STAMP)

test: venv
	$(PY) -m pytest

lint: venv
	$(VENV)/bin/ruff check src model codegen tests benchmarks
	$(VENV)/bin/ruff format --check src model codegen tests benchmarks
	$(VENV)/bin/mypy

# regenerate the C kernels from model/, then rebuild the extension from them
codegen: venv
	$(PY) -m codegen.generate
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .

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
