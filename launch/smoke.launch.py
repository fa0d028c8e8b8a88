"""Smoke graph on a real ROS 2 install: adc_test_pattern -> /radar/adc -> adc_monitor.

    ros2 launch radarpose_ros smoke.launch.py
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import Shutdown
from launch_ros.actions import Node

from launch import LaunchDescription

# One BLAS thread per node process: OpenBLAS workers spin and take cores from the other nodes
# (docs/benchmarks.md).
NODE_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

# A node that exits (fails, or is killed) ends the whole launch, as `radarpose demo` / `run` do.
STOP_ALL = [Shutdown(reason="a radarpose node exited")]


def generate_launch_description():
    params = os.path.join(get_package_share_directory("radarpose_ros"), "config", "smoke.yaml")
    return LaunchDescription([
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="adc_test_pattern", name="adc_test_pattern",
             parameters=[params], output="screen"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="adc_monitor", name="adc_monitor",
             parameters=[params], output="screen"),
    ])
