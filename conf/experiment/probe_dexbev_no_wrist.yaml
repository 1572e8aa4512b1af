# @package _global_
# A single-change probe of result_dexbev (issue 10, docs/results.md "Run 6"): Dex-BEV without its wrist camera,
# so its views are the third-person camera (with 3D positional embeddings) and the BEV built from it. The partner
# of probe_ablation_no_wrist, which falls to ~10% under camera+layout: the direct test of whether the 3D inputs
# hold up where the 2D ablation's only view moves.
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=2 .venv/bin/python -m dexbev.train probe_dexbev_no_wrist
#   .venv/bin/python -m workflows.demo --experiment probe_dexbev_no_wrist --storage outputs/result
defaults:
  - /experiment/result_dexbev
  - _self_

name: probe_dexbev_no_wrist
model:
  cameras: [agentview]
