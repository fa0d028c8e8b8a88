"""The demo graph on a real ROS 2 install (what `radarpose demo` runs without `launch`).

    ros2 launch radarpose_ros demo.launch.py [providers:="[cuda, cpu]"] [model:=/path/to/model.onnx]
        [data_port:=4098 config_port:=4096]   # other ports: two demos side by side
"""
import sys

from launch.actions import DeclareLaunchArgument, ExecuteProcess, Shutdown, TimerAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

# One BLAS thread per node process: OpenBLAS workers spin and take cores from the other nodes
# (docs/benchmarks.md).
NODE_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

# A node that exits (fails, or is killed) ends the whole launch, as `radarpose demo` / `run` do.
STOP_ALL = [Shutdown(reason="a radarpose node exited")]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("model", default_value="", description="pose_inference's model ('' = the shipped default)"),
        DeclareLaunchArgument("providers", default_value="[cpu]",
                              description="pose_inference's onnxruntime providers in order, e.g. [tensorrt, cuda, cpu]"),
        DeclareLaunchArgument("data_port", default_value="4098", description="UDP port of the fake card's data stream"),
        DeclareLaunchArgument("config_port", default_value="4096", description="UDP port of the fake card's commands"),
        # The fake card through this Python (the `radarpose` script is not on PATH in a colcon install).
        ExecuteProcess(cmd=[sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", "127.0.0.1", "--bind-ip", "127.0.0.2",
                            "--source", "simulate", "--scene-seed", "1", "--scene-duration", "60",
                            "--data-port", LaunchConfiguration("data_port"), "--config-port", LaunchConfiguration("config_port")],
                       output="screen", on_exit=STOP_ALL),
        TimerAction(period=1.0, actions=[
            Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="dca1000_ingest", name="dca1000_ingest", output="screen",
                 parameters=[{"host_ip": "127.0.0.1", "dca_ip": "127.0.0.2", "dca_timeout_s": 3.0, "dca_connect_wait_s": 30.0,
                              "data_port": LaunchConfiguration("data_port"),
                              "config_port": LaunchConfiguration("config_port")}]),
        ]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="range_doppler", name="range_doppler", output="screen"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="mvdr_pointcloud", name="mvdr_pointcloud", output="screen"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="pose_inference", name="pose_inference", output="screen",
             parameters=[{"model": LaunchConfiguration("model"), "providers": LaunchConfiguration("providers")}]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="sim_ground_truth", name="sim_ground_truth", output="screen",
             parameters=[{"scene_seed": 1, "scene_duration_s": 60.0}]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, on_exit=STOP_ALL, executable="adc_monitor", name="adc_monitor", output="screen"),
    ])
