# pose_inference: /radar/points -> /radar/skeleton (+ /radar/skeleton/markers).
pose_inference:
  ros__parameters:
    model: ""            # empty: the package's config/models/pose_sim.onnx
    providers: [cpu]     # in order of preference: cpu, cuda, tensorrt; unavailable ones fall back to cpu
    tensorrt_engine_cache: ""   # TensorRT provider: keep built engines here ('' = rebuild at every start)
    tensorrt_fp16: false        # TensorRT provider: FP16
    min_points: 10       # [1, 10000] clouds with fewer points give no skeleton
    smoothing: 0.0       # [0, 1] weight of the newest skeleton in an average over the stream (1: none); 0: the model's own
    height_adaptation: true  # scale skeletons to the height estimated over the stream when the model has a fit for it
    skeleton_from: cloud     # /radar/skeleton: cloud = the whole cloud's (one person); person = the tracked person with most points
    mounting_height_m: 1.0      # [0.1, 5] height of the radar above the floor, m
    mounting_pitch_deg: 0.0     # [-60, 60] boresight pitch, deg: positive up, negative down
    max_people: 4                # [0, 8] people tracked (/radar/skeletons, /radar/people); 0 = none
    people_min_points: 150       # [1, 100000] points a person candidate needs
    people_cluster_radius_m: 0.25  # [0.05, 2] points this close on the floor plane are one person
    people_min_height_m: 0.5     # [0, 3] height extent a person candidate needs
    people_moving_m_s: 0.4       # [0, 20] radial speed of a moving point: beyond one velocity bin of the .cfg
    people_min_micro_motion: 0.3  # [0, 2] phase incoherence of a still point that counts as moving (a person ~0.6-0.8)
    people_min_moving_points: 40  # [0, 100000] moving points that make a candidate's frame moving
    track_confirm_frames: 5      # [1, 100] frames before a new person is published
    track_confirm_moving_frames: 2  # [0, 100] of those, frames in which the new person moved (furniture never does)
    track_max_missed_frames: 30  # [0, 1000] frames a person may go unseen and keep its track_id
