# forestnav: `make demo` runs the square mission in the simulator; `make test` runs every check.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test lint typecheck unit clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m compileall -q src
	touch $@ $(VENV)/.installed

# Bytecode is compiled as a regular install would: with PYTHONDONTWRITEBYTECODE (set on some
# machines) every start would otherwise compile the sources again (~60 ms of a 0.6 s run).
demo: $(VENV)/.installed
	$(BIN)/python -m compileall -q src
	$(BIN)/forestnav run scenarios/square.yaml --out out/square

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests $(wildcard benchmarks scripts)

typecheck: $(VENV)/.installed-test
	$(BIN)/mypy src

unit: $(VENV)/.installed-test
	$(BIN)/python -m pytest

test: lint typecheck unit

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
