# hssv_casadi: set-up, code generation, build, tests, the paper's scenarios.
#   make reproduce   everything from a fresh clone: venv, install, codegen, build, main job
#   make test        the test suite (does the set-up it needs)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
GEN    := generated
LIB    := $(GEN)/libhssv.so
BLIB   := $(GEN)/libhssv_batch.so
MLIB   := $(GEN)/libhssv_mpc.so
FLIB   := $(GEN)/libhssv_mpc_flight.so
OUT    ?= results

CC      ?= gcc
# Strict warnings; -fno-semantic-interposition lets gcc inline CasADi's small helpers in a
# -fPIC library; -ffp-contract=off keeps compiled == symbolic exact (no fused multiply-add).
CFLAGS_COMMON := -O3 -march=native -fPIC -fno-semantic-interposition -ffp-contract=off \
                 -Wall -Wextra -Werror -Wno-unused-parameter
CFLAGS_GEN    := $(CFLAGS_COMMON) -ffinite-math-only
CFLAGS_DRIVER := $(CFLAGS_COMMON)

MODEL_SRC := $(shell find hssv_casadi -name '*.py' 2>/dev/null) codegen/generate.py
# The batch engines: hand-written C in codegen/, the vector step translated at codegen time.
BATCH_SRC := codegen/batch_driver.c codegen/batch_block.c codegen/batch_simd.h \
             codegen/batch_common.h codegen/simd_translate.py codegen/scalar_loop.h \
             codegen/hssv_sampled.h
CFLAGS_BATCH := $(CFLAGS_DRIVER) -I$(GEN) -Icodegen

.PHONY: all setup codegen build test test-fast reproduce figures bench fuzz docs clean distclean

all: build

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

setup: $(VENV)/.installed

# The manifest records the hashes of every input of the libraries and these flags; after
# linking, codegen/record_build.py writes <lib>.build.json (the library's own SHA-256), which
# the loader checks before it opens the library.
CFLAGS_RECORD = "gen=$(CFLAGS_GEN)" "driver=$(CFLAGS_DRIVER)" "batch=$(CFLAGS_BATCH)" \
                "flight=$(CFLAGS_FLIGHT)"

$(GEN)/manifest.json: $(MODEL_SRC) codegen/sim_driver.c codegen/scalar_loop.h \
                      codegen/hssv_sampled.h $(BATCH_SRC) \
                      codegen/record_build.py Makefile $(VENV)/.installed
	$(PY) codegen/generate.py --out $(GEN) --cflags "gen=$(CFLAGS_GEN)" \
	    --cflags "driver=$(CFLAGS_DRIVER)" --cflags "batch=$(CFLAGS_BATCH)" \
	    --cflags "flight=$(CFLAGS_FLIGHT)"

codegen: $(GEN)/manifest.json $(GEN)/mpc_flight_manifest.json

$(GEN)/hssv_gen.o: $(GEN)/manifest.json
	$(CC) $(CFLAGS_GEN) -c $(GEN)/hssv_gen.c -o $@

$(GEN)/sim_driver.o: codegen/sim_driver.c codegen/scalar_loop.h codegen/hssv_sampled.h \
                     $(GEN)/manifest.json
	$(CC) $(CFLAGS_DRIVER) -I$(GEN) -c codegen/sim_driver.c -o $@

$(LIB): $(GEN)/hssv_gen.o $(GEN)/sim_driver.o
	$(CC) -shared -o $@.tmp $^ -lm
	$(PY) codegen/record_build.py $@.tmp $(notdir $@) build_id $(CFLAGS_RECORD)
	mv $@.tmp $@

$(GEN)/batch_driver.o: $(BATCH_SRC) $(GEN)/manifest.json
	$(CC) $(CFLAGS_BATCH) -c codegen/batch_driver.c -o $@

# One object a vector width; batch_driver.c picks the widest the CPU runs.
$(GEN)/batch_block_w8.o: $(BATCH_SRC) $(GEN)/manifest.json
	$(CC) $(CFLAGS_BATCH) -mavx512f -mavx512dq -DHSSV_W=8 -c codegen/batch_block.c -o $@

$(GEN)/batch_block_w4.o: $(BATCH_SRC) $(GEN)/manifest.json
	$(CC) $(CFLAGS_BATCH) -mavx2 -DHSSV_W=4 -c codegen/batch_block.c -o $@

$(BLIB): $(GEN)/hssv_gen.o $(GEN)/batch_driver.o $(GEN)/batch_block_w8.o $(GEN)/batch_block_w4.o
	$(CC) -shared -o $@.tmp $^ -lm -lpthread
	$(PY) codegen/record_build.py $@.tmp $(notdir $@) batch_build_id $(CFLAGS_RECORD)
	mv $@.tmp $@

# The MPC's functions (hssv_casadi/mpc/compiled.py), written by the same codegen step.
$(GEN)/hssv_mpc_gen.o: $(GEN)/manifest.json
	$(CC) $(CFLAGS_GEN) -c $(GEN)/hssv_mpc_gen.c -o $@

$(GEN)/hssv_mpc_id.o: $(GEN)/manifest.json
	$(CC) $(CFLAGS_DRIVER) -c $(GEN)/hssv_mpc_id.c -o $@

$(MLIB): $(GEN)/hssv_mpc_gen.o $(GEN)/hssv_mpc_id.o
	$(CC) -shared -o $@.tmp $^ -lm
	$(PY) codegen/record_build.py $@.tmp $(notdir $@) mpc_manifest.json:build_id $(CFLAGS_RECORD)
	mv $@.tmp $@

# The MPC as flight code (hssv_casadi/flight/mpc_export.py, docs/mpc.md "The MPC in C"): the
# exported folder of the default MPC in generated/flight_mpc/ (C99, pedantic: the flight
# code's own flags; no -ffinite-math-only, its checks test for NaN), and its C closed loop
# against the generated plant, many runs a call on threads (codegen/flight/mpc_closed_loop.c).
FLIGHT_SRC := codegen/flight/mpc_controller.c codegen/flight/mpc_controller.h \
              codegen/flight/mpc_closed_loop.c
CFLAGS_FLIGHT := -std=c99 -O3 -march=native -fPIC -fno-semantic-interposition -ffp-contract=off \
                 -Wall -Wextra -Werror -pedantic

$(GEN)/mpc_flight_manifest.json: $(MODEL_SRC) $(FLIGHT_SRC) $(VENV)/.installed
	$(PY) -m hssv_casadi.flight.mpc_export $(GEN)

$(GEN)/mpc_flight.o: $(GEN)/mpc_flight_manifest.json
	$(CC) $(CFLAGS_FLIGHT) -I$(GEN)/flight_mpc -c $(GEN)/flight_mpc/hssv_controller.c -o $@

$(GEN)/mpc_closed_loop.o: $(GEN)/mpc_flight_manifest.json $(GEN)/manifest.json \
                          codegen/scalar_loop.h
	$(CC) $(CFLAGS_DRIVER) -I$(GEN) -I$(GEN)/flight_mpc -Icodegen \
	    -c codegen/flight/mpc_closed_loop.c -o $@

$(FLIB): $(GEN)/hssv_gen.o $(GEN)/mpc_flight.o $(GEN)/mpc_closed_loop.o
	$(CC) -shared -o $@.tmp $^ -lm -lpthread
	$(PY) codegen/record_build.py $@.tmp $(notdir $@) mpc_flight_manifest.json:build_id $(CFLAGS_RECORD)
	mv $@.tmp $@

build: $(LIB) $(BLIB) $(MLIB) $(FLIB)

# Every tier (tests/unit, tests/integration, tests/system; docs/architecture.md "Tests").
# Two workers (pytest-xdist), a file's tests on one of them (--dist loadfile: they share its
# fixtures): the 2 cores of the project's machines.
test: build
	$(PY) -m pytest -q -n 2 --dist loadfile tests

# The edit-test loop: the unit tier only (under a minute on 2 cores).
test-fast: build
	$(PY) -m pytest -q -m unit tests

reproduce: build
	$(VENV)/bin/hssv reproduce --out $(OUT)

figures: reproduce

# Every benchmark runs, even after one misses a target (its exit status); the missed ones are
# named at the end and make bench fails then. tests/integration/test_benchmarks.py runs each
# script with --smoke (a tiny size, numbers unchecked) so that none can rot.
BENCHES := benchmarks/bench_step.py benchmarks/bench_batch.py benchmarks/bench_work_precision.py \
           benchmarks/bench_mpc.py benchmarks/bench_lmi.py benchmarks/bench_mpc_robust.py \
           benchmarks/bench_cli_start.py benchmarks/bench_flight.py benchmarks/bench_sensors.py \
           benchmarks/bench_falsify.py benchmarks/bench_mpc_c.py
bench: build
	@missed=""; for b in $(BENCHES); do echo "== $$b"; $(PY) $$b || missed="$$missed $$b"; done; \
	if [ -n "$$missed" ]; then echo "make bench: missed a target or failed:$$missed"; exit 1; fi

# The long fuzz run (make test runs the short property tests): hypothesis over every public
# entry point, each input counted as ran / refused / bad (benchmarks/fuzz_entry_points.py).
FUZZ_EXAMPLES ?= 300
fuzz: build
	mkdir -p $(OUT)
	$(PY) benchmarks/fuzz_entry_points.py --examples $(FUZZ_EXAMPLES) --json $(OUT)/fuzz.json

# The API reference: Sphinx + numpydoc over the public faces (docs/api/index.rst) into
# docs/_build/html; a warning fails the build. The stamp installs the pinned `docs` extra's
# packages alone (read from pyproject.toml): the package itself is already installed by setup,
# and `pip install -e '.[docs]'` would only reinstall it. The stubs autosummary writes to
# docs/api/generated/ are made afresh each build, so that a name removed from an __all__
# leaves no stale page behind.
DOCS_REQS = $(PY) -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb')); \
                      print(' '.join(p['project']['optional-dependencies']['docs']))"

$(VENV)/.docs-installed: pyproject.toml $(VENV)/.installed
	$(PY) -m pip install --quiet $$($(DOCS_REQS))
	touch $@

docs: $(VENV)/.docs-installed
	rm -rf docs/api/generated
	$(PY) -m sphinx -b html -W --keep-going -q docs/api docs/_build/html
	@echo "API reference: docs/_build/html/index.html"

clean:
	rm -f $(GEN)/*.o $(GEN)/*.tmp $(LIB) $(BLIB) $(MLIB) $(LIB).build.json $(BLIB).build.json \
	      $(MLIB).build.json

distclean: clean
	rm -f $(GEN)/hssv_gen.c $(GEN)/hssv_gen.h $(GEN)/hssv_config.h $(GEN)/manifest.json \
	      $(GEN)/hssv_step_simd.h $(GEN)/hssv_batch_config.h $(GEN)/hssv_mpc_gen.c \
	      $(GEN)/hssv_mpc_gen.h $(GEN)/hssv_mpc_id.c $(GEN)/mpc_manifest.json
	rm -rf $(VENV)
