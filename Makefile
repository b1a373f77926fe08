# AIRGAIT control stack.  `make demo` and `make test` each set up whatever is missing
# (.venv with the ROS 2 Jazzy wheels, then colcon build) and do nothing twice.
SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV_STAMP := .venv/.airgait-deps-stamp
BUILD_STAMP := install/.airgait-build-stamp
SOURCES := $(shell find src config -type f -not -path '*/__pycache__/*' -not -name '*.pyc')
RUN := source ./activate &&
RESULTS ?= results

.PHONY: help setup build firmware demo test test-fast test-live colcon-test lint bench \
	bench-nidaqmx clean distclean stress soak two-hosts test-two-hosts test-ni-driver \
	bench-console test-under-stress

# The two lanes of the suite (markers in pytest.ini): fast = ROS-free, no wall clock;
# live = nodes, rclpy contexts and real-time device links.  PYTEST_ARGS narrows a run
# (`make test-live PYTEST_ARGS='-k faults'`).  pytest exits 5 when a lane selects no test:
# nothing failed, so that is success.
PYTEST := python -m pytest -q -p no:cacheprovider
FAST_LANE := -m 'not live and not timing'
LIVE_LANE := -m 'live or timing'
lane = $(RUN) { $(PYTEST) $(1) $(PYTEST_ARGS) tests; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo 'no test selected in this lane'; rc=0; fi; exit $$rc; }

help:
	@echo 'make demo   set up, build, walk the simulated leg, write results/'
	@echo 'make test   set up, build, run every test: test-fast then test-live (.ci/run)'
	@echo 'make test-fast  the ROS-free lane (model, plant, tools; a few minutes)'
	@echo 'make test-live  the live lane (nodes, processes, device links; timeouts each)'
	@echo 'make colcon-test  the same tests package by package, as colcon test runs them'
	@echo 'make bench  set up, build, print what the control stack costs'
	@echo 'make lint   ruff check, ruff format --check, mypy over the typed model API'
	@echo 'make firmware  install the AVR toolchain if missing, build the serial DAQ firmware'
	@echo 'make bench-nidaqmx  Python cost of one NI back-end I/O cycle (no NI driver needed)'
	@echo 'make stress  the live walk with both cores saturated (10 min; MINUTES=2 shortens)'
	@echo 'make soak   a 30 min live walk: memory slope, recording losses, CPU (MINUTES=...)'
	@echo 'make two-hosts  the graph on two network namespaces, link cuts (root)'
	@echo 'make test-under-stress  make test RUNS times (5) on a clean clone, both cores loaded'
	@echo 'make test-two-hosts  the opt-in two-host test (root)'
	@echo "make test-ni-driver  the opt-in test on NI's simulated devices (NI-DAQmx driver)"
	@echo "make bench-console  the console page's refresh rate and lag in a browser"
	@echo 'make clean  remove build/ install/ log/ (keeps .venv)'

$(VENV_STAMP): requirements.txt tools/setup_venv.sh tools/patch_ros_wheels.py
	bash tools/setup_venv.sh

$(BUILD_STAMP): $(VENV_STAMP) $(SOURCES) tools/build.sh
	bash tools/build.sh

setup: $(VENV_STAMP)

build: $(BUILD_STAMP)

demo: $(BUILD_STAMP)
	$(RUN) airgait demo --results $(RESULTS)

# The serial DAQ firmware and its simavr harness (tests/hw/test_firmware.py runs them).
# tools/setup_avr.sh installs gcc-avr, avr-libc and simavr where it can (root, apt) and
# says why not elsewhere; then the firmware tests fail with that reason.
firmware:
	bash tools/setup_avr.sh
	@if command -v avr-gcc >/dev/null && [ -f /usr/include/simavr/sim_avr.h ]; then \
	  $(MAKE) -s -C firmware/serial_daq; \
	else echo 'firmware: AVR toolchain or simavr missing, not built'; fi

test: $(BUILD_STAMP)
	@fast=0; live=0; \
	$(MAKE) --no-print-directory test-fast || fast=$$?; \
	$(MAKE) --no-print-directory test-live || live=$$?; \
	echo "make test: fast lane $$( [ $$fast -eq 0 ] && echo passed || echo FAILED ), \
	live lane $$( [ $$live -eq 0 ] && echo passed || echo FAILED )"; \
	[ $$fast -eq 0 ] && [ $$live -eq 0 ]

test-fast: $(BUILD_STAMP)
	$(call lane,$(FAST_LANE))

# The live lane also runs the firmware on simavr and the console in a real browser; both
# set-up scripts install what they can and say why not otherwise (the tests then fail).
test-live: $(BUILD_STAMP) firmware
	bash tools/setup_browser.sh
	$(call lane,$(LIVE_LANE))

# Each package's test/ links its share of tests/ (tools/link_package_tests.py), so
# `colcon test` runs every test once, package by package.  `make test` runs tests/ once;
# this is the same suite the ROS way (PACKAGES='airgait_common' narrows it).
colcon-test: $(BUILD_STAMP) firmware
	$(RUN) colcon --log-base log test --base-paths src --event-handlers console_direct- \
	  $(if $(PACKAGES),--packages-select $(PACKAGES)) && \
	  colcon test-result --test-result-base build --verbose

# mypy.ini names the typed public API of the model and the parameter specs.
lint: $(VENV_STAMP)
	.venv/bin/ruff check src tests tools
	.venv/bin/ruff format --check src tests tools
	.venv/bin/mypy

bench: $(BUILD_STAMP)
	$(RUN) airgait bench --results $(RESULTS)

# Commands of their own, never part of `make test` (README, Load, soak and two hosts).
minutes = $(if $(MINUTES),--minutes $(MINUTES))

stress: $(BUILD_STAMP)
	$(RUN) airgait stress $(minutes) --results $(RESULTS)

soak: $(BUILD_STAMP)
	$(RUN) airgait stress --soak $(minutes) --results $(RESULTS)

two-hosts: $(BUILD_STAMP)
	$(RUN) airgait two-hosts --results $(RESULTS)

# `make test` RUNS times in a row on a clean clone of HEAD with every core saturated.
test-under-stress:
	bash tools/test_under_stress.sh $(or $(RUNS),5)

# The opt-in tests (tests/conftest.py: collected only when -m names their marker).
test-two-hosts: $(BUILD_STAMP)
	$(RUN) $(PYTEST) -m two_hosts $(PYTEST_ARGS) tests

test-ni-driver: $(BUILD_STAMP)
	$(RUN) $(PYTEST) -m ni_driver $(PYTEST_ARGS) tests

# The console page's refresh rate and lag in headless chromium on the live graph (figures
# printed; the 20 Hz / 200 ms targets asserted).
bench-console: $(BUILD_STAMP)
	bash tools/setup_browser.sh
	$(RUN) $(PYTEST) -s -m console_bench $(PYTEST_ARGS) tests

# Python cost of one NI back-end I/O cycle on nidaqmx's layer, no NI driver needed.
bench-nidaqmx: $(VENV_STAMP)
	.venv/bin/python tools/bench_nidaqmx.py

clean:
	rm -rf build install log firmware/serial_daq/build

distclean: clean
	rm -rf .venv $(RESULTS)
