# @package _global_
# LeRobot's ACT cut the way a CPU user would, with LeRobot's own options (issue 38 §3; docs/baselines.md has the
# screen that chose it): 64² images, 2 encoder layers instead of 4, batch 32 instead of 8, and the learning rate
# scaled with the batch (1e-5 -> 4e-5). Screened as screen_lerobot_act_cpu_lr on Lift's tuning seeds 5000+, one CPU
# hour each. An experiment adds it after its model and train groups.
model:
  image_size: [64, 64]
  policy:
    n_encoder_layers: 2
    optimizer_lr: 4.0e-5
    optimizer_lr_backbone: 4.0e-5
train:
  batch_size: 32
