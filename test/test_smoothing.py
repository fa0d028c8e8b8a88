"""Skeletons averaged over the stream: the arithmetic, its restarts, offline = live, and the node over DDS."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO
from ros_helpers import skeleton_listener, spin_until
from std_msgs.msg import Header

from radarpose_ros.core.pose.model import PoseModel
from radarpose_ros.core.pose.smoothing import SkeletonSmoother, resolve_weight, smooth_skeletons
from radarpose_ros.offline.mars import read_pair
from radarpose_ros.ros.conversions import array_from_skeleton, pointcloud2_from_array

MS = 1_000_000


def test_the_exponential_average_and_its_restarts():
    rng = np.random.default_rng(0)
    a, b, c = (rng.normal(size=(13, 3)).astype(np.float32) for _ in range(3))
    smoother = SkeletonSmoother(0.25, reset_gap_s=1.0)
    np.testing.assert_array_equal(smoother.push(0, a), a)  # the first estimate is taken as it is
    np.testing.assert_allclose(smoother.push(100 * MS, b), 0.25 * b + 0.75 * a, rtol=1e-6)
    np.testing.assert_allclose(smoother.push(200 * MS, c), 0.25 * c + 0.75 * (0.25 * b + 0.75 * a), rtol=1e-6)
    np.testing.assert_array_equal(smoother.push(1300 * MS, a), a)  # 1.1 s without a skeleton: start again
    np.testing.assert_array_equal(smoother.push(100 * MS, b), b)  # time went backwards (a replay restarted)
    none = SkeletonSmoother(1.0)
    assert all(np.array_equal(none.push(k * MS, x), x) for k, x in enumerate((a, b, c)))
    for weight in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match=r"in \(0, 1\]"):
            SkeletonSmoother(weight)
    assert resolve_weight(0.0, 0.6) == 0.6 and resolve_weight(0.3, 0.6) == 0.3  # 0: the model's own
    with pytest.raises(ValueError, match=r"in \(0, 1\]"):
        resolve_weight(1.5, 0.6)


def test_offline_smoothing_is_what_the_node_publishes():
    rng = np.random.default_rng(1)
    joints = rng.normal(size=(50, 13, 3)).astype(np.float32)
    stamps = np.cumsum(rng.choice([33, 33, 33, 2000], size=50)) * MS  # gaps now and then
    live = SkeletonSmoother(0.6)
    expected = np.stack([live.push(int(t), x) for t, x in zip(stamps, joints)])
    np.testing.assert_array_equal(smooth_skeletons(stamps, joints, 0.6), expected)
    np.testing.assert_array_equal(smooth_skeletons(stamps, joints, 1.0), joints)


def test_the_node_smooths_with_its_parameter(node_processes, ros_context, shared_data):
    """pose_inference with smoothing 0.5, in its own process: cloud A until a skeleton arrives, then cloud
    B. Each skeleton after the switch must be B's estimate plus 0.5^n of the difference to A's, n the
    B clouds the node received (best effort may lose some, never reorder them); after a 5 s pause the
    next skeleton is A's estimate alone."""
    _, clouds, _ = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                             shared_data / "mars" / "subject4_kinect_validate.csv")
    model_path = REPO / "config" / "models" / "pose_sim.onnx"
    model = PoseModel(model_path)
    assert model.metadata.window == 1
    cloud_a, cloud_b = clouds[200], clouds[900]
    pred_a, pred_b = model.predict(cloud_a), model.predict(cloud_b)
    assert np.linalg.norm(pred_a - pred_b, axis=1).mean() > 0.01
    node, executor, skeletons, publisher = skeleton_listener(ros_context, "smoothing_listener")
    process = node_processes.start("radarpose_ros.nodes.pose_inference", "-p", f"model:={model_path}",
                                   "-p", "smoothing:=0.5", "-p", "height_adaptation:=false")
    stamp = [0]

    def send(cloud) -> None:
        stamp[0] += 100 * MS
        header = Header(frame_id="radar_link")
        header.stamp.sec, header.stamp.nanosec = divmod(stamp[0], 1_000_000_000)
        publisher.publish(pointcloud2_from_array(cloud, header))

    def sent_until(cloud, count: int):
        return lambda: (send(cloud), len(skeletons) >= count)[1]

    def drain() -> None:  # what is still on its way arrives before the next phase
        spin_until(executor, lambda: False, 1.0)

    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/points") > 0, 30.0)
        assert spin_until(executor, sent_until(cloud_a, 1), 30.0)
        drain()
        switched = len(skeletons)
        assert spin_until(executor, sent_until(cloud_b, switched + 3), 30.0)
        drain()
        after_b = [array_from_skeleton(s)[0] for s in skeletons[switched:]]
        stamp[0] += 5000 * MS
        count = len(skeletons)
        assert spin_until(executor, sent_until(cloud_a, count + 1), 30.0)
        after_pause = array_from_skeleton(skeletons[count])[0]
    finally:
        code = node_processes.stop(process)
        node.destroy_node()
    assert code == 0
    difference = pred_a - pred_b
    for joints in after_b:
        share = float(np.sum((joints - pred_b) * difference) / np.sum(difference * difference))
        n = round(-np.log2(share)) if share > 0 else 0
        assert n >= 1, share
        np.testing.assert_allclose(joints, pred_b + 0.5 ** n * difference, atol=2e-5)
    np.testing.assert_allclose(after_pause, pred_a, atol=1e-6)
