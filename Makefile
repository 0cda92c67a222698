# motionbase: `make demo` and `make test` set everything up themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
RUNTIME := $(VENV)/.runtime
STAMP := $(VENV)/.installed
BUILT := $(VENV)/.built

.PHONY: venv test test-fast lint codegen docs demo bench sanitize clean

venv: $(STAMP) $(BUILT)

# the venv and the package's run-time dependencies (pyproject's), without the package: built once, by $(BUILT)
$(RUNTIME): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "setuptools==80.9.0" wheel
	$(PY) -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" \
		> $(VENV)/runtime.txt
	$(PY) -m pip install --quiet -r $(VENV)/runtime.txt
	touch $(RUNTIME)

# the test and lint tools (the extras test and dev); after the package's build, so that two pips never share the venv
$(STAMP): $(RUNTIME) | $(BUILT)
	$(PY) -c "import tomllib; extras = tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']; \
	print('\n'.join(extras['test'] + extras['dev']))" > $(VENV)/extras.txt
	$(PY) -m pip install --quiet -r $(VENV)/extras.txt
	touch $(STAMP)

# the package in editable mode: setup.py has this Makefile build libmb (below) and links the bindings to it;
# rebuilt when generated/, the C runtime, a binding or the build changes
$(BUILT): $(RUNTIME) setup.py Makefile src/motionbase/_kernels.c src/motionbase/_live.c src/motionbase/_mpc.c \
		$(wildcard src/libmb/*) $(wildcard generated/*)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(BUILT)

# the whole suite, on every core (pytest-xdist; a docs page's blocks on one worker: --dist loadgroup), then the real-time sessions alone, whose deadlines and
# packet counts a second worker's load would move (the `realtime` marker); TEST_JOBS=1 runs it in one process
TEST_JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PYTEST_JOBS = $(if $(filter 1,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist loadgroup)
# OpenBLAS's threads, one per core in every worker, spin against each other: one each
TEST_ENV = OPENBLAS_NUM_THREADS=1
test: venv
	$(TEST_ENV) $(PY) -m pytest $(PYTEST_JOBS) -m "not realtime"
	$(TEST_ENV) $(PY) -m pytest -m realtime

# the edit-test loop: no slow, heavy or real-time tests, a tenth of the hypothesis cases
test-fast: venv
	$(TEST_ENV) HYPOTHESIS_PROFILE=dev $(PY) -m pytest $(PYTEST_JOBS) -q -m "not slow and not heavy and not realtime"

lint: venv
	$(VENV)/bin/ruff check src model codegen tests benchmarks docs/tables.py
	$(VENV)/bin/ruff format --check src model codegen tests benchmarks docs/tables.py
	$(VENV)/bin/mypy

# regenerate the C kernels from model/ (and docs/matrices.md), then rebuild the extension
codegen: $(STAMP)
	$(PY) -m codegen.generate
	$(PY) -m model.report > docs/matrices.md.tmp && mv docs/matrices.md.tmp docs/matrices.md
	$(MAKE) $(BUILT)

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

# libmb, the bindings and the kernel, safety, fuzz and MPC tests (mb_mpc_solve, and mb_mpc_step against
# its Python reference, through _mpc) with AddressSanitizer and UBSan: libmb is this Makefile's archive
# in a configuration of its own (LIBMB_CFLAGS), the bindings link it, and libmb's own C tests
# (tests/test_libmb.c, test_mb_live.c, test_mb_mpc.c) link it too (MOTIONBASE_LIBMB names it). Not the tests
# of CasADi's codegen, which dlopens with RTLD_DEEPBIND, which ASan refuses.
SAN := build/sanitize
SANFLAGS := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g
sanitize: $(STAMP)
	rm -rf $(SAN) && mkdir -p $(SAN)
	LIBMB_CFLAGS="-O3 $(SANFLAGS)" CFLAGS="$(SANFLAGS)" LDFLAGS="$(SANFLAGS)" \
		$(PY) setup.py -q build_ext --build-lib $(SAN) --build-temp $(SAN)/tmp
	cd src && find motionbase \( -name "*.py" -o -name "*.toml" \) -exec cp --parents {} ../$(SAN) \;
	export PYTHONPATH=$(SAN) ASAN_OPTIONS=detect_leaks=0:verify_asan_link_order=0 UBSAN_OPTIONS=print_stacktrace=1 \
	LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libubsan.so)"; \
	$(PY) -c "import motionbase._kernels as k; assert '$(SAN)' in k.__file__, k.__file__" && \
	$(PY) -m pytest -q -p no:cacheprovider tests/test_kernels.py tests/test_safety.py tests/test_fuzz.py tests/test_supervisor.py tests/test_recording.py \
		-k "not generated_code_is_current and not codegen_is_deterministic and not selects_compute_what_casadi_writes" && \
	$(PY) -m pytest -q -p no:cacheprovider -m "not slow" tests/test_mpc.py -k "not step_in_c"
	MOTIONBASE_LIBMB=$(SAN)/motionbase/libmb UBSAN_OPTIONS=print_stacktrace=1 \
		$(PY) -m pytest -q -p no:cacheprovider tests/test_libmb.py tests/test_live.py tests/test_mpc.py \
		tests/test_motion_laws.py -k "supervisor_paths or runner_in_c or step_in_c or motion_laws_in_c"

clean:
	rm -rf $(VENV) build src/*.egg-info src/motionbase/*.so src/motionbase/libmb

# libmb, the C library (docs/c-interface.md): the runtime, the live runner, the MPC's QP and every other
# src/libmb/*.c, and the generated kernels (with their x86-64-v3 build where GCC targets x86-64), in one
# position-independent static archive. This is its one build: setup.py has it built (libmb-archive) and
# links the bindings to it, the package carries it (export fmu links it), the tests link it, and
# `make libmb PREFIX=DIR` installs it: DIR/lib/libmb.a, the headers in DIR/include/motionbase/,
# DIR/lib/pkgconfig/motionbase.pc and the CMake package DIR/lib/cmake/motionbase/. No Python.
# CC, AR and LIBMB_CFLAGS choose the configuration, e.g. a cross compiler (CC=aarch64-linux-gnu-gcc
# AR=aarch64-linux-gnu-ar); each has its own folder, each source is compiled once in it.
.PHONY: libmb libmb-archive libmb-info test-aarch64
PREFIX ?= /usr/local
LIBMB_CFLAGS ?= -O3
# -fPIC: the archive goes into shared objects (the bindings, an FMU, a plugin); -fvisibility=hidden keeps
# the kernels' calls direct (PIC with interposable symbols costs 28 % more instructions per period: 809 M
# against 632 M for the example, callgrind) and libmb's symbols out of such an object's exports; a
# program links them statically as usual
LIBMB_FLAGS = -std=c99 -fno-math-errno -fPIC -fvisibility=hidden -pthread -Wall -Wextra $(LIBMB_CFLAGS)
LIBMB_LIBS = -lm -pthread
LIBMB_SOURCES := $(wildcard src/libmb/*.c) generated/mb_kernels.c
LIBMB_HEADERS := $(wildcard src/libmb/*.h) generated/mb_kernels.h generated/mb_layout.h
LIBMB_VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' pyproject.toml)
# a value as one shell word, quoted: every path and flag that reaches a shell
sq = '$(subst ','\'',$(1))'
# the configuration's folder: the compiler's target and a checksum of the compiler (its name and
# --version), ar and the flags, so that another CC or LIBMB_CFLAGS builds anew instead of reusing objects
LIBMB_TRIPLE := $(shell $(CC) -dumpmachine)
LIBMB_SUM := $(shell { printf '%s\n' $(call sq,$(CC)) $(call sq,$(AR)) $(call sq,$(LIBMB_FLAGS)); $(CC) --version; } 2>&1 | cksum)
LIBMB_DIR := build/libmb/$(LIBMB_TRIPLE)-$(firstword $(LIBMB_SUM))
LIBMB_OBJECTS := $(addprefix $(LIBMB_DIR)/,$(notdir $(LIBMB_SOURCES:.c=.o)))
# the runtime and the x86-64-v3 kernels in one member (a partial link): the runtime refers to those
# weakly, and a weak reference does not pull a member out of an archive
LIBMB_MEMBERS := $(LIBMB_DIR)/mb_loop.o $(filter-out $(LIBMB_DIR)/mb_runtime.o $(LIBMB_DIR)/mb_kernels_v3.o,$(LIBMB_OBJECTS))

# each object written under a temporary name and renamed: a build interrupted, or two at once, leave no
# half-written object; -MMD: rebuilt when a header it includes changes
LIBMB_COMPILE = $(CC) $(LIBMB_FLAGS) -Igenerated -Isrc/libmb -MMD -MP -MT $@ -MF $@.d$$$$ -c $< -o $@.tmp$$$$ && \
	mv -f $@.d$$$$ $(@:.o=.d) && mv -f $@.tmp$$$$ $@
$(LIBMB_DIR)/%.o: src/libmb/%.c | $(LIBMB_DIR)
	$(LIBMB_COMPILE)
$(LIBMB_DIR)/%.o: generated/%.c | $(LIBMB_DIR)
	$(LIBMB_COMPILE)
$(LIBMB_DIR)/mb_loop.o: $(LIBMB_DIR)/mb_runtime.o $(LIBMB_DIR)/mb_kernels_v3.o
	$(CC) -r -nostdlib $^ -o $@.tmp$$$$ && mv -f $@.tmp$$$$ $@
$(LIBMB_DIR)/libmb.a: $(LIBMB_MEMBERS)
	rm -f $@.tmp$$$$ && $(AR) rcs $@.tmp$$$$ $^ && mv -f $@.tmp$$$$ $@
$(LIBMB_DIR):
	mkdir -p $@
-include $(wildcard $(LIBMB_DIR)/*.d)

libmb-archive: $(LIBMB_DIR)/libmb.a

# the configuration, for setup.py (which copies the archive, headers and sources into the package,
# motionbase/libmb/, with these lines as build.txt) and for the tests
libmb-info:
	$(info folder=$(LIBMB_DIR))
	$(info configuration=$(notdir $(LIBMB_DIR)))
	$(info cc=$(CC))
	$(info ar=$(AR))
	$(info libmb_cflags=$(LIBMB_CFLAGS))
	$(info cflags=$(LIBMB_FLAGS))
	$(info libs=$(LIBMB_LIBS))
	$(info target=$(LIBMB_TRIPLE))
	$(info headers=$(LIBMB_HEADERS))
	$(info sources=$(LIBMB_SOURCES))
	@:

# every path quoted; src/libmb/install/install.sh refuses a PREFIX pkg-config could not read and a
# folder where a file is to go, before it installs anything
libmb: $(LIBMB_DIR)/libmb.a
	sh src/libmb/install/install.sh $(call sq,$(value PREFIX)) $(call sq,$(LIBMB_VERSION)) $(call sq,$(LIBMB_TRIPLE)) \
		$(LIBMB_DIR)/libmb.a $(LIBMB_HEADERS)

# libmb's C tests (tests/test_libmb.c, test_mb_live.c) built for aarch64 with Debian's
# gcc-aarch64-linux-gnu and run under qemu-user; skips, saying why, where either is absent
test-aarch64: venv
	$(PY) -m pytest -q -rs tests/test_libmb_aarch64.py
