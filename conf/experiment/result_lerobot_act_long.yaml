# @package _global_
# The longer row on the CPU (issue 38 §3): result_lerobot_act (LeRobot's ACT on the Lift result demos) cut the way a
# CPU user would (templates/lerobot_act_cpu.yaml, the screen's choice) and trained on both cores (torchrun, two
# processes) for as long as one session allows after its data: 6,000 steps of 32, about 3.5 CPU-hours (2.0-2.2
# CPU-s a step, timed beside other work) and 2 h of a 2-core machine, 12 passes over the demos, where the one-hour
# row made 0.8. Its resume states (~200 MB) are not committed, so it must finish on the machine that starts it.
# Evaluated on the Lift grid, beside the equal-budget row.
#   STOP_AT=... scripts/result_runs.sh outputs/result result_lerobot_act_long
defaults:
  - /experiment/result_lerobot_act
  - /experiment/templates/lerobot_act_cpu
  - _self_

name: result_lerobot_act_long
train:
  steps: 6000
  max_minutes: null        # the schedule is the steps (a CPU-time budget is refused under torchrun)
  nproc_per_node: 2
