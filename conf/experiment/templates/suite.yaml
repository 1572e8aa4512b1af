# @package _global_
# A row of the suite's table: trained on every dataset of the suite's cells (conf/eval/suite.yaml) within the suite's
# one budget (conf/train/suite.yaml, lerobot_suite.yaml: each row's steps), and evaluated in those cells. An
# experiment adds its model and train groups (before this template in its defaults) and its own overrides.
defaults:
  - /eval@eval: suite
  - _self_

datasets: ${datasets_of:${eval.tasks}}
automation: on_demand      # an hour or more of CPU: trained when asked
