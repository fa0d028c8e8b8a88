"""Our messages over real DDS: between processes and between nodes of one process."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import rclpy
from conftest import node_command
from diagnostic_msgs.msg import DiagnosticArray
from radarpose_msgs.msg import RadarFrame, Skeleton, SkeletonArray
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from radarpose_ros.core.dsp.pointcloud import CLOUD_DTYPE
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.graph.launcher import Launcher, NodeSpec
from radarpose_ros.ros.conversions import (
    array_from_pointcloud2,
    array_from_radar_frame,
    array_from_skeleton,
    pointcloud2_from_array,
    radar_config_from_frame,
    skeleton_from_array,
)
from radarpose_ros.ros.qos import RECORDER_QOS, RELIABLE_QOS, SENSOR_QOS


def test_radar_frames_cross_processes(ros_context):
    """adc_test_pattern in its own process -> RadarFrame over DDS -> decoded here."""
    node = rclpy.create_node("frame_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    frames: list[RadarFrame] = []
    node.create_subscription(RadarFrame, "/radar/adc", frames.append, SENSOR_QOS)
    process = subprocess.Popen(node_command("radarpose_ros.nodes.adc_test_pattern", "-p", "target_range_m:=3.0"))
    try:
        assert spin_until(executor, lambda: len(frames) >= 10, 30.0), f"got {len(frames)} frames"
    finally:
        process.terminate()
        process.wait(10)
        node.destroy_node()
    numbers = [f.frame_number for f in frames]
    assert numbers == sorted(numbers)
    frame = frames[-1]
    assert frame.header.frame_id == "radar_link" and frame.complete and frame.lost_bytes == 0
    config = radar_config_from_frame(frame)
    assert config.bytes_per_frame == 252_192
    cube = raw_to_cube(array_from_radar_frame(frame), config)
    profile = np.abs(np.fft.fft(cube, axis=-1)).sum(axis=(0, 1))
    assert np.argmax(profile) * config.range_resolution_m == pytest.approx(3.0, abs=config.range_resolution_m)


def test_launcher_runs_a_graph_and_nodes_report_diagnostics(ros_context):
    """Two node processes started by our launcher; the monitor's /diagnostics show the frames it decoded."""
    node = rclpy.create_node("diagnostics_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    seen: dict[str, dict[str, str]] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            seen[status.name] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    launcher = Launcher([
        NodeSpec("adc_test_pattern", "radarpose_ros.nodes.adc_test_pattern", {"target_range_m": 1.0}),
        NodeSpec("adc_monitor", "radarpose_ros.nodes.adc_monitor"),
    ], log=lambda _: None)
    launcher.start()
    try:
        def monitor_saw_frames() -> bool:
            launcher.poll()
            values = seen.get("adc_monitor: adc stream", {})
            return int(values.get("frames", 0)) >= 30 and "adc_test_pattern: test pattern" in seen

        assert spin_until(executor, monitor_saw_frames, 40.0), seen
    finally:
        codes = launcher.stop()
        node.destroy_node()
    assert codes == {"adc_test_pattern": 0, "adc_monitor": 0}, codes
    values = seen["adc_monitor: adc stream"]
    assert float(values["strongest_range_m"]) == pytest.approx(1.0, abs=0.06)
    assert values["lost_bytes"] == "0" and values["bad_frames"] == "0"
    assert "adc_test_pattern: test pattern" in seen


def test_skeletons_and_clouds_between_nodes(ros_context):
    """Skeleton (reliable) and PointCloud2 (sensor QoS) between two nodes, and a best-effort recorder."""
    talker = rclpy.create_node("talker", context=ros_context)
    listener = rclpy.create_node("listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(talker)
    executor.add_node(listener)
    skeletons: list[Skeleton] = []
    recorded: list[Skeleton] = []
    arrays: list[SkeletonArray] = []
    clouds: list[PointCloud2] = []
    listener.create_subscription(Skeleton, "/radar/skeleton", skeletons.append, RELIABLE_QOS)
    listener.create_subscription(Skeleton, "/radar/skeleton", recorded.append, RECORDER_QOS)
    listener.create_subscription(SkeletonArray, "/radar/skeletons", arrays.append, RELIABLE_QOS)
    listener.create_subscription(PointCloud2, "/radar/points", clouds.append, SENSOR_QOS)
    skeleton_pub = talker.create_publisher(Skeleton, "/radar/skeleton", RELIABLE_QOS)
    array_pub = talker.create_publisher(SkeletonArray, "/radar/skeletons", RELIABLE_QOS)
    cloud_pub = talker.create_publisher(PointCloud2, "/radar/points", SENSOR_QOS)

    joints = np.random.default_rng(1).normal(size=(13, 3))
    cloud = np.zeros(64, dtype=CLOUD_DTYPE)
    cloud["x"] = np.linspace(1, 3, 64)
    cloud["intensity"] = 20.0
    header = Header(frame_id="radar_link")

    def publish_and_check() -> bool:
        skeleton = skeleton_from_array(joints, header, score=0.9, pose_label="freeze")
        skeleton_pub.publish(skeleton)
        array_pub.publish(SkeletonArray(header=header, skeletons=[skeleton, skeleton]))
        cloud_pub.publish(pointcloud2_from_array(cloud, header))
        return bool(skeletons and recorded and arrays and clouds)

    try:
        assert spin_until(executor, publish_and_check, 20.0)
    finally:
        talker.destroy_node()
        listener.destroy_node()
    back, _ = array_from_skeleton(skeletons[0])
    np.testing.assert_allclose(back, joints)
    assert skeletons[0].pose_label == "freeze"
    assert len(arrays[0].skeletons) == 2
    np.testing.assert_array_equal(array_from_pointcloud2(clouds[0]), cloud)
