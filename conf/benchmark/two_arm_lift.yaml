# TwoArmLift (robosuite), two Pandas side by side ("parallel"): lift the pot by both handles.
task: two_arm_lift
env: TwoArmLift
env_kwargs: {env_configuration: parallel}
robots: [panda_pair]
instruction: "lift the pot with both hands"
objects: [pot]                 # privileged object poses recorded with each demo (<name>_pos, <name>_quat)
horizon: 300
control_freq: 20
third_person: agentview
wrist: [robot0_eye_in_hand, robot1_eye_in_hand]
image_size: [128, 128]
roi: {center: [0.0, 0.0, 0.8], size: [0.8, 0.8, 0.4]}
visibility: {min_points: 400, render_size: [64, 64], max_tries: 50}
camera_mutation: {azimuth_deg: 140, tilt_deg: 60, roll_deg: 60, distance_m: 1.0, min_distance_m: 0.5}
layout_mutation: {translation_m: 0.10, rotation_deg: 5.0}
# The wrist cameras' mounts on their hands, moved along / about each camera axis (the `mount` condition).
mount_mutation: {translation_m: 0.02, rotation_deg: 15.0}
success_hold_steps: 5
