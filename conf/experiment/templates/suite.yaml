# @package _global_
# A row of the suite's table: trained on every dataset of the suite's cells (conf/eval/suite.yaml) within the suite's
# equal budget, two hours of one core, and evaluated in those cells. An experiment adds its model and train groups
# (before this template in its defaults) and its own overrides.
defaults:
  - /eval@eval: suite
  - _self_

datasets: ${datasets_of:${eval.tasks}}
automation: on_demand      # two hours of CPU: trained when asked
train:
  max_minutes: 120
