#!/bin/bash
# The result of issue 10 (docs/results.md): the two result datasets; the 2D ablation and the BEV-only model
# trained side by side (one core each), then dexbev alone on both cores (two threads: its 6000 steps fit its
# 55-minute budget only so); then the evaluations one at a time through the graph.
#   scripts/result_runs.sh [storage]          (default outputs/result; logs in <storage>/logs)
set -euo pipefail
cd "$(dirname "$0")/.."
STORAGE=${1:-outputs/result}
LOGS=$STORAGE/logs
mkdir -p "$LOGS"
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 WANDB_MODE=${WANDB_MODE:-offline} DEXBEV_STORAGE=$STORAGE
for d in sim_lift_panda_100 sim_lift_ur5e_100; do .venv/bin/python -m dexbev.pipeline "$d" --storage "$STORAGE"; done
train() { OMP_NUM_THREADS=$2 .venv/bin/python -m dexbev.train "result_$1" > "$LOGS/train_$1.log" 2>&1; }
train ablation_2d 1 &
train dexbev_bev 1 &
wait
train dexbev 2
for m in dexbev ablation_2d dexbev_bev; do
  .venv/bin/python -m workflows.demo --experiment "result_$m" --storage "$STORAGE" > "$LOGS/eval_$m.log" 2>&1
done
.venv/bin/python -m dexbev.results "$STORAGE/results/results.duckdb" --like 'result_%'
