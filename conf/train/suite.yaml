# Training of the suite's learned rows (conf/experiment/suite_*.yaml, issue 38): one budget for every model, fixed
# once as each row's steps from one timing, so every machine runs the same schedule. The budget, 160.8 CPU-min of
# one core, is what gives suite_dexbev 10 passes over the suite's 74,348 frames (23,234 steps of 32); each row's
# `train.steps` is that budget over its own cost per step, timed on the suite's data, three times in turn on a quiet
# machine (the median):
#   python -m dexbev.train.budget suite_dexbev suite_dexbev_bev suite_ablation_2d suite_dexbev_head \
#       suite_ablation_2d_head --passes 10 --reference suite_dexbev --steps 20,120 --repeats 3
# (the table: docs/results/2026-12-24_issue-38-suite-campaign.md). The recipe is the Lift result models'
# (result.yaml). Two data-parallel processes (both cores) split each step's batch of 32: the schedule is the one
# core's, in about half the wall clock, so a fresh machine builds the suite's data and trains a row in one session.
defaults:
  - result
  - _self_
steps: ???                 # each row's: the budget over its cost per step
nproc_per_node: 2
