# forestnav: `make demo` runs the square mission in the simulator; `make test` runs every check.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test lint typecheck unit ros clean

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

# Both cores, a test file per worker; then, alone, the tests that run processes against each other in real time.
unit: $(VENV)/.installed-test
	$(BIN)/python -m pytest -n 2 --dist loadfile -m "not realtime"
	$(BIN)/python -m pytest -m realtime

# ROS 1 is built for Debian's /usr/bin/python3: its tests run in a venv made from it that sees the
# system's rospy and message packages (--system-site-packages), with forestnav installed on top.
ROS_PYTHON ?= /usr/bin/python3
ROS_VENV ?= .venv-ros

$(ROS_VENV)/.installed: pyproject.toml
	$(ROS_PYTHON) -m venv --system-site-packages $(ROS_VENV)
	$(ROS_VENV)/bin/python -m pip install --quiet -e '.[test]'
	touch $@

ros:
	@if $(ROS_PYTHON) -c "import rospy" 2>/dev/null && command -v roscore >/dev/null; then \
		$(MAKE) --no-print-directory $(ROS_VENV)/.installed && $(ROS_VENV)/bin/python -m pytest tests/ros; \
	else echo "ros: skipped: no ROS 1 for $(ROS_PYTHON) (bash scripts/ci-setup.sh installs it)"; \
		[ -z "$$CI" ] || { echo "ros: CI must run the ROS tests"; exit 1; }; fi

test: lint typecheck unit ros

clean:
	rm -rf $(VENV) $(ROS_VENV) out .pytest_cache .mypy_cache .ruff_cache
