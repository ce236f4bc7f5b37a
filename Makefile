# Two commands do all set-up on a fresh machine with Python 3.11 and pip:
#   make demo   – the main job (the paper's fig. 5 avoidance encounter)
#   make test   – lint + the whole test suite
#   make test-min – the ROS-free core tests with the oldest supported versions
#                   (requirements-min.txt: Ubuntu 24.04's apt versions), in .venv-min
# Both create .venv from the pinned requirements if it is missing or out of date.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REQS := requirements.txt requirements-ros.txt requirements-dev.txt setup.py
OUT ?= runs/demo

MIN_VENV := .venv-min
MIN_STAMP := $(MIN_VENV)/.installed
# The tests that need neither rclpy nor messages nor colcon: the ROS-free core.
CORE_TESTS = $(shell grep -L -E "rclpy|spherical_vpc_ros[.]nodes|_msgs|colcon" test/test_*.py)

.PHONY: venv demo demo-sim test test-min lint bench report clean

venv: $(STAMP)

$(STAMP): $(REQS)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip==24.3.1
	$(PY) -m pip install --quiet -r requirements.txt -r requirements-ros.txt -r requirements-dev.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m spherical_vpc_ros.core.vpc.build
	$(PY) -c "import spherical_vpc_ros.sim.plant as p, spherical_vpc_ros.core.ekf_kernels as k; k.load_compiled(); import spherical_vpc_ros.core.detection.kernels as d; d.load_compiled(); p.QuadrotorPlant(p.PlantParameters(), p.PlantState())"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m spherical_vpc_ros.nodes.launcher --scenario fig5 --out $(OUT)

demo-sim: $(STAMP)
	$(PY) -m spherical_vpc_ros.sim.cli demo --out runs/demo_sim

lint: $(STAMP)
	$(VENV)/bin/ruff check spherical_vpc_ros test benchmarks
	$(VENV)/bin/ruff format --check spherical_vpc_ros test benchmarks
	$(VENV)/bin/mypy spherical_vpc_ros

test: lint
	$(VENV)/bin/pytest -q

$(MIN_STAMP): requirements-min.txt requirements-dev.txt
	test -x $(MIN_VENV)/bin/python || $(PYTHON) -m venv $(MIN_VENV)
	$(MIN_VENV)/bin/python -m pip install --quiet --upgrade pip==24.3.1
	$(MIN_VENV)/bin/python -m pip install --quiet -r requirements-min.txt -r requirements-dev.txt
	touch $(MIN_STAMP)

test-min: $(MIN_STAMP)
	PYTHONPATH=$(CURDIR) $(MIN_VENV)/bin/python -m pytest -q -p no:cacheprovider $(CORE_TESTS)

bench: $(STAMP)
	$(PY) benchmarks/vpc_solver.py

report: $(STAMP)
	$(PY) -m spherical_vpc_ros.sim.cli report --out runs/report

clean:
	rm -rf $(VENV) $(MIN_VENV) build install log runs .pytest_cache
