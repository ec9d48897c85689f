# Set-up, demo, tests, benchmarks and lint of the sensorless_speed workspace.
# Every target creates the venv and builds the colcon workspace when needed,
# so `make demo` and `make test` each work alone on a fresh machine.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP_VENV := $(VENV)/.installed
STAMP_BUILD := install/.built
SOURCES := $(shell find src -type f \( -name '*.py' -o -name '*.xml' -o -name '*.cfg' \) 2>/dev/null)

# DDS on loopback only, with a domain of its own per target.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp
export MPLBACKEND := Agg

ENV := source env.sh &&
# Test processes side by side (3: four gave timing flakes on a loaded 2-core CI): most of the suite's time is real time (processes
# killed and restarted, recordings), so more workers than the 2 cores pay off;
# each test claims a DDS domain of its own (test/integration/helpers.py).
TEST_WORKERS ?= 3

.PHONY: setup build demo reproduce test bench lint clean distclean bags soak compare docs

setup: $(STAMP_BUILD)

$(STAMP_VENV): requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip==24.3.1
	$(VENV)/bin/pip install --quiet -r requirements.txt
	touch $@

$(STAMP_BUILD): $(STAMP_VENV) $(SOURCES) $(wildcard config/*.yaml) colcon.meta
	source $(VENV)/bin/activate && colcon --log-base log build --metas colcon.meta \
		--event-handlers console_cohesion- summary+
	$(ENV) python -c "from sensorless_speed import kernels; kernels.warm_up()"
	touch $@

build: $(STAMP_BUILD)

demo: $(STAMP_BUILD)
	$(ENV) ROS_DOMAIN_ID=41 sensorless_demo

reproduce: $(STAMP_BUILD)
	$(ENV) sensorless_reproduce --out docs/figures --readme docs/results.md

test: $(STAMP_BUILD)
	$(ENV) ROS_DOMAIN_ID=42 python -m pytest test -q -p no:cacheprovider \
		-n $(TEST_WORKERS) --durations=25

bench: $(STAMP_BUILD)
	$(ENV) ROS_DOMAIN_ID=43 python test/bench/run_all.py

lint: $(STAMP_VENV)
	$(VENV)/bin/ruff check src test
	$(VENV)/bin/ruff format --check src test

clean:
	rm -rf build install log

distclean: clean
	rm -rf $(VENV)

bags: $(STAMP_BUILD)
	$(ENV) python bags/make_bags.py

soak: $(STAMP_BUILD)
	$(ENV) ROS_DOMAIN_ID=49 python test/bench/soak.py

compare: $(STAMP_BUILD)
	$(ENV) speed_compare --out docs/compare --readme docs/results.md

# the cheap generated blocks of the README and docs (the others: compare, reproduce, bags)
docs: $(STAMP_BUILD)
	$(ENV) python -m sensorless_speed.methods --readme README.md >/dev/null
	$(ENV) python -m sensorless_speed.tracking --doc docs/tracking.md >/dev/null
