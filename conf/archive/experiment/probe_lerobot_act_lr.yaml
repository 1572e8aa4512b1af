# @package _global_
# A single-change probe of result_lerobot_act (issue 20 §1, docs/results.md): LeRobot's ACT at a learning rate of
# 1e-4 for the transformer and the backbone, instead of its 1e-5. LeRobot's default is a fine-tuning rate for an
# ImageNet ResNet-18; here the backbone starts from scratch (nothing is downloaded), and at 1e-5 one CPU hour left
# every Lift episode a missed reach. Screened on tuning seeds 5000+ (never reported), as DexBEV's settings were:
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_lerobot_act_lr
#   .venv/bin/dagster asset materialize -m workflows.definitions --select sim_evaluation/probe_lerobot_act_lr \
#       --partition official
defaults:
  - /experiment/result_lerobot_act
  - _self_

name: probe_lerobot_act_lr
model:
  policy:
    optimizer_lr: 1.0e-4
    optimizer_lr_backbone: 1.0e-4
eval:
  seed: 5000
  episodes: 30
