# pose_inference: /radar/points -> /radar/skeleton (+ /radar/skeleton/markers).
pose_inference:
  ros__parameters:
    model: ""            # empty: the package's config/models/pose_sim.onnx
    providers: [cpu]     # in order of preference: cpu, cuda, tensorrt; unavailable ones fall back to cpu
    min_points: 10       # [1, 10000] clouds with fewer points give no skeleton
    smoothing: 0.0       # [0, 1] weight of the newest skeleton in an average over the stream (1: none); 0: the model's own
    height_adaptation: true  # scale skeletons to the height estimated over the stream when the model has a fit for it
    mounting_height_m: 1.0      # [0.1, 5] height of the radar above the floor, m
    mounting_pitch_deg: 0.0     # [-60, 60] boresight pitch, deg: positive up, negative down
