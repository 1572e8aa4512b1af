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
    gripper: {joint: gripper0_right_finger_joint, open: 0.0, closed: 0.8}
    home: [-0.47, -1.735, 2.48, -2.275, -1.59, -1.991]
