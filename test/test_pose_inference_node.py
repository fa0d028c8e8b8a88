"""pose_inference over DDS in its own process, with the shipped MARS model."""
from __future__ import annotations

import subprocess

import numpy as np
from conftest import REPO, node_command
from ros_helpers import skeleton_listener, spin_until
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from radarpose_ros.offline.mars import read_pair
from radarpose_ros.ros.conversions import array_from_skeleton, pointcloud2_from_array
from radarpose_ros.ros.qos import RELIABLE_QOS


def test_skeletons_from_real_mars_clouds(node_processes, ros_context, shared_data):
    _, clouds, joints = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                                  shared_data / "mars" / "subject4_kinect_validate.csv")
    node, executor, skeletons, publisher = skeleton_listener(ros_context, "pose_listener")
    markers = []
    node.create_subscription(MarkerArray, "/radar/skeleton/markers", markers.append, RELIABLE_QOS)
    model = REPO / "config" / "models" / "pose_mars.onnx"  # MARS clouds: the MARS model
    process = node_processes.start("radarpose_ros.nodes.pose_inference", "-p", f"model:={model}")
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/points") > 0, 30.0)
        frame = 1000
        tiny = clouds[frame][:3]
        header = Header(frame_id="radar_link")

        def publish_and_wait() -> bool:
            publisher.publish(pointcloud2_from_array(tiny, header))  # too few points: no skeleton
            publisher.publish(pointcloud2_from_array(clouds[frame], header))
            return len(skeletons) >= 3 and bool(markers)

        assert spin_until(executor, publish_and_wait, 30.0)
    finally:
        code = node_processes.stop(process)
        node.destroy_node()
    assert code == 0
    predicted, confidence = array_from_skeleton(skeletons[-1])
    assert len(clouds[frame]) >= 10 and np.all(confidence > 0)
    # The shipped model puts the skeleton on the person (within 30 cm per joint on average).
    assert np.linalg.norm(predicted - joints[frame], axis=1).mean() < 0.3
    assert {m.type for m in markers[-1].markers} == {7, 5}  # SPHERE_LIST, LINE_LIST
    assert all(s.header.frame_id == "radar_link" for s in skeletons)


def test_a_wrong_model_is_one_clear_error(tmp_path):
    (tmp_path / "bad.onnx").write_text("nope")
    result = subprocess.run(node_command("radarpose_ros.nodes.pose_inference", "-p", f"model:={tmp_path}/bad.onnx"),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "[FATAL] pose model refused:" in result.stderr and "not a loadable ONNX model" in result.stderr
    assert "Traceback" not in result.stderr
    assert (REPO / "config" / "models" / "pose_mars.onnx").is_file()
