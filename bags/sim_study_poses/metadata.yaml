rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 466620000
  files:
  - duration:
      nanoseconds: 466620000
    message_count: 30
    path: sim_study_poses.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 30
  relative_file_paths:
  - sim_study_poses.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 15
    topic_metadata:
      name: /radar/adc
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 5
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: best_effort
      serialization_format: cdr
      type: radarpose_msgs/msg/RadarFrame
      type_description_hash: 
        RIHS01_19a325468713b3ada15d7da8485b4d623236715dd5e313c31c9851c954c9f708
  - message_count: 15
    topic_metadata:
      name: /ground_truth/skeleton
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: radarpose_msgs/msg/Skeleton
      type_description_hash: 
        RIHS01_c89099931e743eea9e4552fede4f9423ff9b8ff782ff7f880240227eb4089fa9
  version: 9
