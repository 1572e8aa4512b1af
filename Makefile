# The two quick-start commands are `make demo` and `make test`; each sets itself up.
SHELL := /bin/bash
PY := .venv/bin/python
export MUJOCO_GL ?= egl
export WANDB_MODE ?= offline
export HF_HUB_OFFLINE ?= 1

.PHONY: setup demo ui tabletop lint test test-slow bench data lock clean

setup:
	@scripts/bootstrap.sh

# The main job: the whole Dagster graph for conf/experiment/demo.yaml, then the results from DuckDB.
demo: setup
	$(PY) -m workflows.demo $(ARGS)

# The UI and the daemon (workflows/dev.py): 127.0.0.1:3000, .dagster_home/; Ctrl-C or `kill <pid>` stops both.
ui: setup
	$(PY) -m workflows.dev $(ARGS)

# The geometry demo: one MuJoCo table-top scene, 3 cameras, one BEV image (outputs/demo/).
tabletop: setup
	$(PY) -m dexbev.tabletop_demo $(ARGS)

# The structure gate (pyproject.toml): lint and import order, formatting, and the import layers.
lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	.venv/bin/lint-imports

test: lint
	$(PY) -m pytest $(ARGS)

test-slow: setup
	@scripts/bootstrap.sh slow
	$(PY) -m pytest -m slow $(ARGS)

# Every benchmark in benchmarks/, each printing its table (`make bench BENCH=geometry` runs one).
BENCH ?= $(basename $(notdir $(filter-out benchmarks/_common.py benchmarks/loss_check.py benchmarks/chunk_agreement.py,$(wildcard benchmarks/*.py))))
bench: setup
	@for b in $(BENCH); do echo "== benchmarks/$$b.py"; $(PY) benchmarks/$$b.py $(ARGS) || exit 1; done

# One dataset through raw -> aligned -> BEV cache -> inspector: `make data DATASET=sim_lift_ur5e`.
DATASET ?= sim_lift_panda
data: setup
	$(PY) -m dexbev.pipeline $(DATASET) $(ARGS)

lock:
	@scripts/lock.sh

clean:
	rm -rf outputs .pytest_cache .dagster_home .import_linter_cache .ruff_cache
