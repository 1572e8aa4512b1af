#!/bin/bash
# The result campaign (docs/results.md) as a resumable queue on one 2-core machine: rerunning skips what is done.
#   scripts/result_runs.sh [storage] [experiment ...]      (default outputs/result and every experiment below)
#
#  1. the datasets each experiment trains on (dexbev.pipeline: every stage is reused by its config hash);
#  2. the trainings, one thread each, two at a time (dexbev.train: a finished run is reused by its resume key, an
#     interrupted one resumes from its last resume state);
#  3. the evaluations through the graph, one `sim_evaluation/<experiment>` partition per condition, 50 episodes per
#     robot (conf/eval/result.yaml); a cell whose episodes are already in the results database is skipped;
#  4. the tables, from DuckDB.
#
# The experiments: the Lift grid (issue 19 §3: trained on camera+layout+mount demos, evaluated under the paper's four
# conditions and the wrist mount's two), the fixed-camera test (§2: trained on official demos, evaluated under
# official and camera), LeRobot's ACT and Diffusion Policy on Lift (issue 20 §1: the paper's four conditions), and the
# multi-task suite (issue 20 §2-3: Lift + Stack + pick-and-place, evaluated under official, camera+layout and
# camera+layout+mount). Logs in <storage>/logs.
set -euo pipefail
cd "$(dirname "$0")/.."
STORAGE=${1:-outputs/result}
shift || true
GRID="result_dexbev result_dexbev_bev result_ablation_2d probe_dexbev_no_wrist"
FIXED="official_dexbev_bev official_dexbev"
BASELINES="result_lerobot_act result_lerobot_diffusion"
SUITE="suite_dexbev suite_ablation_2d suite_lerobot_act suite_lerobot_diffusion suite_dexbev_head suite_ablation_2d_head"
EXPERIMENTS=${*:-$FIXED $GRID $BASELINES $SUITE}
LOGS=$STORAGE/logs
mkdir -p "$LOGS"
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 WANDB_MODE=${WANDB_MODE:-offline} DEXBEV_STORAGE=$STORAGE
export DAGSTER_HOME=${DAGSTER_HOME:-$PWD/.dagster_home}
mkdir -p "$DAGSTER_HOME"
PY=.venv/bin/python

conditions() {  # the cells an experiment is evaluated in
  case " $FIXED " in *" $1 "*) echo "official camera"; return ;; esac
  case " $BASELINES " in *" $1 "*) echo "official camera layout camera+layout"; return ;; esac
  case " $SUITE " in *" $1 "*) echo "official camera+layout camera+layout+mount"; return ;; esac
  echo "official camera layout camera+layout mount camera+layout+mount"
}
datasets() { $PY -c "from dexbev.config import load_experiment_config as l; print(' '.join(l('$1').datasets))"; }

for d in $(for e in $EXPERIMENTS; do datasets "$e"; done | tr ' ' '\n' | sort -u); do
  echo "== dataset $d"
  $PY -m dexbev.pipeline "$d" --storage "$STORAGE" --stages raw,aligned,cache > "$LOGS/data_$d.log" 2>&1
done

# Two trainings at a time, one thread each (a training's time budget is for one core).
set -- $EXPERIMENTS
while (($#)); do
  for e in "$1" "${2:-}"; do
    [[ -n $e ]] || continue
    echo "== train $e"
    OMP_NUM_THREADS=1 $PY -m dexbev.train "$e" > "$LOGS/train_$e.log" 2>&1 &
  done
  wait
  shift $(($# > 1 ? 2 : 1))
done

evaluated() {  # prints 1 when every episode of an experiment's cell is in the results database
  $PY - "$1" "$2" <<'EOF'
import os, sys
from pathlib import Path

import duckdb

from dexbev.config import load_experiment_config
from dexbev.evaluation.runner import eval_cells

exp = load_experiment_config(sys.argv[1])
wanted = int(exp.eval.episodes) * len(eval_cells(exp.eval))
db = Path(os.environ["DEXBEV_STORAGE"]) / "results" / "results.duckdb"
try:
    with duckdb.connect(str(db), read_only=True) as con:
        q = "SELECT count(*) FROM sim_evaluation WHERE experiment = ? AND condition = ?"
        print(int(con.execute(q, sys.argv[1:]).fetchone()[0] >= wanted))
except duckdb.Error:  # no database or table yet
    print(0)
EOF
}
for e in $EXPERIMENTS; do
  for c in $(conditions "$e"); do
    if (($(evaluated "$e" "$c"))); then echo "== $e $c: in the database"; continue; fi
    echo "== evaluate $e $c"
    .venv/bin/dagster asset materialize -m workflows.definitions --select "sim_evaluation/$e" --partition "$c" \
      > "$LOGS/eval_${e}_$c.log" 2>&1
    .venv/bin/dagster asset materialize -m workflows.definitions --select results_db >> "$LOGS/results_db.log" 2>&1
  done
done
$PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'result_%' --failures
$PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'probe_%' --failures
$PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'official_%' --failures
