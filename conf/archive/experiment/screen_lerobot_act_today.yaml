# @package _global_
# The CPU user's screen (issue 38 §3, docs/baselines.md), its reference: today's committed one-hour ACT row
# (checkpoints/result_lerobot_act), restored, not trained, and evaluated on the tuning seeds 5000+ (never reported)
# like the screen's variants:
#   CELLS="official camera+layout" RECORD=outputs/screen scripts/result_runs.sh outputs/result \
#       screen_lerobot_act_today screen_lerobot_act_cpu screen_lerobot_act_cpu_lr
defaults:
  - /experiment/result_lerobot_act
  - _self_

name: screen_lerobot_act_today
restore_from: checkpoints/result_lerobot_act
eval:
  seed: 5000
  episodes: 30
