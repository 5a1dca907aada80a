# GIANT navigation stack. Two commands for a newcomer: `make demo` and `make test`.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.giant-setup-stamp
PKGS := giant_common giant_sim giant_planner giant_tracker giant_local_nav giant_experiments giant_bringup
# Everything started from this Makefile keeps DDS traffic on the loopback interface.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: setup build test demo bench lint clean

# The ROS 2 wheels keep their packages' ament index in the venv (.venv/share/ament_index):
# giant_common's colcon hook (listed in colcon.meta) appends the venv to AMENT_PREFIX_PATH
# when install/setup.bash is sourced, so that `ros2 interface show std_srvs/srv/Trigger` and
# `ros2 pkg prefix std_srvs` find them. Its one line names this venv: `make build` writes it.
WHEELS_HOOK := install/giant_common/share/giant_common/hook/ros_wheels.dsv

setup: $(STAMP) $(WHEELS_HOOK)

$(WHEELS_HOOK): Makefile colcon.meta | $(STAMP)
	$(MAKE) --no-print-directory build

$(STAMP): requirements.txt requirements-dev.txt $(wildcard src/*/setup.py src/*/package.xml)
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements.txt
	# pyrvo (RVO2 binding, NH-ORCA) declares a simulator package it never imports: skip its deps.
	$(PY) -m pip install --quiet --no-deps pyrvo==0.4.3
	$(PY) -m pip install --quiet -r requirements-dev.txt
	$(MAKE) --no-print-directory build
	$(PY) -m pip install --quiet --no-deps --no-build-isolation $(addprefix -e src/,$(PKGS))
	@touch $(STAMP)

build:
	$(VENV)/bin/colcon --log-base log build --base-paths src --build-base build --install-base install $(COLCON_ARGS) >/dev/null 2>&1 \
	  || (cat log/latest_build/*/stderr.log; exit 1)
	@mkdir -p $(dir $(WHEELS_HOOK)) && printf 'append-non-duplicate;AMENT_PREFIX_PATH;%s\n' "$(abspath $(VENV))" > $(WHEELS_HOOK)
	@echo "colcon build: ok ($(PKGS))"

test: setup
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/python -m pytest -q tests

# The whole stack over DDS: circle, 10 robots, lockstep, the shipped GIANT model (config/bringup.yaml).
demo: setup
	$(VENV)/bin/giant_bringup --scenario circle_eval --agents 10 --clock lockstep --episodes 1 \
	  --max-time 60 --model "" --output results/demo --name demo

# Every default section; the stamped JSON (CPU, date, commit) is also written to BENCH_JSON.
BENCH_JSON ?= results/bench/bench.json
bench: setup
	$(VENV)/bin/giant_bench --json $(BENCH_JSON)

lint: setup
	$(VENV)/bin/ruff check src tests

clean:
	rm -rf build install log $(VENV) results/demo
