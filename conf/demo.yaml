# `make demo` (python -m dexbev.tabletop_demo): a MuJoCo table-top scene seen by 3 cameras, lifted to 3D
# and rasterised into one BEV image. Override any key, e.g. `make demo ARGS="width=320 height=240"`.
defaults:
  - bev: default
  - _self_

out_dir: outputs/demo
width: 640
height: 480
fovy_deg: 58.0
# Third-person cameras around the table, as (azimuth deg, elevation deg, distance m) looking at
# the table-top centre.
cameras:
  front: [0.0, 45.0, 1.3]
  left: [125.0, 55.0, 1.2]
  right: [-120.0, 35.0, 1.5]
