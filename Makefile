# deploy_ros: `make deploy` and `make test` set everything up on first use, then only what changed.
#
#   .venv/                  venv at the repo root, pinned deps from requirements.lock
#   build/msg_defs/         CMake build of the interface package deploy_ros_msgs,
#                           installed into .venv (libs in .venv/lib, Python in site-packages)
#   deploy_ros              installed editable into .venv (.venv/bin/deploy-ros, node executables)
#
# Each setup step leaves a stamp in .venv/, so deleting .venv redoes everything and a run
# with nothing changed does no setup work.

SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c

PYTHON ?= python3
VENV := .venv
VENV_ABS := $(abspath $(VENV))
VPY := $(VENV)/bin/python
STAMP_DEPS := $(VENV)/.stamp-deps
STAMP_MSGS := $(VENV)/.stamp-msgs
STAMP_PKG := $(VENV)/.stamp-deploy_ros
MSG_BUILD := build/msg_defs
# The folders too: their mtime changes when an interface file is added or removed.
MSG_SOURCES := msg_defs/CMakeLists.txt msg_defs/package.xml msg_defs/msg msg_defs/srv \
	msg_defs/action $(wildcard msg_defs/msg/*.msg msg_defs/srv/*.srv msg_defs/action/*.action)
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PYTEST_ARGS ?=
# The test folders to run (one per layer, docs/architecture.md): TESTS=test/behaviour runs one.
TESTS ?= test

# DDS traffic stays on loopback for every process started from here.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: deploy test setup lock drawings clean distclean
.DEFAULT_GOAL := test

setup: $(STAMP_DEPS) $(STAMP_MSGS) $(STAMP_PKG)

test: setup
	$(VPY) -m pytest -q -ra $(TESTS) $(PYTEST_ARGS)

# Start every node as its own process and run the deployment (deploy-ros launch --help);
# CONFIG=path/to/launch.yaml picks another launch configuration.
deploy: setup
	$(VENV)/bin/deploy-ros launch $(CONFIG)

$(STAMP_DEPS): requirements.lock
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { \
	  echo "make: $(PYTHON) is not Python 3.11; the ros-jazzy-* wheels are cp311 only. Use PYTHON=python3.11." >&2; \
	  exit 2; }
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet -r requirements.lock 2>&1 | { grep -v "is ignored: it is neither a file nor a directory" || true; }
	touch $@

# Plain CMake build of the rosidl interface package into the venv. AMENT_PREFIX_PATH is
# needed for rosidl to find its typesupports; the CMakeLists.txt carries the workaround for
# the wheels' broken generator_py include directories.
$(STAMP_MSGS): $(STAMP_DEPS) $(MSG_SOURCES)
	CMAKE_PREFIX_PATH=$(VENV_ABS) AMENT_PREFIX_PATH=$(VENV_ABS) \
	  cmake -S msg_defs -B $(MSG_BUILD) -DCMAKE_INSTALL_PREFIX=$(VENV_ABS) \
	  -DPython3_EXECUTABLE=$(VENV_ABS)/bin/python -DBUILD_TESTING=OFF --log-level=WARNING
	cmake --build $(MSG_BUILD) --parallel $(JOBS) -- --no-print-directory >$(MSG_BUILD)/build.log 2>&1 \
	  || { tail -n 40 $(MSG_BUILD)/build.log >&2; exit 1; }
	cmake --install $(MSG_BUILD) >$(MSG_BUILD)/install.log
	$(VPY) -c "import deploy_ros_msgs.msg, deploy_ros_msgs.srv, deploy_ros_msgs.action"
	touch $@

$(STAMP_PKG): $(STAMP_DEPS) setup.py setup.cfg package.xml
	$(VPY) -m pip install --quiet --no-deps --no-build-isolation -e . 2>&1 | { grep -v "is ignored: it is neither a file nor a directory" || true; }
	test -x $(VENV)/bin/deploy-ros
	touch $@

# Re-resolve requirements.in and rewrite requirements.lock (commit the result).
lock:
	$(PYTHON) tools/lock_requirements.py

# Draw the sequencer's transition tables into docs/sequencer.md (commit the result).
drawings: setup
	$(VPY) tools/draw_sequencer.py

clean:
	rm -rf build

distclean: clean
	rm -rf $(VENV) *.egg-info
