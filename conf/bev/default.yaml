# The BEV raster (paper Appendix B; conventions in docs/geometry.md): a 1.5 m square at 224 x 224 cells centred on the
# BEV origin, keeping the highest point per cell with heights in [z_min, z_max) metres.
# frame: robot_base | roi_bottom_center | table (the RoI's bottom centre moved onto the observed table plane;
# needs a configured roi and table_camera)
frame: roi_bottom_center
extent: 1.5
resolution: 224
z_min: -0.05
z_max: 1.0
# The table-top RoI in the world frame, {center: [x, y, z], size: [sx, sy, sz], yaw_deg}; its bottom
# face centre is the BEV origin for roi_bottom_center. `suggest` fits it from the data (RANSAC table
# plane, then the extent of what stands on it).
roi: suggest
fill: 0                     # hole filling: empty cells within this many cells of a point take the highest one
# The robot from its model (dexbev/data/robot_layer.py): its own pixels are left out of every depth camera's points,
# and its surface at the frame's joint state is drawn as the cache's `bev_robot` layer, the same under every camera.
# It needs joint positions: a dataset without them gets no robot layer (the cache index records `robot_layer`), and a
# policy trained on it reads the BEV without that channel.
robot_layer: true
robot_mask_margin_px: 1     # the robot's mask in each camera grows by this many pixels (edge pixels, calibration)
