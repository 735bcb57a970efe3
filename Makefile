# Two entry points for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= results/demo

.PHONY: demo test test-fast test-slow bench clean reliability

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test,ensemble]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/vtcd demo --out $(OUT) --overwrite

# The whole suite but the slow checks: unit, CLI and integration tests (what CI runs).
test: $(STAMP)
	$(BIN)/python -m pytest -q -m 'not slow'

# The quick default suite (`pytest` alone): no whole runs, worker pools or studies.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow -p no:cacheprovider

bench: $(STAMP)
	$(BIN)/python benchmarks/track_assembly.py

clean:
	rm -rf $(VENV) results .pytest_cache

bench-all: $(STAMP)
	$(BIN)/python benchmarks/track_assembly.py
	$(BIN)/python benchmarks/simulation_speed.py
	$(BIN)/python benchmarks/window_convergence.py

reliability: $(STAMP)
	$(BIN)/python benchmarks/reliability.py
