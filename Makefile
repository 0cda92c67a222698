# motionbase: `make demo` and `make test` set everything up themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
RUNTIME := $(VENV)/.runtime
STAMP := $(VENV)/.installed
BUILT := $(VENV)/.built

.PHONY: venv test test-fast lint codegen docs demo bench sanitize clean

venv: $(STAMP) $(BUILT)

# the package and what it needs at run time: all `make demo` installs
$(RUNTIME): pyproject.toml setup.py
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "setuptools==80.9.0" wheel
	$(PY) -m pip install --quiet -e .
	touch $(RUNTIME) $(BUILT)

# the test and lint tools (the extras test and dev), without building the package again
$(STAMP): $(RUNTIME)
	$(PY) -c "import tomllib; extras = tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']; \
	print('\n'.join(extras['test'] + extras['dev']))" > $(VENV)/extras.txt
	$(PY) -m pip install --quiet -r $(VENV)/extras.txt
	touch $(STAMP)

# the compiled kernels: generated/, the C runtime and the binding, rebuilt when any changes
$(BUILT): $(RUNTIME) src/motionbase/_kernels.c src/motionbase/_live.c src/motionbase/_mpc.c $(wildcard src/libmb/*) $(wildcard generated/*)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(BUILT)

test: venv
	$(PY) -m pytest

# the edit-test loop, under a minute: no slow tests, a tenth of the hypothesis cases
test-fast: venv
	HYPOTHESIS_PROFILE=dev $(PY) -m pytest -q -m "not slow"

lint: venv
	$(VENV)/bin/ruff check src model codegen tests benchmarks docs/tables.py
	$(VENV)/bin/ruff format --check src model codegen tests benchmarks docs/tables.py
	$(VENV)/bin/mypy

# regenerate the C kernels from model/ (and docs/matrices.md), then rebuild the extension
codegen: $(STAMP)
	$(PY) -m codegen.generate
	$(PY) -m model.report > docs/matrices.md.tmp && mv docs/matrices.md.tmp docs/matrices.md
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(BUILT)

# the result tables quoted in docs/ from fresh outputs (docs/tables.py), and docs/matrices.md;
# tests/test_docs_tables.py fails when they are stale
docs: venv
	$(PY) docs/tables.py
	$(PY) -m model.report > docs/matrices.md.tmp && mv docs/matrices.md.tmp docs/matrices.md

demo: $(BUILT)
	$(VENV)/bin/motionbase simulate --scenario paper --out results

# timings against peers in one process; results in benchmarks/results.json
bench: venv
	$(PY) benchmarks/bench_startup.py
	$(PY) benchmarks/bench_kernels.py
	$(PY) benchmarks/bench_controller.py
	$(PY) benchmarks/bench_scenario.py
	$(PY) benchmarks/bench_accuracy.py
	$(PY) benchmarks/bench_plant.py
	$(PY) benchmarks/bench_batch.py
	$(PY) benchmarks/bench_memory.py
	$(PY) benchmarks/bench_sweep.py
	$(PY) benchmarks/bench_live.py
	$(PY) benchmarks/bench_fmu.py
	$(PY) benchmarks/bench_mpc.py

# the kernels, libmb and the bindings built with AddressSanitizer and UBSan, the kernel, safety,
# fuzz and MPC tests (mb_mpc_solve, and mb_mpc_step against its Python reference, through _mpc) run
# on them (not those of CasADi's codegen, which dlopens with RTLD_DEEPBIND, which ASan refuses);
# and libmb's own C tests (tests/test_libmb.c, test_mb_live.c, test_mb_mpc.c) under both sanitizers
SAN := build/sanitize
SANFLAGS := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g
sanitize: $(STAMP)
	rm -rf $(SAN) && mkdir -p $(SAN)
	CFLAGS="$(SANFLAGS)" LDFLAGS="$(SANFLAGS)" $(PY) setup.py -q build_clib --build-temp $(SAN)/tmp --build-clib $(SAN)/tmp \
		build_ext --build-lib $(SAN) --build-temp $(SAN)/tmp
	cd src && find motionbase \( -name "*.py" -o -name "*.toml" \) -exec cp --parents {} ../$(SAN) \;
	export PYTHONPATH=$(SAN) ASAN_OPTIONS=detect_leaks=0:verify_asan_link_order=0 UBSAN_OPTIONS=print_stacktrace=1 \
	LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libubsan.so)"; \
	$(PY) -c "import motionbase._kernels as k; assert '$(SAN)' in k.__file__, k.__file__" && \
	$(PY) -m pytest -q -p no:cacheprovider tests/test_kernels.py tests/test_safety.py tests/test_fuzz.py tests/test_supervisor.py tests/test_recording.py \
		-k "not generated_code_is_current and not codegen_is_deterministic and not selects_compute_what_casadi_writes" && \
	$(PY) -m pytest -q -p no:cacheprovider -m "not slow" tests/test_mpc.py -k "not step_in_c"
	SANITIZE_CFLAGS="$(SANFLAGS)" $(PY) -m pytest -q -p no:cacheprovider tests/test_libmb.py tests/test_live.py tests/test_mpc.py \
		tests/test_motion_laws.py -k "supervisor_paths or runner_in_c or step_in_c or motion_laws_in_c"

clean:
	rm -rf $(VENV) build src/*.egg-info src/motionbase/*.so

# libmb as a C library (docs/c-interface.md): `make libmb PREFIX=DIR` installs DIR/lib/libmb.a
# (libmb, the live runner and the generated kernels, with their x86-64-v3 build where GCC targets
# x86-64), the headers in DIR/include/motionbase/, DIR/lib/pkgconfig/motionbase.pc and the CMake
# package DIR/lib/cmake/motionbase/. No Python. CC, AR and LIBMB_CFLAGS choose the toolchain: a
# cross compiler builds into its own folder (CC=aarch64-linux-gnu-gcc AR=aarch64-linux-gnu-ar).
.PHONY: libmb test-aarch64
PREFIX ?= /usr/local
LIBMB_CFLAGS ?= -O3
LIBMB_DIR = build/libmb/$(shell $(CC) -dumpmachine)
# -fPIC: the archive may go into a shared object (a plugin, an FMU); -fvisibility=hidden, as setup.py
# has it, keeps the kernels' calls direct (PIC with interposable symbols costs 28 % more
# instructions per period: 809 M against 632 M for the example, callgrind) and libmb's symbols out of
# such an object's exports; a program links them statically as usual
LIBMB_FLAGS = -std=c99 -fno-math-errno -fPIC -fvisibility=hidden -Wall -Wextra -Igenerated -Isrc/libmb $(LIBMB_CFLAGS)
LIBMB_HEADERS := src/libmb/mb_runtime.h src/libmb/mb_live.h src/libmb/mb_motion.h src/libmb/mb_tanh.h generated/mb_kernels.h \
	generated/mb_layout.h
LIBMB_VERSION = $(shell sed -n 's/^version = "\(.*\)"/\1/p' pyproject.toml)

$(LIBMB_DIR)/%.o: src/libmb/%.c $(LIBMB_HEADERS) Makefile
	@mkdir -p $(@D)
	$(CC) $(LIBMB_FLAGS) -pthread -c $< -o $@
$(LIBMB_DIR)/mb_kernels.o: generated/mb_kernels.c generated/mb_kernels.h Makefile
	@mkdir -p $(@D)
	$(CC) $(LIBMB_FLAGS) -c $< -o $@
$(LIBMB_DIR)/mb_kernels_v3.o: generated/mb_kernels.c
# the runtime and the x86-64-v3 kernels in one object: the runtime refers to those weakly, and a
# weak reference does not pull a member out of an archive
$(LIBMB_DIR)/mb_loop.o: $(LIBMB_DIR)/mb_runtime.o $(LIBMB_DIR)/mb_kernels_v3.o
	$(CC) -r -nostdlib $^ -o $@
$(LIBMB_DIR)/libmb.a: $(LIBMB_DIR)/mb_loop.o $(LIBMB_DIR)/mb_kernels.o $(LIBMB_DIR)/mb_live.o $(LIBMB_DIR)/mb_motion.o
	rm -f $@ && $(AR) rcs $@ $^

libmb: $(LIBMB_DIR)/libmb.a
	@test -n "$(PREFIX)" || { echo "make libmb PREFIX=DIR"; exit 2; }
	install -d $(PREFIX)/lib/pkgconfig $(PREFIX)/lib/cmake/motionbase $(PREFIX)/include/motionbase
	install -m 644 $< $(PREFIX)/lib/libmb.a
	install -m 644 $(LIBMB_HEADERS) $(PREFIX)/include/motionbase/
	sed -e 's|@PREFIX@|$(abspath $(PREFIX))|' -e 's|@VERSION@|$(LIBMB_VERSION)|' src/libmb/install/motionbase.pc.in \
		> $(PREFIX)/lib/pkgconfig/motionbase.pc
	for f in motionbaseConfig motionbaseConfigVersion; do \
		sed -e 's|@VERSION@|$(LIBMB_VERSION)|' src/libmb/install/$$f.cmake.in > $(PREFIX)/lib/cmake/motionbase/$$f.cmake; \
	done
	@echo "installed libmb $(LIBMB_VERSION) ($$($(CC) -dumpmachine)) in $(abspath $(PREFIX))"

# libmb's C tests (tests/test_libmb.c, test_mb_live.c) built for aarch64 with Debian's
# gcc-aarch64-linux-gnu and run under qemu-user; skips, saying why, where either is absent
test-aarch64: venv
	$(PY) -m pytest -q -rs tests/test_libmb_aarch64.py
