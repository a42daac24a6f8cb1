# csgsynth: `make run` sets up and converts a bundled example; `make test` sets up and tests.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA ?= ../shared/benchmarks/inversecsg
JOBS ?= 2

.PHONY: install run test test-fast bench fuzz clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(PY) -m csgsynth.cli info examples/flange.scad
	$(PY) -m csgsynth.cli render examples/flange.scad -o build/flange.stl --force
	$(PY) -m csgsynth.cli info build/flange.stl

test: $(STAMP)
	$(PY) -m pytest -n $(JOBS) -q

bench: $(STAMP)
	$(PY) benchmarks/io_eval.py --data $(DATA)

fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q -m fuzz

clean:
	rm -rf $(VENV) build .pytest_cache .hypothesis
