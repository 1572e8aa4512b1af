# @package _global_
# The CPU user's screen (issue 38 §3): screen_lerobot_act_cpu with the learning rate scaled with the batch, as a
# user moving from LeRobot's batch 8 to 32 would (linear scaling: 1e-5 -> 4e-5, the backbone's too). One change.
defaults:
  - /archive/experiment/screen_lerobot_act_cpu
  - _self_

name: screen_lerobot_act_cpu_lr
model:
  policy:
    optimizer_lr: 4.0e-5
    optimizer_lr_backbone: 4.0e-5
