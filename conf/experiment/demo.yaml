# @package _global_
# The demo experiment: one policy on both sim datasets (two robots), evaluated in simulation under
# the four benchmark conditions. `make demo` runs it end to end within 10 minutes on 2 cores. Its policy
# is the privileged-state one (object pose + proprio; the same flow-matching head and controller as the
# vision policies), fine-tuned on the demo's own demos from checkpoints/run6/result_state.pt: that checkpoint
# is `python -m dexbev.train result_state` on the result's 100 demos per robot (checkpoints/README.md).
# A vision policy needs about an hour of CPU to train (conf/experiment/result_*.yaml).
defaults:
  - /model@model: state
  - /train@train: demo
  - _self_

name: demo
datasets: [sim_lift_panda, sim_lift_ur5e]    # the bev_cache partitions this experiment trains on
automation: eager                            # eager: retrain when a listed cache changes; on_demand: only when asked
eval:
  task: lift
  episodes: 10                               # per robot and condition
  seed: 1000                                 # evaluation seeds: 1000.. (dexbev/protocol/seeds.py)
  replan_steps: 8                            # control steps executed from each predicted chunk before replanning
  noise_scale: 1.0                           # the flow's starting noise as trained (conf/eval's lower temperature is for the result)
  workers: 2                                 # episodes run in this many processes (one per core)
  control:                                   # the ChunkTracker (dexbev/policies/control.py): how a chunk is followed
    rate: 0.1                                # normalised seconds of chunk per control step (2x v_std in real time)
    lag_m: 0.01                              # the reference slows down when the TCP lags it by more than this
    grip_margin: 0.1                         # close when the chunk's gripper state leads the measured one by this
  robots:                                    # robot -> the dataset whose BEV frame and grid it is evaluated in
    panda: sim_lift_panda
    ur5e: sim_lift_ur5e
