# Two set-up commands for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Keep any ROS 2 traffic of tests and demos on loopback, on a domain of our own.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42

.PHONY: venv test demo lint clean

venv: $(STAMP)

$(STAMP): setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU wheel of torch first: a plain `torch` requirement would pull a CUDA build.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[ros,dev]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q -x --durations=15 test

lint: $(STAMP)
	$(VENV)/bin/ruff check radar_diffusion_ros test launch
	$(VENV)/bin/ruff format --check radar_diffusion_ros test launch

demo: $(STAMP)
	$(VENV)/bin/radar-diffusion demo --out demo_output

clean:
	rm -rf demo_output build install log .pytest_cache
