# radarpose_ros developer commands. `make demo` and `make test` set themselves up.
PYTHON ?= python3
VENV := .venv
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: setup lint test test-fast test-apt demo bench clean

setup:
	@$(PYTHON) tools/setup_env.py

# Lint and import order over the project (ruff.toml), types of the ROS-free core and the launcher (setup.cfg [mypy]).
lint: setup
	$(VENV)/bin/ruff check radarpose_ros test benchmarks tools launch
	$(VENV)/bin/mypy radarpose_ros/core radarpose_ros/graph

test: lint
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

# Everything but the tests that start node graphs, launch files and colcon builds (marked graph).
test-fast: lint
	$(VENV)/bin/python -m pytest -m "not graph" $(PYTEST_ARGS)

# The suite on the Python libraries Ubuntu 24.04 ships (numpy 1.26, scipy 1.11, PyYAML 6.0.1:
# tools/ubuntu_noble_pins.txt), in a venv of its own (.venv-apt) beside .venv.
APT_ENV := RADARPOSE_VENV=.venv-apt RADARPOSE_PINS=tools/ubuntu_noble_pins.txt
test-apt:
	$(APT_ENV) $(PYTHON) tools/setup_env.py
	$(APT_ENV) AMENT_PREFIX_PATH=$(CURDIR)/.venv-apt PATH=$(CURDIR)/.venv-apt/bin:$$PATH \
		.venv-apt/bin/python -m pytest $(PYTEST_ARGS)

demo: setup
	$(VENV)/bin/radarpose demo $(DEMO_ARGS)

# Benchmarks whose results go into docs/benchmarks.md (the peers' side-by-side runs, which need their own
# venvs, are listed there).
bench: setup
	mkdir -p bench_out
	$(VENV)/bin/python benchmarks/bench_graph.py --duration 60 --json bench_out/graph.json
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(VENV)/bin/python benchmarks/bench_simulator.py --json bench_out/simulator.json
	$(VENV)/bin/python benchmarks/bench_inference.py --model config/models/pose_sim.onnx
	rm -rf bench_out/eval_bag
	$(VENV)/bin/radarpose simulate --out bench_out/eval_bag --duration 60 --seed 228 --no-progress
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(VENV)/bin/radarpose evaluate bench_out/eval_bag --workers 1 \
		--json bench_out/evaluate_one_process.json --no-progress
	$(VENV)/bin/radarpose evaluate bench_out/eval_bag --json bench_out/evaluate.json --no-progress

clean:
	rm -rf $(VENV) .venv-apt build install log *.egg-info
