# `make run` and `make test` build or refresh .venv from pyproject.toml, then run.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test bench reproduce clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,crosscheck,ros,joblib,slurm]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/stbphd run $(ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

reproduce: $(STAMP)
	$(BIN)/stbphd reproduce $(ARGS)

bench: $(STAMP)
	$(BIN)/python scripts/bench_filter.py
	$(BIN)/python scripts/bench_filters.py

clean:
	rm -rf $(VENV) build *.egg-info
