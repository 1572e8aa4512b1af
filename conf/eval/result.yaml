# Evaluation of the result experiments: 50 episodes per robot and condition, on seeds 1000.. (the demos
# used seeds below 1000), both robots in the BEV frame of their 100-demo dataset.
task: lift
episodes: 50
seed: 1000
replan_steps: 8
# The flow starts from half-scale noise (a lower sampling temperature; 1 = as trained, 0 = deterministic).
# Chosen on tuning seeds 5000-5059, never reported: result_dexbev and result_ablation_2d over 6 robot x condition
# cells, 1.0 / 0.5 / 0.0 gave 206 / 266 / 266 of 360 successes; 0.5 breaks the tie by its worst cell (docs/results.md, run 6).
noise_scale: 0.5
workers: 2
control: {rate: 0.1, lag_m: 0.01, grip_margin: 0.1}
robots:
  panda: sim_lift_panda_100
  ur5e: sim_lift_ur5e_100
