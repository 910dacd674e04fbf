# cpbo-lite: two commands do everything (see README.md).
#   make reproduce   build the environment and the FMU, run the notebook pipeline, write figures/
#                    and the site build/site/
#   make test        build the environment and the FMU, run ruff and pytest (what CI runs)
#   make study       the artifact's own study beyond the paper (notebook 06; not in reproduce)
SHELL := /bin/bash
PY ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell sha256sum environment.lock pyproject.toml | sha256sum | cut -c1-12)
export CPBO_WEATHER_FILE ?= $(if $(wildcard ../shared/weather/DNK_Copenhagen.061800_IWEC.mos),$(abspath ../shared/weather/DNK_Copenhagen.061800_IWEC.mos),)
export CPBO_OCCUPANCY_FILE ?= $(if $(wildcard ../shared/reference/boptest_occupancy_internalgains.csv),$(abspath ../shared/reference/boptest_occupancy_internalgains.csv),)

# Small dense linear algebra is much faster single-threaded on 2 cores (see benchmarks/).
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

.PHONY: venv fmu test reproduce quick study study-quick site lab bench lock clean

# Our emulator is built only when it is the FMU the run uses: an FMU named by CPBO_FMU (e.g.
# BOPTEST's wrapped.fmu) is only ever read, and the pipeline checks it before it runs.
EMULATOR := $(if $(CPBO_FMU),,fmu)

$(STAMP): environment.lock pyproject.toml
	@$(PY) -c 'import sys; assert sys.version_info[:2] == (3, 11), f"cpbo-lite needs Python 3.11, found {sys.version.split()[0]}: set PY=/path/to/python3.11"'
	rm -rf $(VENV)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r environment.lock
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	@# pythermalcomfort compiles its PMV with numba at the first call (about 30 s, cached in
	@# the venv afterwards): pay it here once, not in the first run's sweep workers.
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -c 'from cpbo_lite.occupants import ppd_percent; ppd_percent(21.0)'
	touch $@

venv: $(STAMP)

fmu: venv
	$(BIN)/python -m cpbo_lite.emulator.build

test: venv fmu
	$(BIN)/ruff check .
	$(BIN)/pytest -n 2 --dist loadgroup

reproduce: venv $(EMULATOR)
	$(BIN)/python -m cpbo_lite.pipeline

quick: venv $(EMULATOR)
	$(BIN)/python -m cpbo_lite.pipeline --quick

# The study beyond the paper (clairvoyant tuner, 32 seeds, noisy occupants, tuner settings):
# notebook 06 on the full run's ARX model and cached runs; study-quick is its CI-sized run.
study: venv $(EMULATOR)
	$(BIN)/python -m cpbo_lite.pipeline --study

study-quick: venv $(EMULATOR)
	$(BIN)/python -m cpbo_lite.pipeline --study --quick

# The executed notebooks of the last run as HTML: build/site/ (full) or build/site-quick/.
site: venv
	$(BIN)/python -m cpbo_lite.site

lab: venv $(EMULATOR)
	$(BIN)/jupyter lab notebooks/

bench: venv fmu
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

# Regenerate environment.lock (needs uv: `pip install uv`).
lock:
	uv pip compile pyproject.toml --extra dev --generate-hashes --python-version 3.11 \
	  --python-platform x86_64-manylinux_2_28 -o environment.lock

clean:
	rm -rf $(VENV) build data/fmu figures/quick
