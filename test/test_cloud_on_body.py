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
