# Universal Robots UR5e with a Robotiq 2F-85 gripper, from robosuite 1.5.1.
name: ur5e
model:
  source: robosuite
  robots:
    - {robot: UR5e, gripper: Robotiq85Gripper}
base: {body: robot0_base}
arms:
  right:
    joints: [robot0_shoulder_pan_joint, robot0_shoulder_lift_joint, robot0_elbow_joint, robot0_wrist_1_joint, robot0_wrist_2_joint, robot0_wrist_3_joint]
    # The 2F-85 pads sit 11-19 mm behind robosuite's grip_site (closed-open); the TCP is moved onto them.
    tcp: {site: gripper0_right_grip_site, offset: [0.0, 0.0, -0.013]}
    # The 2F-85's linkage follows its driver joint, `q = ratio * q_driver + offset` per joint, fitted to robosuite's
    # Lift over a full open-close cycle (largest residual 0.007 rad); only the robot's surface reads `coupled`.
    gripper:
      joint: gripper0_right_finger_joint
      open: 0.0
      closed: 0.8
      coupled:
        gripper0_right_left_inner_finger_joint: [0.291, -0.254]
        gripper0_right_left_inner_knuckle_joint: [0.841, -0.181]
        gripper0_right_right_outer_knuckle_joint: [0.982, 0.0]
        gripper0_right_right_inner_finger_joint: [0.203, -0.257]
        gripper0_right_right_inner_knuckle_joint: [0.846, -0.181]
    home: [-0.47, -1.735, 2.48, -2.275, -1.59, -1.991]
