# @package _global_
# The longer row on the CPU (issue 38 §3): result_lerobot_diffusion (LeRobot's Diffusion Policy on the Lift result
# demos) cut the way a CPU user would (templates/lerobot_diffusion_cpu.yaml, the screen's choice) and trained on both
# cores (torchrun, two processes) for as long as one session allows after its data: 5,000 steps of 32, about 3.5
# CPU-hours (2.5 CPU-s a step in the screen) and 2 h of a 2-core machine, 10 passes over the demos, where the
# one-hour row made 0.6. Its resume states (~350 MB) are not committed, so it must finish on the machine that starts
# it; its evaluation (slow: 10 DDIM steps a chunk) may take the next session. Evaluated on the Lift grid, beside the
# equal-budget row.
#   STOP_AT=... scripts/result_runs.sh outputs/result result_lerobot_diffusion_long
defaults:
  - /experiment/result_lerobot_diffusion
  - /experiment/templates/lerobot_diffusion_cpu
  - _self_

name: result_lerobot_diffusion_long
train:
  steps: 5000
  max_minutes: null        # the schedule is the steps (a CPU-time budget is refused under torchrun)
  nproc_per_node: 2
