#!/bin/bash
# The result of issue 10 (docs/results.md): the two result datasets, the three vision models trained in two
# chains side by side (one core each), then their evaluations one at a time through the graph.
#   scripts/result_runs.sh [storage]          (default outputs/result; logs in <storage>/logs)
set -euo pipefail
cd "$(dirname "$0")/.."
STORAGE=${1:-outputs/result}
LOGS=$STORAGE/logs
mkdir -p "$LOGS"
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 WANDB_MODE=${WANDB_MODE:-offline} DEXBEV_STORAGE=$STORAGE
for d in sim_lift_panda_100 sim_lift_ur5e_100; do .venv/bin/python -m dexbev.pipeline "$d" --storage "$STORAGE"; done
train() { OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train "result_$1" "train.max_minutes=$2" > "$LOGS/train_$1.log" 2>&1; }
train dexbev 40 &
(train ablation_2d 40 && train dexbev_bev 20) &
wait
for m in dexbev ablation_2d dexbev_bev; do
  .venv/bin/python -m workflows.demo --experiment "result_$m" --storage "$STORAGE" > "$LOGS/eval_$m.log" 2>&1
done
.venv/bin/python -c "import duckdb, sys; print(duckdb.connect(sys.argv[1], read_only=True).sql(
  \"FROM sim_success WHERE experiment LIKE 'result_%' ORDER BY ALL\"))" "$STORAGE/results/results.duckdb"
