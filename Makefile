# radarpose_ros developer commands. `make demo` and `make test` set themselves up.
PYTHON ?= python3
VENV := .venv
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: setup test demo clean

setup:
	@$(PYTHON) tools/setup_env.py

test: setup
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

demo: setup
	$(VENV)/bin/radarpose demo $(DEMO_ARGS)

clean:
	rm -rf $(VENV) build install log *.egg-info
