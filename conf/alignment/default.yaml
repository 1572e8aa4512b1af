# Spatial alignment (paper §3.4): TCP by forward kinematics, every pose in the BEV frame, ICP
# refinement of static cameras against a reference camera, depth for views that lack it.
tcp:
  # Report the offset between FK and the dataset's own EE field (when it has one).
  compare_dataset_ee: true
  # Fail the episode when FK and the dataset's EE field disagree by more than this (m); null: only record it.
  max_offset_m: null
icp:
  enabled: true
  reference: null          # camera the others are registered to; null: the first static camera
  cameras: null            # cameras to refine; null: every other static camera with depth
  frames: [0]              # episode frames whose clouds are registered (fused)
  voxel_size: 0.004        # m; clouds are voxel-downsampled before ICP
  normal_radius: 0.02      # m; normals for point-to-plane
  max_distance: [0.06, 0.02, 0.006, 0.003]   # m; coarse-to-fine correspondence distances
  max_iterations: 60       # per level
  evaluate_distance: 0.006 # m; fitness and RMSE, before and after, are measured at this distance
  crop_to_roi: true        # register only points inside the BEV RoI (or the BEV square)
depth:
  # A view without depth gets it from: none (the policy uses its vertex spectrum), sim_replay
  # (replay the episode in MuJoCo and render; sim-born data only) or estimator (a learned model).
  missing: none
  estimator: null          # {class: module.Class, weights: /local/path, options: {}}; never downloads
  plausible_m: [0.01, 20.0]  # median depth outside this range is a unit error (e.g. mm as m)
