"""The graph's topic names, defined once (the README's topic table lists their types and QoS). No ROS import."""
from __future__ import annotations


class Topic:
    """Every topic the nodes and the offline tools read or write."""

    ADC = "/radar/adc"  # radarpose_msgs/RadarFrame: one raw frame (dca1000_ingest, adc_test_pattern)
    DETECTIONS = "/radar/detections"  # radarpose_msgs/RadarDetections (range_doppler)
    RANGE_DOPPLER = "/radar/range_doppler"  # sensor_msgs/Image, dB (range_doppler, while listened to)
    POINTS = "/radar/points"  # sensor_msgs/PointCloud2 (mvdr_pointcloud)
    SKELETON = "/radar/skeleton"  # radarpose_msgs/Skeleton (pose_inference)
    SKELETON_MARKERS = "/radar/skeleton/markers"  # visualization_msgs/MarkerArray
    SKELETONS = "/radar/skeletons"  # radarpose_msgs/SkeletonArray: one per tracked person
    SKELETONS_MARKERS = "/radar/skeletons/markers"  # visualization_msgs/MarkerArray, a colour per track
    PEOPLE = "/radar/people"  # geometry_msgs/PoseArray: the tracked people on the floor plane
    TRUTH = "/ground_truth/skeleton"  # radarpose_msgs/Skeleton (gt_labeller, sim_ground_truth)
    TRUTH_MARKERS = "/ground_truth/skeleton/markers"  # visualization_msgs/MarkerArray
    DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray (every node)
    CAMERA_COLOR = "/camera/camera/color/image_raw"  # sensor_msgs/Image (realsense2_camera)
    CAMERA_INFO = "/camera/camera/color/camera_info"  # sensor_msgs/CameraInfo
    CAMERA_DEPTH = "/camera/camera/aligned_depth_to_color/image_raw"  # sensor_msgs/Image, aligned depth
