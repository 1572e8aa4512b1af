# @package _global_
# Template: ROS 2 MCAP logs (one episode per file). Copy to conf/dataset/<name>.yaml.
defaults:
  - /robot@robot: ur5e
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

name: lab_ur5e_pick
source:
  type: mcap
  files: [/data/logs/pick_*.mcap]
  world_frame: world
  base_frame: base_link
  tolerance_s: 0.02                      # max |t_stream - t_joint_states| to pair messages
  time: header                           # header stamps, or `log` for MCAP log time
  task: "pick up the cube"               # when no /task channel exists
  topics:
    joint_states: /joint_states          # the reference stream
    gripper: null                        # null: from the gripper joint in joint_states
    task: /task                          # JSON {"task": "..."}
  cameras:
    front: {image: /front/color/image_raw, depth: /front/aligned_depth_to_color/image_raw, camera_info: /front/color/camera_info}
cameras:
  front: {depth_scale: 0.001}            # 16UC1 millimetres -> metres
bev:
  frame: roi_bottom_center
  roi: suggest                           # RANSAC table plane + what stands on it
