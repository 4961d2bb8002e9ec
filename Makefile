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

run: $(VENV)/.installed
	$(BIN)/cosim run diagrams/path_following.py --out $(RESULTS)

test: $(VENV)/.installed
	$(BIN)/python -m pytest -q

bench: $(VENV)/.installed
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

fmus: $(VENV)/.installed
	$(BIN)/cosim export-fmu components.snake_model:SnakeModel --out fmus/build/SnakeModel.fmu
	$(BIN)/cosim export-fmu components.snake_model:SnakeModel --set variant=heavy --out fmus/build/SnakeModelHeavy.fmu

clean:
	rm -rf $(VENV) results fmus/build
