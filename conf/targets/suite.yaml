# Issue 20 §5, "Dex-BEV ahead", on the multi-task suite's table (docs/results.md), checked from the results file:
#   python -m dexbev.results outputs/result/results/results.duckdb --targets conf/targets/suite.yaml
# A cell counts once its 50 episodes are in (conf/eval/suite.yaml).
episodes: 50
cells:
  lift: [panda, ur5e]
  stack: [panda, ur5e]
  pick_place: [panda, ur5e]
targets:
  - name: all cameras, at or above the best other model
    model: suite_dexbev
    rivals: [suite_ablation_2d, suite_lerobot_act, suite_lerobot_diffusion]
    condition: camera+layout
    lead_points: 0
  - name: all cameras, 20 points ahead with the wrist mount moved
    model: suite_dexbev
    rivals: [suite_ablation_2d, suite_lerobot_act, suite_lerobot_diffusion]
    condition: camera+layout+mount
    lead_points: 20
  - name: absolute, official
    model: suite_dexbev
    condition: official
    mean_pct: 85
  - name: absolute, camera+layout
    model: suite_dexbev
    condition: camera+layout
    mean_pct: 75
  - name: third-person camera only, 20 points ahead
    model: suite_dexbev_head
    rivals: [suite_ablation_2d_head]
    condition: camera+layout
    lead_points: 20
