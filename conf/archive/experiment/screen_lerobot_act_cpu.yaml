# @package _global_
# The CPU user's screen (issue 38 §3, docs/baselines.md): ACT with LeRobot's own options cut the way a CPU user
# would, each from benchmarks/lerobot_cost.py's table (1.82x cheaper per sample together): 64² images, 2 encoder
# layers instead of 4, batch 32 instead of 8. Everything else, the learning rate included, is result_lerobot_act's:
# the same hour of one core, evaluated on the tuning seeds 5000+ (screen_lerobot_act_today says how to run it).
defaults:
  - /experiment/result_lerobot_act
  - _self_

name: screen_lerobot_act_cpu
model:
  image_size: [64, 64]
  policy:
    n_encoder_layers: 2
train:
  batch_size: 32
eval:
  seed: 5000
  episodes: 30
