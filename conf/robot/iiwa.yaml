# KUKA LBR iiwa 14 with a Robotiq 2F-140 gripper, from robosuite 1.5.1.
name: iiwa
model:
  source: robosuite
  robots:
    - {robot: IIWA, gripper: Robotiq140Gripper}
base: {body: robot0_base}
arms:
  right:
    joints: [robot0_joint_1, robot0_joint_2, robot0_joint_3, robot0_joint_4, robot0_joint_5, robot0_joint_6, robot0_joint_7]
    # The 2F-140 pads sit ~30 mm behind robosuite's grip_site.
    tcp: {site: gripper0_right_grip_site, offset: [0.0, 0.0, -0.03]}
    gripper: {joint: gripper0_right_finger_joint, open: 0.0, closed: 0.7}
    home: [0.0, 0.65, 0.0, -1.89, 0.0, 0.6, 0.0]
