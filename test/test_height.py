"""Height adaptation (core.pose.height): the arithmetic, its restarts, offline = live, refusal of bad metadata, evaluate,
and the node over DDS with and without it."""
from __future__ import annotations

import numpy as np
import onnx
import pytest
from conftest import REPO
from ros_helpers import skeleton_listener, spin_until
from std_msgs.msg import Header

from radarpose_ros.core.pose.height import (
    ANKLES,
    HEAD,
    MAX_FACTOR,
    HeightAdaptation,
    HeightAdapter,
    adapt_heights,
    body_height,
    scale_about_ankles,
)
from radarpose_ros.core.pose.model import ModelError, PoseModel
from radarpose_ros.offline.evaluate import evaluate
from radarpose_ros.offline.mars import read_pair
from radarpose_ros.ros.conversions import array_from_skeleton, pointcloud2_from_array
from radarpose_ros.training.ensemble import combine, with_metadata_changes

MS = 1_000_000
SHIPPED = REPO / "config" / "models" / "pose_sim.onnx"


def standing(height: float, rng) -> np.ndarray:
    """A skeleton with its ankles at z = -0.9 m and its head ``height`` above them, the rest scattered."""
    joints = rng.uniform(-0.3, 0.3, size=(13, 3)).astype(np.float32)
    joints[:, 2] = rng.uniform(-0.9, -0.9 + height, size=13)
    joints[ANKLES, 2] = -0.9
    joints[HEAD, 2] = -0.9 + height
    return joints


def adapted_model(tmp_path, adaptation: dict, source=SHIPPED):
    """``source`` (the shipped pose_sim.onnx) with ``adaptation`` as its height adaptation (graph unchanged)."""
    path = tmp_path / "adapted.onnx"
    onnx.save(with_metadata_changes(onnx.load(source), height_adaptation=adaptation), path)
    return path


def test_the_running_mean_its_restarts_and_the_scaling():
    rng = np.random.default_rng(0)
    a = HeightAdaptation(intercept=-0.8, slope=1.5, alpha=0.25)
    adapter = HeightAdapter(a, reset_gap_s=1.0)
    assert adapter.factor == 1.0  # nothing seen yet
    heights = [1.5, 1.7, 1.6, 1.8, 1.4, 1.65]
    means = []
    mean = 0.0
    for k, h in enumerate(heights, start=1):
        mean += max(0.25, 1.0 / k) * (h - mean)  # a plain mean of the first 1 / alpha = 4, then weight 0.25
        means.append(mean)
        joints = standing(h, rng)
        out = adapter.push(k * 33 * MS, joints)
        factor = (-0.8 + 1.5 * mean) / mean
        assert adapter.factor == pytest.approx(factor, rel=1e-6)
        np.testing.assert_allclose(out, scale_about_ankles(joints, factor), rtol=1e-6)
        # every joint moved away from the ankles' midpoint by that factor, the midpoint itself stayed
        np.testing.assert_allclose(out[ANKLES].mean(axis=0), joints[ANKLES].mean(axis=0), atol=1e-6)
        assert body_height(out) == pytest.approx(factor * h, rel=1e-5)
    assert means[3] == pytest.approx(np.mean(heights[:4]))
    # 1.1 s without a skeleton: the mean starts again from the next one
    joints = standing(1.2, rng)
    adapter.push(6 * 33 * MS + 1100 * MS, joints)
    assert adapter.factor == pytest.approx((-0.8 + 1.5 * 1.2) / 1.2, rel=1e-6)
    # time going backwards (a replay restarted) too
    adapter.push(10 * MS, standing(1.9, rng))
    assert adapter.factor == pytest.approx(min((-0.8 + 1.5 * 1.9) / 1.9, MAX_FACTOR), rel=1e-6)
    # far outside any real body the factor is clipped, and a non-standing "height" is not scaled at all
    wild = HeightAdapter(HeightAdaptation(intercept=1.0, slope=1.0, alpha=1.0))
    wild.push(0, standing(1.0, rng))
    assert wild.factor == MAX_FACTOR
    lying = standing(0.1, rng)
    fresh = HeightAdapter(HeightAdaptation(intercept=1.0, slope=1.0, alpha=1.0))
    np.testing.assert_allclose(fresh.push(0, lying), lying, atol=1e-7)


def test_offline_adaptation_is_what_the_node_publishes():
    rng = np.random.default_rng(1)
    joints = np.stack([standing(h, rng) for h in rng.uniform(1.3, 1.9, size=60)])
    stamps = np.cumsum(rng.choice([33, 33, 33, 2000], size=60)) * MS  # gaps now and then
    adaptation = HeightAdaptation(-1.0, 1.7, 0.05)
    live = HeightAdapter(adaptation)
    expected = np.stack([live.push(int(t), x) for t, x in zip(stamps, joints)])
    np.testing.assert_array_equal(adapt_heights(stamps, joints, adaptation), expected)
    np.testing.assert_array_equal(adapt_heights(stamps, joints, None), joints)


@pytest.mark.parametrize("values, message", [
    ({"intercept": 0.1, "slope": -1.0, "alpha": 0.1}, "slope"),
    ({"intercept": 0.1, "slope": 1.5, "alpha": 0.0}, "alpha"),
    ({"intercept": 0.1, "slope": 1.5}, "intercept, slope and alpha"),
])
def test_a_model_with_a_bad_height_adaptation_is_refused(tmp_path, values, message):
    path = adapted_model(tmp_path, values)
    with pytest.raises(ModelError, match=rf"adapted.onnx: unusable height adaptation.*{message}"):
        PoseModel(path)
    with pytest.raises(ValueError, match=message):
        HeightAdaptation.from_dict(values)


def test_evaluate_applies_the_models_adaptation_unless_told_not_to(tmp_path):
    """On the sample simulated bag: with a fit that stretches every height by a known amount the scored
    skeletons change, and switching it off gives the plain model's figures exactly."""
    bag = REPO / "bags" / "sim_study_poses"
    path = adapted_model(tmp_path, {"intercept": 0.0, "slope": 1.1, "alpha": 0.05})
    plain = evaluate(bag, SHIPPED, progress=False, workers=1, height_adaptation=False)
    off = evaluate(bag, path, progress=False, workers=1, height_adaptation=False)
    on = evaluate(bag, path, progress=False, workers=1)
    assert off["mpjpe_m"] == plain["mpjpe_m"] and off["height_adaptation"] is None
    assert on["height_adaptation"]["slope"] == 1.1
    assert on["mpjpe_m"] != plain["mpjpe_m"]


def test_the_node_scales_skeletons_with_the_models_fit(node_processes, ros_context, shared_data, tmp_path):
    """pose_inference in its own process, one cloud sent again and again: the running mean of a constant
    height is that height, so every skeleton must be the network's estimate scaled by the fit's factor
    (whatever best effort loses); with height_adaptation:=false, the estimate itself."""
    _, clouds, _ = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                             shared_data / "mars" / "subject4_kinect_validate.csv")
    cloud = clouds[200]
    adaptation = HeightAdaptation(intercept=0.0, slope=1.1, alpha=0.05)
    path = adapted_model(tmp_path, adaptation.to_dict())
    predicted = PoseModel(SHIPPED).predict(cloud)
    factor = 1.1  # (0 + 1.1 h) / h
    expected = {"true": scale_about_ankles(predicted, factor), "false": predicted}
    for setting, want in expected.items():
        node, executor, skeletons, publisher = skeleton_listener(ros_context, "height_listener")
        process = node_processes.start("radarpose_ros.nodes.pose_inference", "-p", f"model:={path}",
                                       "-p", f"height_adaptation:={setting}")
        stamp = [0]

        def send() -> bool:
            stamp[0] += 100 * MS
            header = Header(frame_id="radar_link")
            header.stamp.sec, header.stamp.nanosec = divmod(stamp[0], 1_000_000_000)
            publisher.publish(pointcloud2_from_array(cloud, header))
            return len(skeletons) >= 3

        try:
            assert spin_until(executor, lambda: node.count_subscribers("/radar/points") > 0, 30.0)
            assert spin_until(executor, send, 30.0)
        finally:
            code = node_processes.stop(process)
        node.destroy_node()
        assert code == 0
        for skeleton in skeletons:
            np.testing.assert_allclose(array_from_skeleton(skeleton)[0], want, atol=2e-5)


def test_a_new_ensemble_does_not_inherit_a_fit(tmp_path):
    """The fit belongs to one model's predictions: averaging models (or adding a mirror image) drops it,
    while rewriting one model's metadata keeps it."""
    single_network = REPO / "config" / "models" / "pose_mars.onnx"  # (pose_sim.onnx is an ensemble already)
    path = adapted_model(tmp_path, {"intercept": -1.0, "slope": 1.7, "alpha": 0.005}, source=single_network)
    members = [onnx.load(path), onnx.load(path)]
    combined = tmp_path / "combined.onnx"
    onnx.save(combine(members), combined)
    assert PoseModel(combined).height_adaptation is None
    assert PoseModel(path).height_adaptation == HeightAdaptation(-1.0, 1.7, 0.005)
