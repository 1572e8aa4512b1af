# @package _global_
# A single-change probe of result_dexbev (issue 10, docs/results.md "Run 6"): Dex-BEV without wrist-camera view
# tokens, so its view tokens are the third-person camera's (with 3D positional embeddings). Its BEV is the dataset
# cache's, which every RGB-D camera builds, the wrist camera included (run 6's text said otherwise; docs/results.md,
# run 9). The partner of probe_ablation_no_wrist, which falls to ~10% under camera+layout.
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=2 .venv/bin/python -m dexbev.train probe_dexbev_no_wrist
#   .venv/bin/python -m workflows.demo --experiment probe_dexbev_no_wrist --storage outputs/result
defaults:
  - /experiment/result_dexbev
  - override /train@train: result_6000_steps   # the recipe it was trained with (conf/train/result_6000_steps.yaml)
  - _self_

name: probe_dexbev_no_wrist
model:
  draw_robot: false                          # trained before the drawn robot was dexbev's default
  cameras: [agentview]
