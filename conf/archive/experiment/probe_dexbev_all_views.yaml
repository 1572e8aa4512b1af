# @package _global_
# A single-change probe of result_dexbev (issue 19, docs/results.md "Run 9"): view tokens from both cameras again
# (run 6's result_dexbev had them), with today's TCP-frame embeddings and BEV. Run 9's grid: without the agentview
# tokens the UR5e's `official` fell from run 6's 92% to 72%, with most failures near misses. Screened on tuning seeds.
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_dexbev_all_views
defaults:
  - /experiment/result_dexbev
  - override /train@train: result_6000_steps   # the recipe it was trained with (conf/train/result_6000_steps.yaml)
  - _self_

name: probe_dexbev_all_views
model:
  draw_robot: false                          # trained before the drawn robot was dexbev's default
  cameras: [agentview, robot0_eye_in_hand]
train:
  # Trained beside a 2-worker evaluation on 2 cores, so about 2/3 of a core: 90 min of wall clock is the same hour of
  # CPU as result_dexbev's 60 (its 6000 steps took 41.5 min beside one other training).
  max_minutes: 90
