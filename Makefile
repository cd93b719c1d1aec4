# `make run` and `make test` build or refresh .venv from pyproject.toml, then run.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-slow test-arith lint bench reproduce docs-tables cholmod clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,crosscheck,ros,rerun,joblib,slurm,fem]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/stbphd run $(ARGS)

# The suite without the long end-to-end runs (marker `slow`: reproduce, launchers, kills,
# the installed wheel), which `make test-slow` runs and CI runs after it; on TEST_JOBS
# worker processes (pytest-xdist; its tests are independent: warm, 4.1 min on 2 here against
# 9.2 on 1). `make test TEST_JOBS=1` runs it in this process.
TEST_JOBS ?= 2
test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" $(if $(filter-out 1,$(TEST_JOBS)),-n $(TEST_JOBS)) $(PYTEST_ARGS)

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow $(PYTEST_ARGS)

# The numerical tests once more as another CPU computes (issue 23): numba's generic target,
# OpenBLAS's Sandybridge kernels and a fresh numba cache, so that a result which depends on
# this machine's last bits fails here, not on a user's machine (tests/test_golden.py: exact
# where the arithmetic identity matches, within a derived rounding bound elsewhere).
NUMERICAL := tests/test_golden.py tests/test_controller.py $(wildcard tests/test_pipeline.py)
test-arith: $(STAMP)
	tmp=$$(mktemp -d) && XDG_CACHE_HOME=$$tmp NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Sandybridge \
	  $(BIN)/python -m pytest -q -p no:cacheprovider $(NUMERICAL); rc=$$?; rm -rf $$tmp; exit $$rc

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

reproduce: $(STAMP)
	$(BIN)/stbphd reproduce $(ARGS)

docs-tables: $(STAMP)
	$(BIN)/python scripts/docs_tables.py $(ARGS)

bench: $(STAMP)
	$(BIN)/python scripts/bench_kernels.py
	$(BIN)/python scripts/bench_filters.py
	$(BIN)/python scripts/bench_pipeline.py
	$(BIN)/python scripts/bench_identify.py

# Optional: CHOLMOD (scikit-sparse) for the 31^3 deformable body. Needs root for Debian's
# SuiteSparse headers and the pthread OpenBLAS (without it CHOLMOD factors ~10x slower);
# scikit-sparse 0.4.16 builds against Debian's SuiteSparse, 0.5.0 does not.
cholmod: $(STAMP)
	apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libsuitesparse-dev libopenblas0-pthread
	$(BIN)/python -m pip install --quiet 'scikit-sparse==0.4.16'

clean:
	rm -rf $(VENV) build *.egg-info
