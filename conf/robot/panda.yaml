# Franka Emika Panda with the Franka hand (parallel jaw), from robosuite 1.5.1.
name: panda
model:
  source: robosuite
  robots:
    - {robot: Panda, gripper: PandaGripper}
base: {body: robot0_base}
arms:
  right:
    joints: [robot0_joint1, robot0_joint2, robot0_joint3, robot0_joint4, robot0_joint5, robot0_joint6, robot0_joint7]
    # robosuite's grip_site lies between the finger pads (pad centres 3.6 mm behind it along z).
    tcp: {site: gripper0_right_grip_site, offset: [0.0, 0.0, 0.0]}
    # The second finger mirrors the first (measured in robosuite's Lift: ratio -1 to 1e-4); only the robot's
    # surface (the BEV robot layer and its camera masks) reads `coupled`.
    gripper:
      joint: gripper0_right_finger_joint1
      open: 0.04
      closed: 0.0
      coupled: {gripper0_right_finger_joint2: [-1.0, 0.0]}
    home: [0.0, 0.19635, 0.0, -2.61799, 0.0, 2.94159, 0.785398]
