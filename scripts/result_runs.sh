#!/bin/bash
# The result campaign (docs/results.md) as a resumable queue on one 2-core machine: rerunning skips what is done.
#   scripts/result_runs.sh [storage] [experiment ...]      (default outputs/result and every experiment below)
#   PLAN=1 scripts/result_runs.sh ...                       (print what it would train, from which step a cut-off
#                                                            training resumes, evaluate and build; do nothing; every
#                                                            run prints this plan first)
#   COMMIT=1 scripts/result_runs.sh ...                     (git-commit each published checkpoint and each evaluated cell
#                                                            as it finishes, so a session's end loses none of them)
#   STOP_AT="22:40" scripts/result_runs.sh ...              (one session's share: no training or cell starts after it,
#                                                            and a training still running stops at its next resume
#                                                            state, which is published, and committed with COMMIT=1)
#   PACK=1 scripts/result_runs.sh ...                       (pack the episodes of unfinished cells for a commit; stop)
#   CELLS="official layout" scripts/result_runs.sh ...      (evaluate the experiments in these conditions only)
#   JOBS=1 scripts/result_runs.sh ...                       (experiments at a time, default 2: one where each trains
#                                                            on both cores, train.nproc_per_node: 2, as the suite's)
#   DATA_ONLY=1 scripts/result_runs.sh ...                  (build every dataset the experiments read, trained or not;
#                                                            print the stages' wall time and bytes; stop)
#
#  1. the datasets each experiment trains on, through the graph (`dagster asset materialize`, the multiprocess
#     executor: each dataset's shards on both cores), two datasets at a time (every stage is reused by its config
#     hash; a *_head dataset builds only its cache, on its demos' stores), then the generated demos are deleted (the
#     raw stores hold them);
#  2. two experiments at a time (JOBS; the next in line starts as soon as either finishes), each trained (one
#     thread, or the suite's two data-parallel processes; dexbev.train: a finished run is reused by its resume key,
#     an interrupted one resumes from its last resume state) and then evaluated through the graph, one
#     `sim_evaluation/<experiment>` partition per condition, 50 episodes per robot (conf/eval/result.yaml), beside its
#     partner's training; a cell whose episodes are already in the results database is skipped, and an interrupted
#     one runs only the episodes it had not finished;
#  3. the tables, from DuckDB.
#
# Across machines (a session's machine may not survive): a finished training is published to checkpoints/<exp>/ (its
# record and its checkpoint, the LeRobot baselines' float16 38-59 MB included; resume states stay out) and
# each evaluated cell's episodes to checkpoints/<exp>/sim_evaluation/, both committed; on a fresh machine they are
# restored into the storage first, so a rerun trains and evaluates only what no commit holds. A restored training
# needs no data: evaluation runs from the checkpoint and the configs. A training cut off by a session's end goes on
# from its resume state, committed as checkpoints/<exp>/resume.pt at STOP_AT (after its caches are rebuilt), and
# an evaluation from the episodes it had finished where PACK=1 packed them into
# checkpoints/<exp>/sim_evaluation/partial/<partition>.json.gz.
#
# The experiments: the Lift grid (issue 19 §3: trained on camera+layout+mount demos, evaluated under the paper's four
# conditions and the wrist mount's two), the fixed-camera test (§2: trained on official demos, evaluated under
# official and camera), LeRobot's ACT and Diffusion Policy on Lift (issue 20 §1: the paper's four conditions; one CPU
# hour each, and the longer rows of eight), and the multi-task suite (issue 20 §2-3: Lift + Stack + pick-and-place,
# evaluated under official, camera+layout and camera+layout+mount; with the privileged-state reference `suite_state`
# and the scripted expert's episodes in the same cells, `suite_expert`). Logs in <storage>/logs.
set -euo pipefail
cd "$(dirname "$0")/.."
STORAGE=${1:-outputs/result}
shift || true
GRID="result_dexbev result_dexbev_bev result_ablation_2d probe_dexbev_no_wrist"
FIXED="official_dexbev_bev official_dexbev"
BASELINES="result_lerobot_act result_lerobot_diffusion result_lerobot_act_long result_lerobot_diffusion_long"
SUITE="suite_dexbev suite_dexbev_bev suite_ablation_2d suite_lerobot_act suite_lerobot_diffusion suite_dexbev_head suite_ablation_2d_head suite_state"
EXPERT=suite_expert  # the scripted expert's row of the suite's table: episodes, no checkpoint (dexbev.sim.expert_success)
EXPERIMENTS=${*:-$FIXED $GRID $BASELINES $SUITE}
LOGS=$STORAGE/logs
mkdir -p "$LOGS"
# The grid's probe_dexbev_no_wrist is archived (conf/archive/experiment/): the queue's graph includes the archive.
export DEXBEV_ARCHIVE=1
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 WANDB_MODE=${WANDB_MODE:-offline} DEXBEV_STORAGE=$STORAGE
export DAGSTER_HOME=${DAGSTER_HOME:-$PWD/.dagster_home}
mkdir -p "$DAGSTER_HOME"
PY=.venv/bin/python

conditions() {  # the cells an experiment is evaluated in (CELLS="official layout ..." evaluates only those)
  [[ -n ${CELLS:-} ]] && { echo "$CELLS"; return; }
  case " $FIXED " in *" $1 "*) echo "official camera"; return ;; esac
  case " $BASELINES " in *" $1 "*) echo "official camera layout camera+layout"; return ;; esac
  case " $SUITE " in *" $1 "*) echo "official camera+layout camera+layout+mount"; return ;; esac
  echo "official camera layout camera+layout mount camera+layout+mount"
}
RECORD=${RECORD:-checkpoints}  # committed: finished trainings and their evaluation rows
STOP=$([[ -n ${STOP_AT:-} ]] && date -d "$STOP_AT" +%s || echo "")
late() {  # past STOP_AT: start nothing new
  [[ -n $STOP ]] && (($(date +%s) >= STOP))
}
record() {  # COMMIT=1: commit these published files of $RECORD (only them: the rest of the index is left alone)
  [[ -n ${COMMIT:-} ]] || return 0
  local message=$1 repo path paths=()
  shift
  repo=$(git -C "$RECORD" rev-parse --show-toplevel)
  for path in "$@"; do  # a file written, or a committed one deleted (a cell's packed episodes, once it is whole)
    [[ -e $path ]] || git -C "$repo" ls-files --error-unmatch -- "$(realpath -m "$path")" >/dev/null 2>&1 && paths+=("$(realpath -m "$path")")
  done
  (
    flock 9
    git -C "$repo" add -- "${paths[@]}" && git -C "$repo" commit -q -m "$message" -- "${paths[@]}"
  ) 9>"$STORAGE/.record_commit.lock" || echo "== could not commit ${paths[*]} (commit them by hand)" >&2
}
trained() { [[ -f $STORAGE/training/$1/checkpoint.pt && -f $STORAGE/training/$1/result.json ]]; }
steps_done() {  # the steps in an interrupted training's resume state (nothing where it has none or it does not load)
  local state=$STORAGE/training/$1/resume.pt
  [[ -f $state ]] || return 0
  $PY -c "import sys, torch; print(len(torch.load(sys.argv[1], map_location='cpu', weights_only=True)['losses']))" \
    "$state" 2>/dev/null || true
}
resumed() {  # how far an interrupted training's resume state is (nothing where it has none)
  [[ -f $STORAGE/training/$1/resume.pt ]] || return 0
  local n
  n=$(steps_done "$1")
  [[ -n $n ]] && echo ", $n done: it resumes" || echo ", its resume state does not load"
}
for e in $EXPERIMENTS $EXPERT; do  # restore what earlier machines committed
  if [[ -f $RECORD/$e/checkpoint.pt ]] && ! trained "$e"; then
    echo "== restore training $e from $RECORD/$e"
    mkdir -p "$STORAGE/training/$e" && cp "$RECORD/$e"/*.* "$STORAGE/training/$e/"
  elif [[ -f $RECORD/$e/resume.pt && ! -f $STORAGE/training/$e/resume.pt ]] && ! trained "$e"; then
    echo "== restore $e's resume state from $RECORD/$e"  # a training cut off at a session's end, committed
    mkdir -p "$STORAGE/training/$e" && cp "$RECORD/$e/resume.pt" "$STORAGE/training/$e/"
  fi
  if [[ -d $RECORD/$e/sim_evaluation ]]; then
    mkdir -p "$STORAGE/results/sim_evaluation"
    cp -n "$RECORD/$e"/sim_evaluation/*.parquet "$STORAGE/results/sim_evaluation/" 2>/dev/null || true
  fi
  for pack in "$RECORD/$e"/sim_evaluation/partial/*.json.gz; do  # an unfinished cell's episodes, from another machine
    [[ -f $pack ]] || continue
    part=$(basename "$pack" .json.gz)
    [[ -f $STORAGE/results/sim_evaluation/$part.parquet ]] && continue
    added=$($PY -c "import sys; from dexbev.io import KeptResults as K; print(K.unpack(*sys.argv[1:]))" \
      "$pack" "$STORAGE/results/sim_evaluation/.$part.episodes")
    ((added == 0)) || echo "== restore $added finished episodes of $part from $pack"
  done
done
if [[ -n ${PACK:-} ]]; then  # PACK=1: the unfinished cells' episodes, packed for a commit; nothing else
  for e in $EXPERIMENTS; do
    for kept in "$STORAGE/results/sim_evaluation/.${e}__"*.episodes; do
      [[ -d $kept ]] || continue
      part=$(basename "$kept" .episodes) && part=${part#.}
      mkdir -p "$RECORD/$e/sim_evaluation/partial"
      $PY -c "import sys; from dexbev.io import KeptResults as K; K.existing(sys.argv[1]).pack(sys.argv[2])" \
        "$kept" "$RECORD/$e/sim_evaluation/partial/$part.json.gz"
      echo "== packed $(ls "$kept" | grep -c '\.pkl\.z$') episodes of $part into $RECORD/$e/sim_evaluation/partial/"
    done
  done
  exit 0
fi
mkdir -p "$STORAGE/results"
# The results database has one writer at a time and no reader beside it: another queue may be evaluating.
db() { flock "$STORAGE/results/.results_db.lock" "$@"; }
db $PY -c "from dexbev.results import refresh_views as r; r('$STORAGE/results')" >/dev/null

# Per experiment: its datasets, and the conditions whose episodes are not all in the results database yet.
CONDITIONS=$(for e in $EXPERIMENTS; do echo "$e:$(conditions "$e")"; done)
declare -A DATASETS PENDING
declare -A SCHEDULE  # what training it is: "train (N steps", "train (N CPU-min" or "restore (from <folder>"
while read -r e ds pending schedule; do
  DATASETS[$e]=${ds//,/ } PENDING[$e]=${pending//,/ } SCHEDULE[$e]=$schedule
done < <(
  CONDITIONS=$CONDITIONS db $PY - $EXPERIMENTS <<'EOF'
import os, sys
from pathlib import Path

import duckdb

from dexbev.config import EvalConfig, load_experiment_config

conditions = dict(line.split(":") for line in os.environ["CONDITIONS"].splitlines())
db = Path(os.environ["DEXBEV_STORAGE"]) / "results" / "results.duckdb"
with duckdb.connect(str(db), read_only=True) as con:
    for name in sys.argv[1:]:
        exp = load_experiment_config(name)
        ev = EvalConfig.of(exp)
        wanted = ev.episodes * len(ev.cells())
        q = "SELECT count(*) FROM sim_evaluation WHERE experiment = ? AND condition = ?"
        try:
            pending = [c for c in conditions[name].split() if con.execute(q, [name, c]).fetchone()[0] < wanted]
        except duckdb.Error:  # no evaluation rows yet
            pending = conditions[name].split()
        if exp.get("restore_from"):  # a committed run: nothing trains, so no dataset is needed
            print(name, "-", ",".join(pending) or "-", f"restore (from {exp.restore_from}")
        else:
            budget = exp.train.get("max_minutes")
            schedule = f"{budget:g} CPU-min" if budget else f"{exp.train.steps} steps"
            print(name, ",".join(exp.datasets), ",".join(pending) or "-", f"train ({schedule}")
EOF
)
for e in $EXPERIMENTS; do
  [[ ${PENDING[$e]} == - ]] && PENDING[$e]=""
  [[ ${DATASETS[$e]} == - ]] && DATASETS[$e]=""
done
# The largest checkpoint or resume state committed: the baselines' checkpoints (float16: ACT 38 MB, Diffusion Policy
# 59 MB) fit, so a fresh machine evaluates them without their data or a retraining; a submission may carry 512 MiB.
# Their resume states (float32 weights and Adam's moments, about 200 MB) do not: such a row is sized to train in
# one session (its steps), and one cut off anyway resumes on the same machine alone.
CHECKPOINT_LIMIT=${CHECKPOINT_LIMIT:-64000000}
thousands() { sed ':a;s/\B[0-9]\{3\}\>/,&/;ta' <<<"$1"; }
training_part() {  # $1 first step, $2 last step, $3 start (Unix seconds): "steps 0-37,500 at commit c (date hh:mm-hh:mm UTC)"
  echo "steps $(thousands "$1")-$(thousands "$2") at commit $(git rev-parse --short HEAD)" \
    "($(date -u -d "@$3" '+%F %H:%M')-$(date -u '+%H:%M') UTC)"
}
training_command() {  # $1: the line that reproduces the experiment's training, with the storage as the repo sees it
  local shown
  shown=$(realpath -m --relative-to="$(git -C "$RECORD" rev-parse --show-toplevel 2>/dev/null || pwd)" "$STORAGE")
  echo "${JOBS:+JOBS=$JOBS }scripts/result_runs.sh $shown $1"
}
earlier_parts() {  # $1: the parts of a cut-off training that an earlier session's command.txt names
  [[ -f $RECORD/$1/resume.pt && -f $RECORD/$1/command.txt ]] || return 0
  sed -n 's/.*    # \(steps .*\), cut off at STOP_AT$/\1/p' "$RECORD/$1/command.txt"
}
publish_resume() {  # $1 a training cut off at STOP_AT, $2 its first step this session, $3 its start: for the next machine
  local n before state=$STORAGE/training/$1/resume.pt
  n=$(steps_done "$1")
  if (($(stat -c %s "$state") > CHECKPOINT_LIMIT)); then  # LeRobot's: float32 weights and Adam's moments, ~200 MB
    echo "== $1: cut off at STOP_AT after $n steps; its resume state is over $CHECKPOINT_LIMIT bytes: not" \
      "published, it resumes on this machine only ($state)" >&2
    return 0
  fi
  before=$(earlier_parts "$1")
  mkdir -p "$RECORD/$1" && cp "$state" "$RECORD/$1/resume.pt"
  echo "$(training_command "$1")    # $(training_part "$2" "$n" "$3")${before:+, resumed from $before}, cut off at STOP_AT" \
    >"$RECORD/$1/command.txt"
  echo "== $1: cut off at STOP_AT after $n steps; its resume state is published to $RECORD/$1/resume.pt"
  record "$1: its resume state after $(thousands "$n") steps, cut off at the session's end by the result queue" \
    "$RECORD/$1/resume.pt" "$RECORD/$1/command.txt"
}
publish_training() {  # $1 a finished experiment; $2 its first step this session and $3 its start, where it trained here
  local out=$STORAGE/training/$1 before
  trained "$1" || return 0
  before=$(earlier_parts "$1")
  mkdir -p "$RECORD/$1" && rm -f "$RECORD/$1/resume.pt"
  cp "$out/result.json" "$out/losses.json" "$out/loss_curve.png" "$RECORD/$1/"
  if (($(stat -c %s "$out/checkpoint.pt") <= CHECKPOINT_LIMIT)); then cp "$out/checkpoint.pt" "$RECORD/$1/"
  else echo "== $1's checkpoint is over $CHECKPOINT_LIMIT bytes: not published" >&2; fi
  local steps
  steps=$($PY -c "import json, sys; print(json.load(open(sys.argv[1]))['steps'])" "$out/result.json")
  if [[ -n ${3:-} ]]; then
    echo "$(training_command "$1")    # $(training_part "$2" "$steps" "$3")${before:+, resumed from $before}"
  else echo "$(training_command "$1")    # commit $(git rev-parse --short HEAD), $(date -u +%F)"; fi >"$RECORD/$1/command.txt"
  local files=("$RECORD/$1/"{result.json,losses.json,loss_curve.png,command.txt,resume.pt})
  [[ -f $RECORD/$1/checkpoint.pt ]] && files+=("$RECORD/$1/checkpoint.pt")
  record "$1: its checkpoint, trained by the result queue" "${files[@]}"
}

# The data each untrained experiment needs (every stage; each is reused by its config hash). Evaluation needs none:
# it takes the BEV frame from the dataset config where its RoI is configured, as every result dataset's is.
# A dataset whose source.demos_of names another reads that one's raw and aligned stores (the *_head datasets: the
# suite's demos, a BEV from the third-person camera alone), so it builds only its cache, after the others.
declare -A STORES
for e in $EXPERIMENTS; do
  if [[ -n ${DATA_ONLY:-} ]] || { [[ -n ${PENDING[$e]} ]] && ! trained "$e"; }; then
    for d in ${DATASETS[$e]}; do STORES[$d]=; done
  fi
done
declare -A BUILT  # 1 where the dataset's cache is current (its hash is the config's): nothing to build
while read -r d owner built; do STORES[$d]=$owner BUILT[$d]=$built; done < <(
  $PY - "${!STORES[@]}" <<'EOF'
import json
import os
import sys

from dexbev.data.checks import load_dataset_config
from dexbev.data.stages import dataset_paths, dataset_version, stores_config

for name in sys.argv[1:]:
    cfg = load_dataset_config(name)
    index = dataset_paths(os.environ["DEXBEV_STORAGE"], cfg).cache / "cache.json"
    built = index.exists() and json.loads(index.read_text()).get("config_hash") == dataset_version(cfg)
    print(name, stores_config(cfg).name, int(built))
EOF
)
DATA=$(for d in "${!STORES[@]}"; do [[ ${BUILT[$d]} == 1 ]] || echo "$d"; done | sort)
# The plan, printed on every start (PLAN=1: and nothing else done).
echo "== plan ($(date -u '+%F %H:%M') UTC, commit $(git rev-parse --short HEAD)${STOP_AT:+, nothing starts after $STOP_AT})"
for e in $EXPERIMENTS; do
  cells=""
  for c in ${PENDING[$e]}; do  # with the episodes an interrupted run has kept
    kept=$STORAGE/results/sim_evaluation/.${e}__${c//+/_}.episodes
    n=$( (ls "$kept" 2>/dev/null || true) | grep -c '\.pkl\.z$' || true)
    cells+=" $c$( ((n == 0)) || echo " ($n episodes kept)")"
  done
  echo "$e: $(trained "$e" && echo trained || echo "to ${SCHEDULE[$e]}$(resumed "$e"))"); to evaluate:${cells:- nothing}"
done
for d in $(printf '%s\n' "${!STORES[@]}" | sort); do
  if [[ ${BUILT[$d]} == 1 ]]; then echo "dataset $d: built"
  elif [[ ${STORES[$d]} == "$d" ]]; then echo "dataset $d: to build (raw, aligned, cache)"
  else echo "dataset $d: to build (its cache, on ${STORES[$d]}'s raw and aligned stores)"; fi
done
[[ -z ${PLAN:-} ]] || exit 0
# Two datasets at a time, each through the graph: its steps (shards of 25 episodes) run two at a time, and the two
# datasets' serial steps (writing the generated dataset, alignment, the commits) overlap. Generation keeps each
# simulated episode, so a rerun after a session's end simulates only the rest.
DATA_START=$(date +%s)
$PY - $DATA <<'EOF'
import sys

import dagster as dg

with dg.DagsterInstance.get() as instance:  # the dataset partitions the graph's sensor would add
    new = [d for d in sys.argv[1:] if not instance.has_dynamic_partition("dataset", d)]
    instance.add_dynamic_partitions("dataset", new)
EOF
running=()
reap() {  # wait until fewer than $1 datasets are being built; a failed one stops the queue
  while ((${#running[@]} >= $1)); do
    local still=() p
    for p in "${running[@]}"; do
      if kill -0 "$p" 2>/dev/null; then still+=("$p"); else wait "$p" || {
        echo "a dataset failed: see $LOGS/data_*.log" >&2
        exit 1
      }; fi
    done
    running=("${still[@]}")
    if ((${#running[@]} >= $1)); then sleep 5; fi
  done
}
build() {
  reap 2
  echo "== dataset $1"
  .venv/bin/dagster asset materialize -m workflows.definitions --select raw_episodes,aligned_episodes,bev_cache \
    --partition "$1" >"$LOGS/data_$1.log" 2>&1 &
  running+=($!)
}
for d in $DATA; do if [[ ${STORES[$d]} == "$d" ]]; then build "$d"; fi; done
reap 1
# The generated demos are in the raw stores now; they go (about 2 GB a suite dataset) and come back only if a
# raw stage has to be rebuilt.
for d in "${!STORES[@]}"; do if [[ ${STORES[$d]} == "$d" ]]; then rm -rf "$STORAGE/work/sources/dexbev/$d"; fi; done
for d in $DATA; do if [[ ${STORES[$d]} != "$d" ]]; then build "$d"; fi; done
reap 1
if [[ -n ${DATA_ONLY:-} ]]; then  # DATA_ONLY=1: the stages' cost, and stop
  echo "== the data of $EXPERIMENTS: $(($(date +%s) - DATA_START)) s wall"
  $PY scripts/stage_table.py --since "$DATA_START" --storage "$STORAGE"
  exit 0
fi

# Two experiments at a time (JOBS), the next in line starting as soon as either finishes: each trains (one thread,
# or train.nproc_per_node data-parallel processes of one thread), is published, and then evaluates its cells through
# the graph, while its partner
# may still be training (the partner's steps are fixed, so sharing the cores lengthens its wall clock, not its
# schedule). An evaluation keeps each finished episode, so a
# rerun after a session's end runs only the rest. A second queue training the same experiment waits for the first
# (dexbev.train's lock) and then reuses its run.
evaluate() {  # $1: an experiment; its pending cells, one `sim_evaluation` partition each
  local c part pack
  for c in ${PENDING[$1]}; do
    if late; then echo "== past STOP_AT: $1 $c left for the next session"; return 0; fi
    echo "== evaluate $1 $c"
    .venv/bin/dagster asset materialize -m workflows.definitions --select "sim_evaluation/$1" --partition "$c" \
      >"$LOGS/eval_${1}_$c.log" 2>&1 || { echo "evaluation $1 $c failed: see $LOGS/eval_${1}_$c.log" >&2; return 1; }
    db .venv/bin/dagster asset materialize -m workflows.definitions --select results_db >>"$LOGS/results_db.log" 2>&1
    part=$STORAGE/results/sim_evaluation/${1}__${c//+/_}.parquet
    mkdir -p "$RECORD/$1/sim_evaluation" && cp "$part" "$RECORD/$1/sim_evaluation/"
    pack=$RECORD/$1/sim_evaluation/partial/$(basename "$part" .parquet).json.gz
    rm -f "$pack"
    record "$1: its $c cell's episodes, evaluated by the result queue" "$RECORD/$1/sim_evaluation/$(basename "$part")" "$pack"
  done
}
CUT_OFF=75  # python -m dexbev.train's exit status at --stop-at: its resume state holds the steps done
campaign() {  # $1: an experiment: train it unless trained, publish it unless published, evaluate what is pending
  local first="" start="" status=0
  if ! trained "$1"; then
    if late; then echo "== past STOP_AT: $1's training left for the next session"; return 0; fi
    echo "== train $1"
    first=$(steps_done "$1") start=$(date +%s)
    OMP_NUM_THREADS=1 $PY -m dexbev.train "$1" ${STOP:+--stop-at "$(date -d "@$STOP" '+%F %T')"} \
      >"$LOGS/train_$1.log" 2>&1 || status=$?
    if ((status == CUT_OFF)); then publish_resume "$1" "${first:-0}" "$start"; return 0; fi
    ((status == 0)) || { echo "training $1 failed: see $LOGS/train_$1.log" >&2; return 1; }
  fi
  cmp -s "$STORAGE/training/$1/result.json" "$RECORD/$1/result.json" || publish_training "$1" "${first:-0}" "$start"
  evaluate "$1"
}
for e in $EXPERIMENTS; do  # the next one starts as soon as either core is free
  [[ -n ${PENDING[$e]} ]] || continue
  while (($(jobs -pr | wc -l) >= ${JOBS:-2})); do wait -n || true; done  # a failed one has said why; the others go on
  campaign "$e" &
done
wait
# The expert's row, once per storage: the suite's cells and seeds, as the policies are evaluated.
if [[ " $EXPERIMENTS " == *" suite_"* ]] && (($(ls "$RECORD/$EXPERT"/sim_evaluation/*.parquet 2>/dev/null | wc -l) < 3)) && ! late; then
  echo "== evaluate $EXPERT"
  $PY -m dexbev.sim.expert_success tasks=[lift,stack,pick_place] robots=[panda,ur5e] n_episodes=50 seed=1000 \
    conditions=[official,camera+layout,camera+layout+mount] out="$STORAGE/results/$EXPERT.jsonl" \
    results="$STORAGE/results" experiment=$EXPERT >"$LOGS/eval_$EXPERT.log" 2>&1
  mkdir -p "$RECORD/$EXPERT/sim_evaluation" && cp "$STORAGE/results/sim_evaluation/${EXPERT}__"*.parquet "$RECORD/$EXPERT/sim_evaluation/"
  db .venv/bin/dagster asset materialize -m workflows.definitions --select results_db >>"$LOGS/results_db.log" 2>&1
fi
db $PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'suite_%' --summary --failures \
  --conditions official,camera+layout,camera+layout+mount --targets conf/targets/suite.yaml
db $PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'result_%' --failures
db $PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'probe_%' --failures
db $PY -m dexbev.results "$STORAGE/results/results.duckdb" --like 'official_%' --failures
