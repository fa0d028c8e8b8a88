"""tools/cloud_on_body.py: the distance of points to the true bones, and a short run of the tool."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
from conftest import REPO, load_tool

from radarpose_ros.core.pose.skeleton import BONES, JOINT_INDEX


def _tool():
    return load_tool("cloud_on_body")


def test_bone_distances_are_those_to_segments():
    tool = _tool()
    joints = np.zeros((13, 3))
    for k in range(13):  # every joint far away but the right forearm's two
        joints[k] = (10.0 + k, 10.0, 10.0)
    elbow, wrist = JOINT_INDEX["right_elbow"], JOINT_INDEX["right_wrist"]
    joints[elbow], joints[wrist] = (2.0, 0.0, 1.0), (2.0, 0.3, 1.0)
    forearm = next(k for k, bone in enumerate(BONES) if set(bone) == {elbow, wrist})
    points = np.array([[2.0, 0.1, 1.0],    # on the bone
                       [2.2, 0.15, 1.0],   # 0.2 m off its middle
                       [2.0, 0.7, 1.0]])   # 0.4 m beyond the wrist
    d = tool.bone_distances(points, joints)[:, forearm]
    np.testing.assert_allclose(d, [0.0, 0.2, 0.4], atol=1e-12)


def test_legs_swapped_lifts_the_other_foot_and_points_on_the_true_legs_fit_them():
    tool = _tool()
    joints = np.zeros((13, 3))
    for name, (y, z) in {"right_hip": (-0.1, 0.9), "left_hip": (0.1, 0.9), "right_knee": (-0.15, 0.5),
                         "left_knee": (0.2, 0.7), "right_ankle": (-0.1, 0.05), "left_ankle": (-0.02, 0.45),
                         "head": (0.0, 1.7), "right_shoulder": (-0.2, 1.45), "left_shoulder": (0.2, 1.45),
                         "right_elbow": (-0.45, 1.4), "left_elbow": (0.45, 1.4), "right_wrist": (-0.7, 1.4),
                         "left_wrist": (0.7, 1.4)}.items():
        joints[JOINT_INDEX[name]] = (2.5, y, z)   # facing the radar, the left foot lifted to the right knee
    swapped = tool.legs_swapped(joints)
    j = JOINT_INDEX
    assert swapped[j["right_ankle"], 2] > 0.4 and swapped[j["left_ankle"], 2] < 0.1   # the right foot lifted
    np.testing.assert_allclose(swapped[j["right_ankle"]], joints[j["left_ankle"]] * (1, -1, 1), atol=1e-12)
    np.testing.assert_allclose(swapped[:7], joints[:7])                               # trunk and arms kept
    np.testing.assert_allclose(tool.legs_swapped(swapped), joints, atol=1e-12)
    t = np.linspace(0.0, 1.0, 20)[:, None]
    points = np.concatenate([joints[a] + t * (joints[b] - joints[a]) for a, b in
                             (("left_knee", "left_ankle"), ("right_knee", "right_ankle"))
                             for a, b in [(j[a], j[b])]])
    true, other = tool.leg_side_fit(points, joints)
    assert true < 1e-9 < other
    assert tool.leg_side_fit(joints[[j["head"]]] + (0.0, 0.0, 1.0), joints) is None  # no point near the legs


def test_the_tool_compares_parameter_sets_on_the_same_frames():
    result = subprocess.run([sys.executable, str(REPO / "tools" / "cloud_on_body.py"), "--motion", "procedural:spin",
                             "--seconds", "1.2", "--legs", "--set", "velocity_disambiguation=false",
                             "--set", "angles_per_detection=3"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if "on the body" in line]
    assert len(lines) == 2 and "angles_per_detection=3" in lines[1]
    shares = [float(re.search(r"within 15 cm +([\d.]+) %", line).group(1)) for line in lines]
    assert all(20.0 < share <= 100.0 for share in shares)  # a person's cloud lies on the person
    assert "shins' own points" in result.stdout
    bad = subprocess.run([sys.executable, str(REPO / "tools" / "cloud_on_body.py"), "--set", "no_such=1"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and "no_such" in bad.stderr and "Traceback" not in bad.stderr
