# mvdr_pointcloud: /radar/detections -> /radar/points (thesis 4.5.6-4.5.7).
mvdr_pointcloud:
  ros__parameters:
    azimuth_min_deg: -70.0      # [-90, 0]
    azimuth_max_deg: 70.0       # [0, 90]
    azimuth_step_deg: 1.0       # [0.05, 10]
    elevation_limit_deg: 45.0   # [0, 90]
    diagonal_loading: 0.01      # [0, 10]
    forward_backward: true
    angle_selection: top_k      # top_k (the study's K strongest) | peaks
    angles_per_detection: 10    # [1, 64], the study's K = 10
    peak_threshold_db: 6.0      # [0, 60]
    roi_x_min: 0.5              # region of interest, m (level, the floor at z = -1 whatever the mounting): the study's subspace
    roi_x_max: 4.0
    roi_y_min: -1.0
    roi_y_max: 2.0
    roi_z_min: -1.0
    roi_z_max: 2.0
    window_frames: 9            # [1, 100] frames superimposed (the study's 9)
    mounting_height_m: 1.0      # [0.1, 5] height of the radar above the floor, m
    mounting_pitch_deg: 0.0     # [-60, 60] boresight pitch, deg: positive up, negative down
