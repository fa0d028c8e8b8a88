"""The camera: its geometry and the YOLOv8-pose decoding of the ground-truth labeller. No ROS import."""
