# Two Pandas side by side, as robosuite's two-arm tasks place them in the "parallel" configuration
# (bases 0.5 m apart along y, both facing +x). The base frame is the midpoint between the two bases.
name: panda_pair
model:
  source: robosuite
  robots:
    - {robot: Panda, gripper: PandaGripper, pos: [0.0, -0.25, 0.0]}
    - {robot: Panda, gripper: PandaGripper, pos: [0.0, 0.25, 0.0]}
base: {body: robot0_base, offset: [0.0, 0.25, 0.0]}
arms:
  left:
    joints: [robot1_joint1, robot1_joint2, robot1_joint3, robot1_joint4, robot1_joint5, robot1_joint6, robot1_joint7]
    tcp: {site: gripper1_right_grip_site, offset: [0.0, 0.0, 0.0]}
    gripper: {joint: gripper1_right_finger_joint1, open: 0.04, closed: 0.0}
    home: [0.0, 0.19635, 0.0, -2.61799, 0.0, 2.94159, 0.785398]
  right:
    joints: [robot0_joint1, robot0_joint2, robot0_joint3, robot0_joint4, robot0_joint5, robot0_joint6, robot0_joint7]
    tcp: {site: gripper0_right_grip_site, offset: [0.0, 0.0, 0.0]}
    gripper: {joint: gripper0_right_finger_joint1, open: 0.04, closed: 0.0}
    home: [0.0, 0.19635, 0.0, -2.61799, 0.0, 2.94159, 0.785398]
