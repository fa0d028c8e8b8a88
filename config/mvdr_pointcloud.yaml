# mvdr_pointcloud: /radar/detections -> /radar/points (thesis 4.5.6-4.5.7).
mvdr_pointcloud:
  ros__parameters:
    azimuth_min_deg: -70.0      # [-90, 0]
    azimuth_max_deg: 70.0       # [0, 90]
    azimuth_step_deg: 1.0       # [0.05, 10]
    elevation_limit_deg: 45.0   # [0, 90]
    diagonal_loading: 0.01      # [0, 10]
    forward_backward: true
    angle_selection: lobes      # lobes (K per lobe: people side by side keep theirs) | top_k (the study's K strongest) | peaks
    angles_per_detection: 10    # [1, 64], the study's K = 10
    peak_threshold_db: 6.0      # [0, 60] peaks: within this of the strongest
    lobe_threshold_db: 10.0     # [0, 60] lobes: within this of the strongest
    lobe_separation_deg: 10.0   # [1, 90] lobes: the strongest within this either side
    lobe_dip_db: 3.0            # [0, 60] lobes: two when the spectrum dips this far between them
    lobe_min_snr_db: 9.0        # [0, 100] lobes: weaker detections get the plain top K
    roi_x_min: 0.5              # region of interest, m (level, the floor at z = -1 whatever the mounting): the study's subspace
    roi_x_max: 4.0
    roi_y_min: -2.0             # lateral: the study's [-1, 2] made symmetric (people to the right too)
    roi_y_max: 2.0
    roi_z_min: -1.0
    roi_z_max: 2.0
    window_frames: 9            # [1, 100] frames superimposed (the study's 9)
    mounting_height_m: 1.0      # [0.1, 5] height of the radar above the floor, m
    mounting_pitch_deg: 0.0     # [-60, 60] boresight pitch, deg: positive up, negative down
