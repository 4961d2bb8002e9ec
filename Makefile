# Two commands do everything on a fresh machine with Python 3.11+:
#   make run   -- create .venv, install the project, run the main scenario (results in results/)
#   make test  -- create .venv, install the test extras, run the tests
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RESULTS ?= results/default

.PHONY: run test bench fmus clean

# The venv gets the versions of the lock, constraints.txt (its head says what it is): pip first, then the
# project with its test and fmu extras. A changed lock reinstalls: pip moves each package to its pin. A
# package the lock does not pin (a dependency added to pyproject.toml without `make lock`) stops make.
LOCK := constraints.txt
FREEZE = -m pip freeze --all --exclude-editable --exclude setuptools

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: $(BIN)/python pyproject.toml $(LOCK)
	$(BIN)/python -m pip install --quiet -c $(LOCK) pip
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e ".[test,fmu]"
	@unpinned=$$($(BIN)/python $(FREEZE) | grep -vxFf $(LOCK)); if [ -n "$$unpinned" ]; then \
	  echo "make: .venv has" $$unpinned "which $(LOCK) does not pin: make lock after adding a dependency" \
	    "to pyproject.toml, make clean after installing one by hand"; \
	  exit 1; fi
	touch $@

# make lock: resolve pyproject.toml's ranges afresh in a throwaway venv and write every version it installs
# to $(LOCK), below its comment lines, sorted by name so that the diff shows what moved; then make test, and
# commit. It needs Python 3.11, requires-python's lowest (make lock PYTHON=python3.11): a newer Python picks
# releases that have dropped 3.11 (numpy 2.5 has) and leaves out what only 3.11 needs.
.PHONY: lock
lock:
	@$(PYTHON) -c 'import sys, tomllib; lowest = tomllib.load(open("pyproject.toml", "rb"))["project"]["requires-python"].removeprefix(">="); \
	  sys.exit(None if "%d.%d" % sys.version_info[:2] == lowest else f"make lock: needs Python {lowest} (make lock PYTHON=python{lowest})")'
	set -e; tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; \
	  $(PYTHON) -m venv $$tmp/venv; \
	  $$tmp/venv/bin/python -m pip install --quiet --upgrade pip; \
	  $$tmp/venv/bin/python -m pip install --quiet -e ".[test,fmu]"; \
	  { grep '^#' $(LOCK); $$tmp/venv/bin/python $(FREEZE) | LC_ALL=C sort -f -t= -k1,1; } > $$tmp/lock; \
	  cp $$tmp/lock $(LOCK)

# numba compiles each kernel at its first call (10-20 s of CPU for the plant and the controllers) and
# caches the machine code in __pycache__ beside its source: build that cache once here, so that the
# first run starts in about a second. numba checks only a kernel's own file, not the files of the
# kernels it calls, so the whole cache is rebuilt whenever a file with kernels (or a numba struct type) changes.
KERNEL_SOURCES := $(shell grep -rlE --include='*.py' '@njit|structref' components cosim)
$(VENV)/.kernels: $(VENV)/.installed $(KERNEL_SOURCES)
	find components cosim -name '*.nbi' -delete -o -name '*.nbc' -delete
	$(BIN)/python -m components.warmup
	touch $@

run: $(VENV)/.kernels
	$(BIN)/cosim run diagrams/path_following.py --out $(RESULTS)

# The tests run on pytest-xdist workers, one per core (-n auto: 2 on CI's machine, which halves the
# 15 minutes of a serial run). --dist loadgroup hands out whole units: a module, or the modules that
# share a simulated run (SHARED_RUNS in tests/conftest.py), so module fixtures and shared 200 s runs
# are computed once; conftest.py orders the units by their slow tests, most first, and
# --no-loadscope-reorder keeps that order. The kernel cache is built above, before any worker starts.
# TEST_WORKERS=0 runs them in one process.
TEST_WORKERS ?= auto
test: $(VENV)/.kernels
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder

# Rewrites tests/golden/*.npz from this checkout's results, recording the versions they were written
# with (cosim.testing.check_golden). Only deliberately: after a change meant to move results, or a
# dependency update that moved them; the commit says why.
.PHONY: golden
golden: $(VENV)/.kernels
	COSIM_UPDATE_GOLDEN=1 $(BIN)/python -m pytest -q tests/test_golden.py

# Every benchmark's figures (docs/performance.md). COSIM_BENCH_BUDGET=tiny make bench takes the same code
# paths in seconds, figures meaningless (benchmarks/budget.py); tests/test_benchmarks.py runs them so in CI.
bench: $(VENV)/.kernels
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

fmus: $(VENV)/.kernels
	$(BIN)/cosim export-fmu components.snake_model:SnakeModel --out fmus/build/SnakeModel.fmu
	$(BIN)/cosim export-fmu components.snake_model:SnakeModel --set variant=heavy --out fmus/build/SnakeModelHeavy.fmu

clean:
	rm -rf $(VENV) results fmus/build
