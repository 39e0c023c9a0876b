# The make script of uuv-cosim. Every target works from a clean clone on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := fmus/build
FMU_SOURCES := $(wildcard fmus/*.py) $(wildcard components/*.py) fmus/requirements.txt

.PHONY: setup fmus test test-fast lint bench demo compare clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

# Virtual environment in .venv with the project installed editable, tests and tools included.
setup: $(PY)
	$(PY) -m pip install -e '.[test]'

$(BUILD)/.stamp: $(FMU_SOURCES)
	$(PY) -m fmus.build --out $(BUILD)
	touch $@

# Build every FMU into fmus/build/ with pythonfmu (each bundles the components code it needs).
fmus: $(BUILD)/.stamp

test:
	$(PY) -m pytest -q

lint:
	$(VENV)/bin/ruff check .

bench: fmus
	$(PY) bench/run_all.py

clean:
	rm -rf $(BUILD) results bench/out .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -not -path './$(VENV)/*' -exec rm -rf {} +
