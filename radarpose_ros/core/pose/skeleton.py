"""The study's 13-joint skeleton: names, order, bones. No ROS import.

The order is the one of ``radarpose_msgs/Skeleton`` (LAYOUT_STUDY13) and of
every (13, 3) joint array in this project: positions in metres, in
``radar_link`` (REP 103: x along boresight, y left, z up) unless a docstring
says otherwise.
"""
from __future__ import annotations

JOINT_NAMES: tuple[str, ...] = (
    "head",
    "right_shoulder",
    "left_shoulder",
    "right_elbow",
    "left_elbow",
    "right_wrist",
    "left_wrist",
    "right_hip",
    "left_hip",
    "right_knee",
    "left_knee",
    "right_ankle",
    "left_ankle",
)
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX = {name: index for index, name in enumerate(JOINT_NAMES)}
# The joint order of the mirror image (left and right swapped): mirrored[k] = joints[MIRRORED_JOINTS[k]].
MIRRORED_JOINTS: tuple[int, ...] = tuple(
    JOINT_INDEX[name.replace("left", "@").replace("right", "left").replace("@", "right")] for name in JOINT_NAMES)

LAYOUT_STUDY13 = 0

# Bones as (parent, child) joint index pairs, for drawing and bone-length checks.
BONES: tuple[tuple[int, int], ...] = tuple(
    (JOINT_INDEX[a], JOINT_INDEX[b])
    for a, b in (
        ("head", "right_shoulder"),
        ("head", "left_shoulder"),
        ("right_shoulder", "left_shoulder"),
        ("right_shoulder", "right_elbow"),
        ("right_elbow", "right_wrist"),
        ("left_shoulder", "left_elbow"),
        ("left_elbow", "left_wrist"),
        ("right_shoulder", "right_hip"),
        ("left_shoulder", "left_hip"),
        ("right_hip", "left_hip"),
        ("right_hip", "right_knee"),
        ("right_knee", "right_ankle"),
        ("left_hip", "left_knee"),
        ("left_knee", "left_ankle"),
    )
)
