# The BEV cache (training samples). Action chunks are sampled from the episode's splines at a fixed
# spacing of *normalised* time, so every chunk covers about the same geometric length.
chunk_steps: 16            # M actions per chunk
chunk_spacing_s: 0.1       # normalised seconds between chunk steps (1 cm at v_std = 0.10 m/s)
sample_spacing_s: null     # normalised seconds between samples; null: one sample per aligned frame
view_size: [128, 128]      # camera views are resized to [height, width]
views: true                # store camera views (RGB + float16 vertex map, or spectrum inputs)
workers: 2                 # episodes processed in parallel
