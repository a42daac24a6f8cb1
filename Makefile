# csgsynth: `make run` sets up and describes a bundled example; `make test` sets up and tests.
#
# Everything runs in a virtual environment in .venv, made with $(PYTHON) (3.11). The
# stamp file .venv/.installed records a finished install: it is redone when
# pyproject.toml changes, and a half-finished install never leaves a stamp behind.

PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA ?= ../shared/benchmarks/inversecsg
JOBS ?= 2
EXAMPLE ?= examples/flange.scad
PIP := $(PY) -m pip --disable-pip-version-check --quiet

.PHONY: install run test long bench fuzz clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "make: $(PYTHON) not found; csgsynth needs Python 3.11 (make PYTHON=/path/to/python3.11)" >&2; exit 1; }
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { echo "make: $(PYTHON) is not Python 3.11" >&2; exit 1; }
	rm -f $(STAMP)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	$(PIP) install -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

# The whole pipeline on a bundled example: describe the SCAD model, synthesize a CSG tree
# from its mesh (detection, CITs, SAT synthesis, simplification), describe the result.
run: $(STAMP)
	@mkdir -p build
	$(PY) -m csgsynth.cli info $(EXAMPLE)
	$(PY) -m csgsynth.cli synthesize $(EXAMPLE) -o build/$(basename $(notdir $(EXAMPLE))).synth.scad --force --timeout 120
	$(PY) -m csgsynth.cli info build/$(basename $(notdir $(EXAMPLE))).synth.scad

# Every test but those marked long, on $(JOBS) pytest-xdist workers (PYTEST_ARGS to
# choose, e.g. a file, or -m '' for every test). pytest exits non-zero on a failure and
# with code 5 when it ran no test, so either fails the target.
PYTEST_ARGS ?=
test: $(STAMP)
	$(PY) -m pytest -n $(JOBS) -q -m "not long" $(PYTEST_ARGS)

# The tests marked long: the rest of the sets `make test` samples (the OpenSCAD oracle's
# 14 slowest benchmark renders, two point-cloud scans of benchmark meshes).
long: $(STAMP)
	$(PY) -m pytest -n $(JOBS) -q -m long $(PYTEST_ARGS)

bench: $(STAMP)
	$(MAKE) long
	$(PY) benchmarks/io_eval.py --data $(DATA)
	$(PY) benchmarks/frontend.py --data $(DATA) --noise-models
	$(PY) benchmarks/frontend.py --data $(DATA) --models --noise-models 011 096 145 160 \
		--levels 0.0025 0.005 0.01 0.02 --out benchmarks/results/frontend_noise.json
	$(PIP) install -e '.[scan]'
	$(PY) benchmarks/scan.py --data $(DATA) --models 011 096 145 bracket --points 20000 --seeds 0 1 --synthesize 60
	$(PY) benchmarks/scan.py --data $(DATA) --models bracket --points 100000 --seeds 0 --synthesize 120 \
		--out benchmarks/results/scan.100k.json
	$(PY) -m csgsynth.cli bench inversecsg --data $(DATA) --jobs $(JOBS) --timeout 150 --task-time-limit 290
	mkdir -p benchmarks/results/slot
	$(PY) -m csgsynth.cli bench inversecsg --data $(DATA) --jobs $(JOBS) --timeout 150 --task-time-limit 290 \
		--slot-planes --results benchmarks/results/slot/inversecsg.jsonl
	mkdir -p benchmarks/results/restarts
	$(PY) -m csgsynth.cli bench inversecsg --data $(DATA) --jobs $(JOBS) --timeout 150 --task-time-limit 290 \
		--restarts 3 --restart-max-segments 15 --results benchmarks/results/restarts/inversecsg.jsonl
	$(PY) benchmarks/their_surfaces.py --data $(DATA)
	$(PY) benchmarks/error_map.py --data $(DATA) --models 067 155 129 130
	$(PY) benchmarks/lower_bound.py --data $(DATA) --time 600
	for part in inflated shipped qubo qubo-random report; do $(PY) benchmarks/minimizers.py $$part --data $(DATA) || exit 1; done
	$(PY) benchmarks/bsh.py --data $(DATA)
	$(PY) benchmarks/bsh.py --trees benchmarks/results/trees --out benchmarks/results/bsh.ours.json
	$(PY) benchmarks/robustness.py --data $(DATA) --timeout 60
	$(PY) -m csgsynth.cli report benchmarks/results -o benchmarks/results/report --data $(DATA) --force

fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q -m fuzz

clean:
	rm -rf $(VENV) build .pytest_cache .hypothesis
	find csgsynth tests benchmarks -name __pycache__ -type d -prune -exec rm -rf {} +
