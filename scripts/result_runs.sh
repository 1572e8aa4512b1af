#!/bin/bash
# The result of issue 10 (docs/results.md), on one 2-core machine in about 6 hours:
#  1. the four datasets: 100 Lift demos per robot under camera+layout (the result, the paper's Tab. 2 setting)
#     and under official (the fixed-camera test);
#  2. the result models, one thread each: dexbev on one core (~60 min); the 2D ablation, then the BEV-only
#     model on the other;
#  3. their evaluations through the graph, 50 episodes per robot under each of the four conditions;
#  4. the fixed-camera test (the paper's "official checkpoint" row): the three models trained on the official
#     demos, evaluated under official and camera.
#   scripts/result_runs.sh [storage]          (default outputs/result; logs in <storage>/logs)
# Each stage is reused when it has already run with the same config and data (the trainings by their
# resume key, dexbev.train.resume.resume_key), so a rerun after a crash finishes the job.
set -euo pipefail
cd "$(dirname "$0")/.."
STORAGE=${1:-outputs/result}
LOGS=$STORAGE/logs
mkdir -p "$LOGS"
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 WANDB_MODE=${WANDB_MODE:-offline} DEXBEV_STORAGE=$STORAGE
export DAGSTER_HOME=${DAGSTER_HOME:-$PWD/.dagster_home}
for d in sim_lift_panda_100 sim_lift_ur5e_100 sim_lift_panda_official_100 sim_lift_ur5e_official_100; do
  .venv/bin/python -m dexbev.pipeline "$d" --storage "$STORAGE"
done
train() { OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train "$1" > "$LOGS/train_$1.log" 2>&1; }
train result_dexbev &
(train result_ablation_2d; train result_dexbev_bev) &
wait
for m in dexbev ablation_2d dexbev_bev; do
  .venv/bin/python -m workflows.demo --experiment "result_$m" --storage "$STORAGE" > "$LOGS/eval_result_$m.log" 2>&1
done
train official_dexbev &
(train official_ablation_2d; train official_dexbev_bev) &
wait
for e in official_dexbev official_ablation_2d official_dexbev_bev; do
  for c in official camera; do
    .venv/bin/dagster asset materialize -m workflows.definitions --select "sim_evaluation/$e" --partition "$c" \
      > "$LOGS/eval_${e}_$c.log" 2>&1
  done
done
.venv/bin/python -m dexbev.results "$STORAGE/results/results.duckdb" --like 'result_%' --failures
.venv/bin/python -m dexbev.results "$STORAGE/results/results.duckdb" --like 'official_%'
