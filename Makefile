# The two quick-start commands are `make demo` and `make test`; each sets itself up.
SHELL := /bin/bash
PY := .venv/bin/python
export MUJOCO_GL ?= egl
export WANDB_MODE ?= offline
export HF_HUB_OFFLINE ?= 1

.PHONY: setup demo tabletop test test-slow bench data lock clean

setup:
	@scripts/bootstrap.sh

# The main job: the whole Dagster graph for conf/experiment/demo.yaml, then the results from DuckDB.
demo: setup
	$(PY) -m workflows.demo $(ARGS)

# The geometry demo: one MuJoCo table-top scene, 3 cameras, one BEV image (outputs/demo/).
tabletop: setup
	$(PY) -m dexbev.demo $(ARGS)

test: setup
	$(PY) -m pytest $(ARGS)

test-slow: setup
	@scripts/bootstrap.sh slow
	$(PY) -m pytest -m slow $(ARGS)

bench: setup
	$(PY) benchmarks/geometry.py $(ARGS)
	$(PY) benchmarks/loader.py
	$(PY) benchmarks/eval.py
	$(PY) benchmarks/policy.py

# One dataset through raw -> aligned -> BEV cache -> inspector: `make data DATASET=sim_lift_ur5e`.
DATASET ?= sim_lift_panda
data: setup
	$(PY) -m dexbev.pipeline $(DATASET) $(ARGS)

lock:
	@scripts/lock.sh

clean:
	rm -rf outputs .pytest_cache .dagster_home
