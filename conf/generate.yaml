# `python -m dexbev.sim.generate`: scripted-expert demos written as a LeRobot v3.0 dataset.
defaults:
  - robot: panda               # conf/robot/<name>.yaml; `robot=ur5e` picks another
  - _self_

task: lift
condition: official            # official | camera | layout | camera+layout
n_episodes: 20
seed: 0
image_size: null               # [height, width]; null takes the benchmark's (128 x 128)
out_dir: outputs/datasets
repo_id: null                  # null: dexbev/<task>_<robot>_<condition>
keep_failed: false             # keep only successful demos
max_attempts_per_episode: 2    # give up after n_episodes * this many seeds
overwrite: false
workers: 1                     # episodes generated in this many processes (the dataset does not depend on it)
render_meshes: light           # light: decimated meshes for drawing (docs/performance.md) | full: the model's own
writer: dexbev                 # dexbev: whole episodes at once | lerobot: add_frame/save_episode (the same values; benchmarks/generate.py times both)
