"""The sample bags in bags/ read back and match the data they were made from."""
from __future__ import annotations

import numpy as np

from radarpose_ros.bags import read_messages
from radarpose_ros.dataset import cloud_from_message
from radarpose_ros.mars import read_pair

from conftest import REPO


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
