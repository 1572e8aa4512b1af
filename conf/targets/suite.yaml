# "Dex-BEV ahead" on the multi-task suite's table (issue 38), checked from the results file:
#   python -m dexbev.results outputs/result/results/results.duckdb --targets conf/targets/suite.yaml
# The rivals are every other learned model of the table, the BEV-only Dex-BEV included; the privileged-state policy
# (suite_state) and the scripted expert read the simulator's object poses, so they are references, not rivals.
episodes: 50                 # a complete cell's episodes
cells: eval/suite            # the cells of conf/eval/suite.yaml (its tasks: task -> robot -> dataset)
targets:
  - name: all cameras, at or above the best other model
    model: suite_dexbev
    rivals: [suite_dexbev_bev, suite_ablation_2d, suite_lerobot_act, suite_lerobot_diffusion]
    condition: camera+layout
    lead_points: 0
  - name: all cameras, 20 points ahead with the wrist mount moved
    model: suite_dexbev
    rivals: [suite_dexbev_bev, suite_ablation_2d, suite_lerobot_act, suite_lerobot_diffusion]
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
