# @package _global_
# Template: a LIBERO-style LeRobot dataset (RGB only, 8-D state = EE position, axis-angle, 2 finger
# joints) with calibration files. Copy to conf/dataset/<name>.yaml, set `name` and the paths.
defaults:
  - /robot@robot: panda
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

name: libero_10
source:
  type: lerobot
  root: /data/lerobot/libero_10          # the folder holding meta/info.json (nothing is downloaded)
  fields:
    joint_positions: null                # this layout has no joint angles: the TCP comes from the EE pose
    tcp_pose: observation.state
    tcp_pose_slice: [0, 6]
    tcp_pose_format: xyz_axis_angle
    T_world_base: null
    action: action
  base_pose: null                        # identity: the state is in the robot base frame
  gripper: {feature: observation.state, index: 6, open: 0.04, closed: 0.0}   # the first finger joint, fully open / closed
  cameras:
    image: {rgb: observation.images.image}
    wrist_image: {rgb: observation.images.wrist_image}
cameras:
  image: {calibration: /data/calib/libero_agentview.yaml}              # K + T_world_cam
  wrist_image: {calibration: /data/calib/libero_wrist.yaml, mount: tcp}  # K + T_tcp_cam (hand-eye)
bev:
  frame: robot_base
  z_min: -0.3
alignment:
  depth: {missing: none}                 # RGB only: the policy uses vertex spectra
