# Parameters of the smoke graph (adc_test_pattern -> adc_monitor).
# Ranges and descriptions: `ros2 param describe <node> <name>` or README.
adc_test_pattern:
  ros__parameters:
    radar_cfg: ""              # empty: the package's config/awr1843_pose.cfg
    target_range_m: 2.0        # [0.1, 50.0] m
    target_velocity_m_s: 0.0   # [-20, 20] m/s
    noise_std: 10.0            # [0, 10000] ADC counts
    frame_rate_hz: 30.003      # [0.1, 1000]; the .cfg's frame rate by default
    frame_id: radar_link
adc_monitor:
  ros__parameters:
    report_period_s: 1.0       # [0.1, 60] s
    snapshot_png: ""           # '' = no snapshot; else a PNG of the latest cloud with estimated and true skeletons
    snapshot_period_s: 5.0     # [0.5, 3600] s
    people: false              # also follow /radar/skeletons and score the people against the truth
