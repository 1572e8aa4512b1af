# @package _global_
# `make demo`'s vision policy: the committed `result_dexbev` checkpoint (checkpoints/result_dexbev/, the Lift grid's
# Dex-BEV policy) evaluated through the same assets on 10 episodes per robot under
# `official` and `camera+layout`. `make demo` restores the checkpoint instead of training it (an hour of CPU), and
# reports the restore as the training run's materialisation, with the checkpoint's lineage.
defaults:
  - /experiment/result_dexbev
  - _self_

name: demo_dexbev
restore_from: checkpoints/result_dexbev       # the committed run this experiment evaluates (a repo-relative folder)
eval:
  episodes: 10                                # per robot and condition; seeds 1000..1009, a subset of the result's
