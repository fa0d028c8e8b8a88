"""The radar pipeline on a real ROS 2 install: dca1000_ingest -> range_doppler -> mvdr_pointcloud -> pose_inference.

    ros2 launch radarpose_ros pipeline.launch.py uart_port:=/dev/ttyACM0
    ros2 launch radarpose_ros pipeline.launch.py providers:="[tensorrt, cuda, cpu]" model:=/path/to/model.onnx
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
        DeclareLaunchArgument("uart_port", default_value="", description="AWR1843 CLI port ('' = do not configure)"),
        DeclareLaunchArgument("model", default_value="", description="pose_inference's model ('' = the shipped default)"),
        DeclareLaunchArgument("providers", default_value="[cpu]",
                              description="pose_inference's onnxruntime providers in order, e.g. [tensorrt, cuda, cpu]"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="dca1000_ingest", name="dca1000_ingest", output="screen",
             parameters=[os.path.join(config, "dca1000_ingest.yaml"), {"uart_port": LaunchConfiguration("uart_port")}]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="range_doppler", name="range_doppler", output="screen",
             parameters=[os.path.join(config, "range_doppler.yaml")]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="mvdr_pointcloud", name="mvdr_pointcloud", output="screen",
             parameters=[os.path.join(config, "mvdr_pointcloud.yaml")]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="pose_inference", name="pose_inference", output="screen",
             parameters=[os.path.join(config, "pose_inference.yaml"),
                         {"model": LaunchConfiguration("model"), "providers": LaunchConfiguration("providers")}]),
    ])
