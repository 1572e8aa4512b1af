# LeRobot's baselines in the suite's table: lerobot.yaml's step, with the suite's one budget as each row's steps
# (conf/train/suite.yaml says how it is fixed), on both cores: two data-parallel processes split each step's batch.
defaults:
  - lerobot
  - _self_
steps: ???                 # each row's: the budget over its cost per step
max_minutes: null          # the budget is the steps
nproc_per_node: 2
