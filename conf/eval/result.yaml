# Evaluation of the Lift result experiments: 50 episodes per robot and condition on the evaluation seeds
# (dexbev/protocol/seeds.py), both robots in the BEV frame of their 100-demo dataset. Defaults: dexbev.config.EvalConfig.
task: lift
episodes: 50
seed: 1000
replan_steps: 8
noise_scale: 0.5           # a lower sampling temperature than training's (1), chosen on tuning seeds
workers: 2
control: {rate: 0.1, lag_m: 0.01, grip_margin: 0.1}
robots:
  panda: sim_lift_panda_100
  ur5e: sim_lift_ur5e_100
