# tireforce — two commands are the whole setup: `make demo` and `make test`.
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export OPENBLAS_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg

.PHONY: demo test lint format bench faults coverage clean reproduce docs-tables

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (Python >= 3.11) on PATH"; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/tireforce demo

test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadgroup

coverage: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadgroup --cov=tireforce --cov-report=term

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check src tests benchmarks

format: $(STAMP)
	$(VENV)/bin/ruff format src tests benchmarks
	$(VENV)/bin/ruff check --fix src tests benchmarks

# the cross-plant evaluation behind every published number (and issue 12's quantisation and
# own-plant measurements): results/*.json, then the tables
# of README.md and docs/ regenerated from it (the wall time it took is in the results file)
reproduce: $(STAMP)
	$(PY) -m tireforce.report.crossplant --out results/cross-plant.json
	$(PY) -m tireforce.report.quantisation --out results/quantisation.json
	$(PY) -m tireforce.report.own_plant --out results/own-plant.json
	$(PY) -m tireforce.report.results_tables

docs-tables: $(STAMP)
	$(PY) -m tireforce.report.results_tables

# the speed benchmarks into results/bench.json (one module: python -m benchmarks.run MODULE),
# then the speed tables of docs/ regenerated from it
bench: $(STAMP)
	$(PY) -m benchmarks.run
	$(PY) -m tireforce.report.results_tables

faults: $(STAMP)
	$(PY) -m benchmarks.fault_matrix --out results/faults.json

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build src/*.egg-info
