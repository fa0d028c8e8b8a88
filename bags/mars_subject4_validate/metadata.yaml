rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 3491000000000
  files:
  - duration:
      nanoseconds: 3491000000000
    message_count: 3072
    path: mars_subject4_validate.mcap
    starting_time:
      nanoseconds_since_epoch: 1600000000000000000
  message_count: 3072
  relative_file_paths:
  - mars_subject4_validate.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1600000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1536
    topic_metadata:
      name: /radar/points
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
      type: sensor_msgs/msg/PointCloud2
      type_description_hash: 
        RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5
  - message_count: 1536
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
