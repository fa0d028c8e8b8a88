"""The study's 13-joint skeleton: names, order, bones. No ROS import.

The order is the one of ``radarpose_msgs/Skeleton`` (LAYOUT_STUDY13) and of
every (13, 3) joint array in this project: positions in metres, in
``radar_link`` (REP 103: x along boresight, y left, z up) unless a docstring
says otherwise.
"""
from __future__ import annotations

from typing import Any

import numpy as np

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


def skeleton_fields(joints, confidence=None, score: float = 1.0, track_id: int = -1,
                    pose_label: str = "") -> dict[str, Any]:
    """The fields of a radarpose_msgs/Skeleton (any message class: rclpy's or rosbags') but the header, for
    joints [13, 3] in metres: ``joints`` as (x, y, z) tuples, ``confidence`` float32 [13] (None: all 1).
    ValueError on a shape that is not the layout's."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape != (NUM_JOINTS, 3):
        raise ValueError(f"joints must have shape ({NUM_JOINTS}, 3), got {joints.shape}")
    confidence = np.ones(NUM_JOINTS, dtype=np.float32) if confidence is None else np.asarray(confidence,
                                                                                             dtype=np.float32)
    if confidence.shape != (NUM_JOINTS,):
        raise ValueError(f"confidence must have shape ({NUM_JOINTS},), got {confidence.shape}")
    return {"layout": LAYOUT_STUDY13, "joints": [tuple(p) for p in joints.tolist()], "confidence": confidence,
            "score": float(score), "track_id": int(track_id), "pose_label": str(pose_label)}


def skeleton_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(joints [13, 3] float64 m, confidence [13] float32) of a LAYOUT_STUDY13 Skeleton of any message class.
    ValueError for another layout or other lengths."""
    if msg.layout != LAYOUT_STUDY13:
        raise ValueError(f"Skeleton layout {msg.layout} is not LAYOUT_STUDY13")
    if len(msg.joints) != NUM_JOINTS or len(msg.confidence) != NUM_JOINTS:
        raise ValueError(f"Skeleton has {len(msg.joints)} joints and {len(msg.confidence)} confidences; "
                         f"LAYOUT_STUDY13 needs {NUM_JOINTS}")
    joints = np.array([(p.x, p.y, p.z) for p in msg.joints], dtype=np.float64)
    return joints, np.asarray(msg.confidence, dtype=np.float32).copy()
