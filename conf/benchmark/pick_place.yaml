# Pick and place (our CubeToPlate, dexbev/sim/tasks.py): put the red cube on the green plate, 20-28 cm away, so
# out of the wrist camera's view at grasp time. The perturbation protocol follows the paper's Appendix C.
task: pick_place
env: CubeToPlate
robots: [panda, ur5e, kinova3, iiwa]
instruction: "put the red cube on the green plate"
objects: [cube, plate]                 # privileged object poses recorded with each demo (<name>_pos, <name>_quat)
horizon: 320
control_freq: 20
# Cameras the observation carries: the third-person one is the one the `camera` condition mutates.
third_person: agentview
wrist: [robot0_eye_in_hand]
image_size: [128, 128]            # [height, width]
# The task's 3D region of interest in the world frame (table-top centre, size in metres), used by
# the visibility filter and, downstream, as the BEV RoI.
roi: {center: [0.0, 0.0, 0.8], size: [0.6, 0.6, 0.3]}
visibility: {min_points: 400, render_size: [64, 64], max_tries: 50}
camera_mutation: {azimuth_deg: 140, tilt_deg: 60, roll_deg: 60, distance_m: 1.0, min_distance_m: 0.5}
layout_mutation: {translation_m: 0.10, rotation_deg: 5.0}
# The wrist cameras' mounts on their hands, moved along / about each camera axis (the `mount` condition).
mount_mutation: {translation_m: 0.02, rotation_deg: 15.0}
success_hold_steps: 5             # the success condition must hold this many consecutive steps
