# sim_ground_truth: /radar/adc (a simulated session) -> /ground_truth/skeleton (+ /ground_truth/skeleton/markers).
# The scene parameters must be those of the fake DCA1000 streaming the session.
sim_ground_truth:
  ros__parameters:
    scene_seed: 0            # [0, 2^31-1] the fake DCA1000's --scene-seed
    scene_duration_s: 20.0   # [0.1, 3600] the fake DCA1000's --scene-duration
    subjects: 1              # [0, 8] people in the scene
    poses: "star,arms_raised,left_arm_extension,right_arm_extension,freeze"
    motions: [""]            # clips the people follow (the fake DCA1000's --motion); [""] = none
    mount_height_m: 0.0      # [0, 5] the fake DCA1000's --mount-height; 0 = the default 1 m
    mount_pitch_deg: 0.0     # [-60, 60] its --mount-pitch
    crossing: false          # its --crossing (with motions: the people walk across, passing each other)
    randomise: false         # its --randomise
    stand_y_m: 0.0           # [-2, 2] its --stand-y (one person holding poses, to the side of boresight)
    motion_rate: 1.0         # [0.25, 4] its --motion-rate (with motions)
    motion_arms: [""]        # its --motion-arms (with motions); [""] = none
    motion_vary_deg: 0.0     # [0, 45] its --motion-vary (with motions)
    motion_turn_deg: 0.0     # [0, 180] its --motion-turn (with motions)
