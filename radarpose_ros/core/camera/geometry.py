"""From image keypoints to 3D joints in radar_link, and the study's skeleton repairs. No ROS import.

- **Deprojection** (thesis equation 3.6), pinhole intrinsics from CameraInfo:
  ``X = (u - cx) Z / fx``, ``Y = (v - cy) Z / fy``, ``Z = depth``, in the camera's
  optical frame (x right, y down, z forward).
- **Depth lookup**: the median of the valid (non-zero) depth pixels in a small
  window around the keypoint; no valid pixel means the joint is missing
  (confidence 0). Depth images in millimetres (16UC1, scale 0.001) or metres.
- **Extrinsic**: the optical frame's pose in radar_link as a translation and a
  unit quaternion (x, y, z, w): ``p_radar = R p_optical + t``. A camera on its
  side or upside down is just another rotation.
- **Repairs** (thesis 4.6, each optional and flagged): a missing ankle from its
  hip and knee (the knee taken as the midpoint of hip and ankle); a missing
  wrist mirrored from the other across the body's mid-plane (the plane through
  the midpoints of the ankles, hips and shoulders, normal to the shoulder line);
  implausible skeletons (bone lengths, left/right order) rejected.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.pose.skeleton import JOINT_INDEX, NUM_JOINTS

J = JOINT_INDEX


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_k(cls, k, width: int, height: int) -> "Intrinsics":
        """From CameraInfo's row-major 3x3 K."""
        k = np.asarray(k, dtype=np.float64).reshape(3, 3)
        if k[0, 0] <= 0 or k[1, 1] <= 0:
            raise ValueError(f"camera intrinsics K has non-positive focal lengths ({k[0, 0]}, {k[1, 1]})")
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), int(width), int(height))

    def project(self, points: np.ndarray) -> np.ndarray:
        """[N, 3] optical-frame points -> [N, 2] pixel (u, v)."""
        points = np.asarray(points, dtype=np.float64)
        return np.stack([self.fx * points[:, 0] / points[:, 2] + self.cx,
                         self.fy * points[:, 1] / points[:, 2] + self.cy], axis=1)


def deproject(u: np.ndarray, v: np.ndarray, depth_m: np.ndarray, k: Intrinsics) -> np.ndarray:
    """[N, 3] optical-frame points of pixels (u, v) at depth Z (thesis equation 3.6)."""
    z = np.asarray(depth_m, dtype=np.float64)
    return np.stack([(np.asarray(u) - k.cx) * z / k.fx, (np.asarray(v) - k.cy) * z / k.fy, z], axis=1)


def depth_at(depth: np.ndarray, u: np.ndarray, v: np.ndarray, scale: float, half_window: int = 2) -> np.ndarray:
    """Robust depth (m) at each pixel: the median of the valid pixels in a (2h+1)^2 window; 0 when none.

    ``depth`` is the raw image (uint16 millimetres with scale 0.001, or float metres with scale 1);
    zero, NaN and non-finite pixels are invalid.
    """
    h, w = depth.shape
    out = np.zeros(len(u))
    for i, (x, y) in enumerate(zip(np.rint(u).astype(np.int64), np.rint(v).astype(np.int64))):
        if not (0 <= x < w and 0 <= y < h):
            continue
        patch = depth[max(0, y - half_window):y + half_window + 1, max(0, x - half_window):x + half_window + 1]
        values = patch.astype(np.float64).ravel() * scale
        values = values[np.isfinite(values) & (values > 0)]
        if values.size:
            out[i] = float(np.median(values))
    return out


def quaternion_matrix(q) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w); normalised first; ValueError for a zero quaternion."""
    x, y, z, w = np.asarray(q, dtype=np.float64)
    n = np.sqrt(x * x + y * y + z * z + w * w)
    if n < 1e-9:
        raise ValueError("the camera-to-radar rotation quaternion is zero")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


# An upright camera looking along the radar's boresight: optical z = radar x, optical x = -radar y,
# optical y = -radar z. As a quaternion (x, y, z, w):
OPTICAL_TO_RADAR_UPRIGHT = (-0.5, 0.5, -0.5, 0.5)


@dataclasses.dataclass(frozen=True)
class Extrinsic:
    """The camera optical frame's pose in radar_link."""

    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float, float] = OPTICAL_TO_RADAR_UPRIGHT

    def to_radar(self, optical: np.ndarray) -> np.ndarray:
        return np.asarray(optical) @ quaternion_matrix(self.rotation).T + np.asarray(self.translation)

    def to_optical(self, radar: np.ndarray) -> np.ndarray:
        return (np.asarray(radar) - np.asarray(self.translation)) @ quaternion_matrix(self.rotation)


def lift_keypoints(keypoints: np.ndarray, depth: np.ndarray, depth_scale: float, k: Intrinsics,
                   extrinsic: Extrinsic, min_confidence: float = 0.3, half_window: int = 2
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Study-13 keypoints [13, 3] (u, v, confidence) + depth image -> (joints [13, 3] in radar_link,
    confidence [13]); a joint with low keypoint confidence or no valid depth has confidence 0."""
    u, v, c = keypoints[:, 0], keypoints[:, 1], keypoints[:, 2]
    z = depth_at(depth, u, v, depth_scale, half_window)
    confidence = np.where((c >= min_confidence) & (z > 0), c, 0.0).astype(np.float32)
    joints = extrinsic.to_radar(deproject(u, v, z, k))
    joints[confidence == 0] = 0.0
    return joints, confidence


# --- repairs ------------------------------------------------------------------

# Plausible bone lengths of an adult, m (generous: keypoint noise, foreshortening of depth).
BONE_LIMITS = {
    ("left_shoulder", "right_shoulder"): (0.20, 0.60),
    ("left_hip", "right_hip"): (0.12, 0.50),
    ("right_shoulder", "right_elbow"): (0.15, 0.50), ("left_shoulder", "left_elbow"): (0.15, 0.50),
    ("right_elbow", "right_wrist"): (0.12, 0.45), ("left_elbow", "left_wrist"): (0.12, 0.45),
    ("right_hip", "right_knee"): (0.25, 0.65), ("left_hip", "left_knee"): (0.25, 0.65),
    ("right_knee", "right_ankle"): (0.25, 0.65), ("left_knee", "left_ankle"): (0.25, 0.65),
    ("right_shoulder", "right_hip"): (0.30, 0.80), ("left_shoulder", "left_hip"): (0.30, 0.80),
}


@dataclasses.dataclass
class RepairReport:
    ankles_rebuilt: list[str] = dataclasses.field(default_factory=list)
    wrists_mirrored: list[str] = dataclasses.field(default_factory=list)
    rejected: str = ""  # why the skeleton is implausible; '' = plausible


def rebuild_ankles(joints: np.ndarray, confidence: np.ndarray, report: RepairReport) -> None:
    """A missing ankle from its hip and knee: ankle = 2 knee - hip (the knee is their midpoint)."""
    for side in ("right", "left"):
        hip, knee, ankle = J[f"{side}_hip"], J[f"{side}_knee"], J[f"{side}_ankle"]
        if confidence[ankle] == 0 and confidence[hip] > 0 and confidence[knee] > 0:
            joints[ankle] = 2 * joints[knee] - joints[hip]
            confidence[ankle] = min(confidence[hip], confidence[knee]) * 0.5
            report.ankles_rebuilt.append(side)


def mirror_wrists(joints: np.ndarray, confidence: np.ndarray, report: RepairReport) -> None:
    """A missing wrist: the other wrist mirrored across the body's mid-plane."""
    pairs = [(J[f"right_{n}"], J[f"left_{n}"]) for n in ("shoulder", "hip", "ankle")]
    if any(confidence[a] == 0 or confidence[b] == 0 for a, b in pairs):
        return
    midpoints = np.array([(joints[a] + joints[b]) / 2 for a, b in pairs])
    normal = joints[J["left_shoulder"]] - joints[J["right_shoulder"]]
    norm = np.linalg.norm(normal)
    if norm < 1e-6:
        return
    normal /= norm
    origin = midpoints.mean(axis=0)
    for missing, present, side in ((J["left_wrist"], J["right_wrist"], "left"),
                                   (J["right_wrist"], J["left_wrist"], "right")):
        if confidence[missing] == 0 and confidence[present] > 0:
            offset = float((joints[present] - origin) @ normal)
            joints[missing] = joints[present] - 2 * offset * normal
            confidence[missing] = confidence[present] * 0.5
            report.wrists_mirrored.append(side)


def implausibility(joints: np.ndarray, confidence: np.ndarray, facing_radar: bool = True) -> str:
    """Why a skeleton is implausible ('' when it is not): a bone out of its length limits, or left and
    right swapped (for a person facing the radar, the left shoulder and hip are at smaller y, radar_link)."""
    for (a, b), (low, high) in BONE_LIMITS.items():
        if confidence[J[a]] > 0 and confidence[J[b]] > 0:
            length = float(np.linalg.norm(joints[J[a]] - joints[J[b]]))
            if not low <= length <= high:
                return f"bone {a}-{b} is {length:.2f} m (plausible {low}-{high} m)"
    if facing_radar:
        for part in ("shoulder", "hip"):
            right, left = J[f"right_{part}"], J[f"left_{part}"]
            if confidence[right] > 0 and confidence[left] > 0 and joints[left, 1] > joints[right, 1]:
                return f"left {part} is right of the right {part}: left and right swapped"
    return ""


def repair(joints: np.ndarray, confidence: np.ndarray, ankles: bool = True, wrists: bool = True,
           reject: bool = True) -> tuple[np.ndarray, np.ndarray, RepairReport]:
    """Apply the enabled repairs to copies; report what was done and whether the skeleton is rejected."""
    joints, confidence = np.array(joints, dtype=np.float64), np.array(confidence, dtype=np.float32)
    if joints.shape != (NUM_JOINTS, 3) or confidence.shape != (NUM_JOINTS,):
        raise ValueError("a skeleton is [13, 3] joints and [13] confidences")
    report = RepairReport()
    if ankles:
        rebuild_ankles(joints, confidence, report)
    if wrists:
        mirror_wrists(joints, confidence, report)
    if reject:
        report.rejected = implausibility(joints, confidence)
    return joints, confidence, report
