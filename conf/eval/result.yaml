# Evaluation of the result experiments: 50 episodes per robot and condition, on seeds 1000.. (the demos
# used seeds below 1000), both robots in the BEV frame of their 100-demo dataset.
task: lift
episodes: 50
seed: 1000
replan_steps: 8
workers: 2
control: {rate: 0.1, lag_m: 0.01, grip_margin: 0.1}
robots:
  panda: sim_lift_panda_100
  ur5e: sim_lift_ur5e_100
