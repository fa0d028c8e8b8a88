"""range_doppler and mvdr_pointcloud as their own processes over DDS, fed by the test pattern."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import rclpy
from conftest import node_command
from diagnostic_msgs.msg import DiagnosticArray
from radarpose_msgs.msg import RadarDetections
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Header

from radarpose_ros.ros.conversions import array_from_pointcloud2, detections_from_msg, map_from_image
from radarpose_ros.ros.qos import SENSOR_QOS


def test_chain_from_raw_frames_to_points(ros_context):
    node = rclpy.create_node("chain_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    clouds, detections, images, diagnostics = [], [], [], {}
    node.create_subscription(PointCloud2, "/radar/points", clouds.append, SENSOR_QOS)
    node.create_subscription(RadarDetections, "/radar/detections", detections.append, SENSOR_QOS)
    node.create_subscription(Image, "/radar/range_doppler", images.append, SENSOR_QOS)

    def on_diagnostics(msg):
        for status in msg.status:
            diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    bad_publisher = node.create_publisher(RadarDetections, "/radar/detections", SENSOR_QOS)
    processes = [subprocess.Popen(node_command(module, *args)) for module, args in (
        ("radarpose_ros.nodes.range_doppler", ()),
        ("radarpose_ros.nodes.mvdr_pointcloud", ()),
        ("radarpose_ros.nodes.adc_test_pattern", ("-p", "target_range_m:=2.5")),
    )]
    try:
        assert spin_until(executor, lambda: len(clouds) >= 12 and detections and images, 60.0)
        bad = RadarDetections(header=Header(frame_id="radar_link"), range_bin=[1, 2], snapshots=9, channels=12)
        for _ in range(3):
            bad_publisher.publish(bad)
        assert spin_until(executor, lambda: int(diagnostics.get("mvdr_pointcloud: MVDR point cloud", {})
                                                .get("rejected", 0)) > 0, 20.0), diagnostics
        count = len(clouds)
        assert spin_until(executor, lambda: len(clouds) > count + 5, 20.0), "the node stopped after bad input"
    finally:
        for process in processes:
            process.send_signal(2)
        codes = [process.wait(20) for process in processes]
        node.destroy_node()
    assert codes == [0, 0, 0]
    points = array_from_pointcloud2(clouds[-1])
    assert len(points) > 0
    # The test pattern's target is on boresight at 2.5 m.
    strongest = points[np.argsort(points["intensity"])[-20:]]
    assert np.median(strongest["x"]) == pytest.approx(2.5, abs=0.1)
    assert abs(np.median(strongest["y"])) < 0.1 and abs(np.median(strongest["z"])) < 0.15
    det = detections_from_msg(detections[-1])
    assert det.snapshots.shape[1:] == (9, 12) and len(det) > 0
    assert abs(det.range_m[0] - 2.5) < 0.05
    image = map_from_image(images[-1])
    assert image.shape == (40, 144)  # Doppler FFT 37 -> 40, range FFT 142 -> 144
    assert np.unravel_index(np.argmax(image), image.shape)[1] == pytest.approx(2.5 / 0.0494, abs=1.5)
