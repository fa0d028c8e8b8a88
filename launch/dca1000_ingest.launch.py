"""A live AWR1843 + DCA1000EVM on a real ROS 2 install: dca1000_ingest with config/dca1000_ingest.yaml.

    ros2 launch radarpose_ros dca1000_ingest.launch.py uart_port:=/dev/ttyACM0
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
    params = os.path.join(get_package_share_directory("radarpose_ros"), "config", "dca1000_ingest.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("uart_port", default_value="", description="AWR1843 CLI port ('' = do not configure)"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="dca1000_ingest", name="dca1000_ingest", output="screen",
             parameters=[params, {"uart_port": LaunchConfiguration("uart_port")}]),
    ])
