# gt_labeller: RealSense color + aligned depth + camera_info -> /ground_truth/skeleton (+ /markers).
# Calibration of the extrinsic: docs/camera.md.
gt_labeller:
  ros__parameters:
    model: ""                    # YOLOv8/YOLO11-pose ONNX export (required)
    color_topic: /camera/camera/color/image_raw
    depth_topic: /camera/camera/aligned_depth_to_color/image_raw
    camera_info_topic: /camera/camera/color/camera_info
    image_qos: reliable          # reliable | sensor_data
    depth_scale: 0.001           # [1e-6, 1] m per unit of a 16UC1 depth image (RealSense: 0.001)
    camera_to_radar_translation: [0.0, 0.0, 0.0]     # optical frame origin in radar_link, m
    camera_to_radar_rotation: [-0.5, 0.5, -0.5, 0.5]  # quaternion x, y, z, w: upright, looking along boresight
    max_slop_s: 0.03             # [0.001, 1] s
    score_threshold: 0.25        # [0, 1]
    min_keypoint_confidence: 0.3 # [0, 1]
    depth_window_px: 2           # [0, 20] half-size of the depth median window
    repair_ankles: true          # the study's repairs (thesis 4.6), each optional
    repair_wrists: true
    reject_implausible: true
    frame_id: radar_link
    max_people: 1               # [1, 16] people labelled per image (best score first), each with a track_id
    source: topics               # topics | pyrealsense2 (direct capture, when installed)
