# Speed normalisation (paper Appendix B): dt = max(dL / v_std, dtheta / omega_std), max over arms.
#
# v_std = 0.10 m/s: a deliberate table-top teleoperation speed. Human and scripted demos of
#   quasi-static tasks move the TCP at 0.05-0.25 m/s; 0.10 m/s keeps the normalised timeline
#   close to real time for a typical demo, so action chunks keep a familiar horizon.
# omega_std = 0.5 rad/s (~29 deg/s): makes a 5.7 deg wrist turn cost as much time as 1 cm of
#   travel, which matches the ratio of rotation to translation in pick-and-place demos
#   (a 90 deg regrasp over ~15 cm of travel), so neither term dominates by default.
# eps = 0.01 s: a step is near-static when it moves less than 1 mm and 0.29 deg, below the
#   repeatability of the arms we target; in `drop` mode the displacement is measured from the
#   last kept frame, so slow creeps still count.
# static: keep | drop. `keep` preserves the original duration of pauses (a wait that matters
#   for the task, e.g. letting a liquid settle); `drop` removes them.
v_std: 0.10
omega_std: 0.5
eps: 0.01
static: keep
