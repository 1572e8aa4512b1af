# @package _global_
# LeRobot's Diffusion Policy cut the way a CPU user would, with LeRobot's own options (issue 38 §3; docs/baselines.md
# has the screen that chose it): 64² images and batch 32 instead of 8 (the U-Net's width barely changes the cost and
# stays). Screened as screen_lerobot_diffusion_cpu on Lift's tuning seeds 5000+, one CPU hour each. An experiment
# adds it after its model and train groups.
model:
  image_size: [64, 64]
train:
  batch_size: 32
