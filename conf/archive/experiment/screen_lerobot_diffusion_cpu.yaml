# @package _global_
# The CPU user's screen (issue 38 §3, docs/baselines.md): Diffusion Policy with LeRobot's own options cut the way a
# CPU user would, from benchmarks/lerobot_cost.py's table (1.65x cheaper per sample together): 64² images and
# batch 32 instead of 8. The U-Net's width barely matters (1.06x) and stays. Everything else is
# result_lerobot_diffusion's: the same hour of one core, evaluated on the tuning seeds 5000+.
defaults:
  - /experiment/result_lerobot_diffusion
  - _self_

name: screen_lerobot_diffusion_cpu
model:
  image_size: [64, 64]
train:
  batch_size: 32
eval:
  seed: 5000
  episodes: 30
