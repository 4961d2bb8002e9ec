# Two commands do everything on a fresh machine with Python 3.11+:
#   make run   -- create .venv, install the project, run the main scenario (results in results/)
#   make test  -- create .venv, install the test extras, run the tests
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RESULTS ?= results/default

.PHONY: run test bench fmus clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test,fmu]"
	touch $@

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

bench: $(VENV)/.kernels
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

fmus: $(VENV)/.kernels
	$(BIN)/cosim export-fmu components.snake_model:SnakeModel --out fmus/build/SnakeModel.fmu
	$(BIN)/cosim export-fmu components.snake_model:SnakeModel --set variant=heavy --out fmus/build/SnakeModelHeavy.fmu

clean:
	rm -rf $(VENV) results fmus/build
