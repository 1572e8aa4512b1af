# @package _global_
# The CPU user's screen (issue 38 §3, docs/baselines.md), its reference: today's committed one-hour Diffusion Policy
# row (checkpoints/result_lerobot_diffusion), restored, not trained, and evaluated on the tuning seeds 5000+:
#   CELLS="official camera+layout" RECORD=outputs/screen scripts/result_runs.sh outputs/result \
#       screen_lerobot_diffusion_today screen_lerobot_diffusion_cpu
defaults:
  - /experiment/result_lerobot_diffusion
  - _self_

name: screen_lerobot_diffusion_today
restore_from: checkpoints/result_lerobot_diffusion
eval:
  seed: 5000
  episodes: 30
