# Kinova Gen3 (7 DoF) with a Robotiq 2F-85 gripper, from robosuite 1.5.1.
name: kinova3
model:
  source: robosuite
  robots:
    - {robot: Kinova3, gripper: Robotiq85Gripper}
base: {body: robot0_base}
arms:
  right:
    joints: [robot0_Actuator1, robot0_Actuator2, robot0_Actuator3, robot0_Actuator4, robot0_Actuator5, robot0_Actuator6, robot0_Actuator7]
    tcp: {site: gripper0_right_grip_site, offset: [0.0, 0.0, -0.013]}
    gripper: {joint: gripper0_right_finger_joint, open: 0.0, closed: 0.8}
    home: [0.0, 0.65, 0.0, 1.89, 0.0, 0.6, -1.570796]
