"""Camera ground truth on a real ROS 2 install: gt_labeller with config/gt_labeller.yaml (run realsense2_camera
with align_depth.enable:=true beside it).

    ros2 launch radarpose_ros labelling.launch.py model:=/path/to/yolov8n-pose.onnx
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

# One BLAS thread per node process: OpenBLAS workers spin and take cores from the other nodes
# (docs/benchmarks.md).
NODE_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

# A node that exits (fails, or is killed) ends the whole launch, as `radarpose demo` / `run` do.
STOP_ALL = [Shutdown(reason="a radarpose node exited")]


def generate_launch_description():
    config = os.path.join(get_package_share_directory("radarpose_ros"), "config")
    return LaunchDescription([
        DeclareLaunchArgument("model", description="YOLOv8/YOLO11-pose ONNX export (docs/camera.md)"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="gt_labeller", name="gt_labeller", output="screen",
             parameters=[os.path.join(config, "gt_labeller.yaml"), {"model": LaunchConfiguration("model")}]),
    ])
