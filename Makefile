# Set-up and main jobs. Every target builds its own virtual environment, so
# `make demo` and `make test` work on a fresh machine with only Python and pip.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= results

.PHONY: demo test test-fast lint lint-newest bench clean

# `make` alone runs the fast tests.
.DEFAULT_GOAL := test-fast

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

# The package with its test extras, installed non-editable (so packaging mistakes fail),
# again only when a packaged file changed since the last install.
INSTALLED := $(VENV)/.installed
PACKAGED := pyproject.toml $(shell find rrr_pin models -name '*.py' -o -name '*.urdf' -o -name py.typed)
PYTEST := cd tests && ../$(BIN)/python -m pytest -c ../pyproject.toml --rootdir=..
# Parallel workers (pytest-xdist): one per core, handing out tests by work stealing (a
# worker that runs out takes half of the other's queue), so the long tests do not pile up
# on one worker: 4 min 58 s, where by whole modules (loadscope) it took 8 min 4 s with one
# other job running, on the 2-core machine. A module's fixtures are built at most once per
# worker.
# JOBS=0 runs in-process.
JOBS ?= auto
XDIST := -n $(JOBS) --dist worksteal

# (the stamp takes the time the install started, so an edit made meanwhile reinstalls)
$(INSTALLED): $(BIN)/python $(PACKAGED)
	touch $@.new
	$(BIN)/python -m pip install --quiet ".[test]"
	mv $@.new $@

# Every test (what .ci/run runs).
test: $(INSTALLED)
	$(PYTEST) $(XDIST) $(PYTEST_ARGS) .

# The developer's default: every test not marked `slow` (about a minute at most on a
# 2-core machine).
test-fast: $(INSTALLED)
	$(PYTEST) $(XDIST) -m "not slow" $(PYTEST_ARGS) .

# The pinned ruff and mypy (the `lint` extra) with the package's dependencies, whose
# types mypy reads; again only when pyproject.toml changed since.
LINT_INSTALLED := $(VENV)/.lint-installed
$(LINT_INSTALLED): $(BIN)/python pyproject.toml
	touch $@.new
	$(BIN)/python -m pip install --quiet ".[lint]"
	mv $@.new $@

# Lint, format check and types (what .ci/run runs before the tests); all three run, and
# the target fails if any of them reports anything.
lint: $(LINT_INSTALLED)
	status=0; \
	$(BIN)/ruff check . || status=1; \
	$(BIN)/ruff format --check . || status=1; \
	$(BIN)/mypy || status=1; \
	exit $$status

# The newest ruff and mypy from the registry, in a venv of their own (.venv-lint-newest),
# on the same configuration: what moving the `lint` pins would take.
LINT_NEWEST := .venv-lint-newest
lint-newest:
	$(PYTHON) -m venv $(LINT_NEWEST)
	$(LINT_NEWEST)/bin/python -m pip install --quiet --upgrade pip ruff mypy .
	$(LINT_NEWEST)/bin/ruff --version; $(LINT_NEWEST)/bin/mypy --version
	status=0; \
	$(LINT_NEWEST)/bin/ruff check . || status=1; \
	$(LINT_NEWEST)/bin/ruff format --check . || status=1; \
	$(LINT_NEWEST)/bin/mypy || status=1; \
	exit $$status

bench: $(BIN)/python
	$(BIN)/python -m pip install --quiet .
	$(BIN)/python scripts/bench_dynamics.py
	$(BIN)/python scripts/bench_run.py
	$(BIN)/python scripts/bench_global.py

clean:
	rm -rf $(VENV) $(LINT_NEWEST) build *.egg-info
