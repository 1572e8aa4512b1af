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
    task: /task                          # JSON {"task": "..."}
  joint_map:                             # model joint <- ur_robot_driver's name (its joint_states are in its own order)
    robot0_shoulder_pan_joint: shoulder_pan_joint
    robot0_shoulder_lift_joint: shoulder_lift_joint
    robot0_elbow_joint: elbow_joint
    robot0_wrist_1_joint: wrist_1_joint
    robot0_wrist_2_joint: wrist_2_joint
    robot0_wrist_3_joint: wrist_3_joint
  gripper:                               # a Robotiq 2F-85 on a topic of its own, as the finger gap in metres
    topic: /gripper/joint_states         # sensor_msgs/JointState, std_msgs/Float64, or JSON {"position": [...]}
    joint: finger_width                  # the entry of that message (or `index: 0`)
    open: 0.085                          # metres apart fully open ...
    closed: 0.0                          # ... and fully closed
  cameras:
    front: {image: /front/color/image_raw, depth: /front/aligned_depth_to_color/image_raw, camera_info: /front/color/camera_info}
cameras:
  front: {depth_scale: 0.001}            # 16UC1 millimetres -> metres
bev:
  frame: roi_bottom_center
  roi: suggest                           # RANSAC table plane + what stands on it
