"""The demo graph on a real ROS 2 install (what `radarpose demo` runs without `launch`).

    ros2 launch radarpose_ros demo.launch.py
"""
from launch import LaunchDescription
from launch.actions import ExecuteProcess, TimerAction
from launch_ros.actions import Node


# One BLAS thread per node process: OpenBLAS workers spin and take cores from the other nodes
# (docs/benchmarks.md).
NODE_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def generate_launch_description():
    return LaunchDescription([
        ExecuteProcess(cmd=["radarpose", "fake-dca", "--host-ip", "127.0.0.1", "--bind-ip", "127.0.0.2",
                            "--source", "simulate", "--scene-seed", "1", "--scene-duration", "60"],
                       output="screen"),
        TimerAction(period=1.0, actions=[
            Node(package="radarpose_ros", additional_env=NODE_ENV, executable="dca1000_ingest", name="dca1000_ingest", output="screen",
                 parameters=[{"host_ip": "127.0.0.1", "dca_ip": "127.0.0.2", "dca_timeout_s": 3.0}]),
        ]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, executable="range_doppler", name="range_doppler", output="screen"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, executable="mvdr_pointcloud", name="mvdr_pointcloud", output="screen"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, executable="pose_inference", name="pose_inference", output="screen"),
        Node(package="radarpose_ros", additional_env=NODE_ENV, executable="sim_ground_truth", name="sim_ground_truth", output="screen",
             parameters=[{"scene_seed": 1, "scene_duration_s": 60.0}]),
        Node(package="radarpose_ros", additional_env=NODE_ENV, executable="adc_monitor", name="adc_monitor", output="screen"),
    ])
