# The make script of uuv-cosim. Every target works from a clean clone on a fresh machine:
# `make demo` sets everything up (virtual environment, FMUs) and runs scenario S1; `make test` runs the tests.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := fmus/build
INSTALLED := $(VENV)/.installed
FMU_SOURCES := $(wildcard fmus/*.py) $(wildcard components/*.py) $(wildcard components/native/*.py) fmus/requirements.txt \
  $(wildcard fmus/native_plant/*.py fmus/native_plant/*.[ch])
KERNEL := components/native/libuuvplant.so
CLI := $(VENV)/bin/uuv-cosim

.PHONY: setup system-packages fmus test lint bench demo compare study sweep tuning clean

# Debian packages listed in tools/system-packages.txt (gcc, libtbb12, libatomic1, chromium, ...): installed with
# apt-get when missing (as root, or through sudo -n); otherwise stops at once with the one command to run.
system-packages:
	$(PYTHON) tools/system_packages.py --install

$(INSTALLED): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[test]'
	touch $@

# System packages, then the virtual environment in .venv with the project installed editable, tests and tools included.
setup: system-packages $(INSTALLED) $(KERNEL)

# The compiled plant kernel (PlantSimulator runs its Python path without it).
$(KERNEL): $(INSTALLED) components/native/uuv_plant.c components/native/uuv_plant.h
	$(PY) -m components.native.build

$(BUILD)/.stamp: $(INSTALLED) $(KERNEL) $(FMU_SOURCES)
	$(PY) -m fmus.build --out $(BUILD) --fmi-version all
	$(PY) -m fmus.native_plant.build --out $(BUILD)
	touch $@

# Build every FMU into fmus/build/ with pythonfmu (each bundles the components code it needs), their FMI 3.0
# versions into fmus/build/fmi3/ with pythonfmu3 (docs/fmi3.md), and the C plant FMUs UUVPlantC (FMI 2.0) and
# UUVPlantC3 (FMI 3.0) with gcc.
fmus: setup $(BUILD)/.stamp

# The main job: S1 (ESO + MPC) through the five FMUs; CSV, manifest, metrics and figures in results/s1/.
demo: fmus
	$(CLI) run scenarios/s1_setpoint.toml --out results/s1 --overwrite

# Every variant of S1, S2, S3 and S1, S2 with the realistic sensors, with a Markdown report per scenario in results/compare/.
compare: fmus
	for s in s1_setpoint s2_helix s3_setpoint_current s3_helix_current s1_setpoint_sensors s2_helix_sensors; do \
	  $(CLI) compare scenarios/$$s.toml --out results/compare/$$s || exit 1; done

# S1 at communication steps of 1, 5, 10, 20 and 50 ms (a sweep on a local Dask cluster).
study: fmus
	$(CLI) sweep scenarios/sweeps/step_study.toml --out results/sweeps/step_study

# Model-mismatch Monte-Carlo: ESO + MPC against the baseline with random plant parameters.
sweep: fmus
	$(CLI) sweep scenarios/sweeps/model_mismatch.toml --out results/sweeps/model_mismatch

# Observer tuning with the realistic sensors: tracking error against rotor-command noise, Pareto figure
# docs/figures/tuning_pareto.png and the designs in results/tuning/ (docs/sensors.md).
tuning: fmus
	$(PY) bench/tuning_study.py --out results/tuning

test: setup
	$(PY) -m pytest -q

# ruff, the import-linter layer contracts (pyproject.toml [tool.importlinter]) and mypy on components/ and orchestration/.
lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

bench: fmus
	$(PY) bench/run_all.py

clean:
	rm -rf $(BUILD) results bench/out .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -not -path './$(VENV)/*' -exec rm -rf {} +
