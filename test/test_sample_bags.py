"""The sample bags in bags/ read back and match the data they were made from."""
from __future__ import annotations

import numpy as np
from conftest import REPO

from radarpose_ros.offline.bags import read_messages
from radarpose_ros.offline.dataset import cloud_from_message
from radarpose_ros.offline.mars import read_pair


def test_mars_sample_bag_matches_its_csv(shared_data):
    _, clouds, joints = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                                  shared_data / "mars" / "subject4_kinect_validate.csv")
    points, skeletons = [], []
    for topic, _, msg in read_messages(REPO / "bags" / "mars_subject4_validate"):
        (points if topic == "/radar/points" else skeletons).append(msg)
    assert len(points) == len(skeletons) == len(clouds) == 1536
    for k in (0, 700, 1535):
        np.testing.assert_array_equal(cloud_from_message(points[k]), clouds[k])
        got = np.array([(p.x, p.y, p.z) for p in skeletons[k].joints])
        np.testing.assert_allclose(got, joints[k], atol=1e-6)
    assert (REPO / "bags" / "MARS_LICENSE").is_file()


def test_simulated_sample_bag_is_what_the_simulator_makes(study_cfg_path):
    """bags/sim_study_poses = `radarpose simulate --duration 0.5 --seed 1` (README in bags/)."""
    from radarpose_ros.core.radar.config import load_cfg
    from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene

    scene = SimulatedScene(load_cfg(study_cfg_path), SceneSpec(duration_s=0.5, seed=1))
    frames, truths = [], []
    for topic, _, msg in read_messages(REPO / "bags" / "sim_study_poses"):
        (frames if topic == "/radar/adc" else truths).append(msg)
    assert len(frames) == len(truths) == 15
    for frame, truth in zip(frames, truths):
        words, expected = scene.frame(frame.frame_number)
        # Within one count: BLAS may sum in another order on another machine or thread count.
        assert np.abs(np.asarray(frame.samples).astype(np.int32) - words).max() <= 1
        joints = np.array([(p.x, p.y, p.z) for p in truth.joints])
        np.testing.assert_allclose(joints, expected[0].joints, atol=1e-9)
        assert truth.pose_label == expected[0].pose_label and truth.track_id == 0
        assert truth.header.stamp == frame.header.stamp
