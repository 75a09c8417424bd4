# Set-up and main jobs. Every target builds its own virtual environment, so
# `make demo` and `make test` work on a fresh machine with only Python and pip.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= results

.PHONY: demo test bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# The main job: install the package and run the paper's experiment (lambda 0.5) into
# $(OUT)/, then the inverse dynamics of the shipped example motion.
demo: $(BIN)/python
	$(BIN)/python -m pip install --quiet .
	$(BIN)/rrr-pin run --out $(OUT)
	$(BIN)/rrr-pin torques examples/motion.csv -o $(OUT)/torques.csv
	$(BIN)/rrr-pin run --method global --objective peak --out $(OUT)/global_peak

# Install (non-editable, so packaging mistakes fail) with the test extras and run the tests.
test: $(BIN)/python
	$(BIN)/python -m pip install --quiet ".[test]"
	cd tests && ../$(BIN)/python -m pytest -c ../pyproject.toml --rootdir=.. $(PYTEST_ARGS) .

bench: $(BIN)/python
	$(BIN)/python -m pip install --quiet .
	$(BIN)/python scripts/bench_dynamics.py
	$(BIN)/python scripts/bench_run.py
	$(BIN)/python scripts/bench_global.py

clean:
	rm -rf $(VENV) build *.egg-info
