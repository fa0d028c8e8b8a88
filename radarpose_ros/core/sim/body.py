"""Simulated people: body sizes, poses, motion sequences, surface scatterers and ground truth. No ROS import.

A person is a kinematic skeleton (the study's 13 joints) dressed in surfaces:
an elliptic-cylinder torso, cylinders for upper arms, forearms, thighs and
shins, and spheres for the head and hands. The surfaces are sampled once per
subject (a fixed, jittered set of surface points in each segment's own
coordinates) and moved with the segments every frame, so that a scatterer is
the same patch of body from frame to frame and its velocity is the real
velocity of that patch.

Body frame: x forward (the way the person faces), y to the person's left, z
up, origin on the floor between the feet. Poses are absolute segment
directions, each given by two angles in degrees: ``abduction`` (0 = hanging
down, positive = away from the body's mid-plane, 90 = horizontal to the side,
180 = straight up) and ``flexion`` (rotation towards the front). Placing a
person in ``radar_link`` (REP 103: x along boresight, y left, z up, the radar
at the origin) is a position on the floor and a facing angle (``yaw`` of the
body's x axis; pi = facing the radar).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.pose.skeleton import JOINT_INDEX, NUM_JOINTS
from radarpose_ros.core.sim.fmcw import Scatterers

SEGMENTS = ("upper_arm_r", "forearm_r", "upper_arm_l", "forearm_l", "thigh_r", "shin_r", "thigh_l", "shin_l")


@dataclasses.dataclass(frozen=True)
class BodyShape:
    """Sizes of one person, m. ``average(height)`` uses anthropometric proportions of the stature."""

    height: float
    shoulder_width: float      # between the shoulder joints
    hip_width: float           # between the hip joints
    torso: float               # hip joints to shoulder joints, vertically
    upper_arm: float
    forearm: float             # elbow to wrist
    thigh: float
    shin: float                # knee to ankle
    ankle_height: float
    head_above_shoulders: float
    head_radius: float
    torso_half_width: float
    torso_half_depth: float
    upper_arm_radius: float
    forearm_radius: float
    thigh_radius: float
    shin_radius: float
    hand_radius: float

    @classmethod
    def average(cls, height: float = 1.75, girth: float = 1.0) -> "BodyShape":
        h = height
        return cls(height=h, shoulder_width=0.21 * h, hip_width=0.10 * h, torso=0.288 * h, upper_arm=0.186 * h,
                   forearm=0.146 * h, thigh=0.245 * h, shin=0.246 * h, ankle_height=0.039 * h,
                   head_above_shoulders=0.117 * h, head_radius=0.055 * h, torso_half_width=0.095 * h * girth,
                   torso_half_depth=0.06 * h * girth, upper_arm_radius=0.026 * h * girth,
                   forearm_radius=0.021 * h * girth, thigh_radius=0.04 * h * girth, shin_radius=0.028 * h * girth,
                   hand_radius=0.025 * h)

    @classmethod
    def random(cls, rng: np.random.Generator) -> "BodyShape":
        """A plausible adult: stature 1.50-1.95 m, girth and each length varied by a few per cent."""
        height = float(np.clip(rng.normal(1.72, 0.09), 1.50, 1.95))
        girth = float(np.clip(rng.normal(1.0, 0.1), 0.8, 1.3))
        base = dataclasses.asdict(cls.average(height, girth))
        for name in ("shoulder_width", "hip_width", "torso", "upper_arm", "forearm", "thigh", "shin"):
            base[name] *= float(np.clip(rng.normal(1.0, 0.04), 0.9, 1.1))
        return cls(**base)


@dataclasses.dataclass(frozen=True)
class Pose:
    """Absolute (abduction, flexion) in degrees of each segment in SEGMENTS order, shape [8, 2]."""

    angles: tuple[tuple[float, float], ...]

    @classmethod
    def of(cls, arm_r=(8, 0), arm_l=(8, 0), forearm_r=None, forearm_l=None, leg_r=(3, 0), leg_l=(3, 0),
           shin_r=None, shin_l=None) -> "Pose":
        """Each forearm/shin follows its upper segment (a straight limb) unless given."""
        return cls((arm_r, forearm_r or arm_r, arm_l, forearm_l or arm_l, leg_r, shin_r or leg_r, leg_l,
                    shin_l or leg_l))

    def array(self) -> np.ndarray:
        return np.asarray(self.angles, dtype=np.float64)


# The study's five poses (thesis 4.3), then more for variety and for unseen-pose tests.
POSES: dict[str, Pose] = {
    "star": Pose.of(arm_r=(130, 0), arm_l=(130, 0), leg_r=(18, 0), leg_l=(18, 0)),
    "arms_raised": Pose.of(arm_r=(172, 0), arm_l=(172, 0), leg_r=(4, 0), leg_l=(4, 0)),
    "left_arm_extension": Pose.of(arm_l=(90, 0), arm_r=(8, 0)),
    "right_arm_extension": Pose.of(arm_r=(90, 0), arm_l=(8, 0)),
    # Arms crossed in front of the chest, feet apart.
    "freeze": Pose.of(arm_r=(25, 35), forearm_r=(-75, 70), arm_l=(25, 35), forearm_l=(-75, 70),
                      leg_r=(12, 0), leg_l=(12, 0)),
    "neutral": Pose.of(),
    "t_pose": Pose.of(arm_r=(90, 0), arm_l=(90, 0)),
    "arms_forward": Pose.of(arm_r=(5, 90), arm_l=(5, 90)),
    "star_leg_raised": Pose.of(arm_r=(130, 0), arm_l=(130, 0), leg_r=(40, 0), leg_l=(10, 0)),
    "squat": Pose.of(arm_r=(5, 90), arm_l=(5, 90), leg_r=(10, 75), leg_l=(10, 75), shin_r=(5, -15),
                     shin_l=(5, -15)),
    # Seated: thighs level, shins down, hands on the lap (a chair is put under the person: core.sim.scene).
    "sit": Pose.of(arm_r=(8, 25), forearm_r=(5, 70), arm_l=(8, 25), forearm_l=(5, 70), leg_r=(6, 90),
                   leg_l=(6, 90), shin_r=(3, 0), shin_l=(3, 0)),
}
STUDY_POSES = ("star", "arms_raised", "left_arm_extension", "right_arm_extension", "freeze")
TRANSITION_LABEL = "transition"
# Not a preset: a new pose drawn within the joints' ranges (random_pose) every time it comes up.
RANDOM_POSE = "random"
POSE_NAMES = tuple(POSES) + (RANDOM_POSE,)

# Anatomical ranges, degrees (abduction, flexion as in Pose): shoulder, elbow bend, hip, knee bend.
SHOULDER_ABDUCTION = (0.0, 175.0)
SHOULDER_FLEXION = (-40.0, 150.0)
ELBOW_BEND = (0.0, 140.0)
HIP_ABDUCTION = (0.0, 35.0)
HIP_FLEXION = (-15.0, 80.0)
KNEE_BEND = (0.0, 90.0)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    """Angles [8, 2] (Pose's convention) of a standing pose drawn within the joints' ranges.

    Arms anywhere in their ranges, half of the time hanging near the body (the
    commonest posture, which the study's poses never show); legs mostly near
    straight, sometimes a knee lifted or a step out.
    """
    angles = np.zeros((8, 2))
    for upper, fore in ((0, 1), (2, 3)):
        if rng.random() < 0.5:
            angles[upper] = (rng.uniform(2, 25), rng.uniform(-15, 30))
        else:
            angles[upper] = (rng.uniform(*SHOULDER_ABDUCTION), rng.uniform(*SHOULDER_FLEXION))
        bend = rng.uniform(*ELBOW_BEND) if rng.random() < 0.6 else rng.uniform(0, 15)
        # The forearm bends forward of the upper arm, towards the body's front.
        angles[fore] = (angles[upper, 0] * (1 - bend / 180) + rng.uniform(-10, 10), angles[upper, 1] + bend)
    for thigh, shin in ((4, 5), (6, 7)):
        lifted = rng.random() < 0.2
        angles[thigh] = (rng.uniform(*HIP_ABDUCTION) * (0.5 if not lifted else 1.0),
                         rng.uniform(*HIP_FLEXION) if lifted else rng.uniform(-8, 10))
        bend = rng.uniform(*KNEE_BEND) if lifted else rng.uniform(0, 8)
        angles[shin] = (angles[thigh, 0] * 0.5, angles[thigh, 1] - bend)
    return angles
MAX_LIMB_SPEED_DEG_S = 180.0


def segment_directions(angles_deg: np.ndarray) -> np.ndarray:
    """Unit vectors [..., 8, 3] in the body frame of SEGMENTS, from [..., 8, 2] (abduction, flexion)."""
    a = np.radians(angles_deg[..., 0])
    b = np.radians(angles_deg[..., 1])
    side = np.array([-1, -1, 1, 1, -1, -1, 1, 1], dtype=np.float64)  # right limbs point to -y
    return np.stack([np.cos(a) * np.sin(b), side * np.sin(a), -np.cos(a) * np.cos(b)], axis=-1)


@dataclasses.dataclass(frozen=True)
class Placement:
    """Where a person stands in radar_link: floor position (x, y), facing ``yaw`` (rad), floor height z."""

    x: float
    y: float
    yaw: float
    floor_z: float

    def rotation(self) -> np.ndarray:
        """Body frame -> radar_link rotation (columns: forward, left, up)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_radar(self, body_points: np.ndarray) -> np.ndarray:
        return body_points @ self.rotation().T + np.array([self.x, self.y, self.floor_z])


@dataclasses.dataclass(frozen=True)
class Kinematics:
    """Joint positions and segment frames of one body state, in the body frame.

    ``lengths`` [8] (the segments' lengths, m) and ``torso_frame`` [3, 3]
    (columns: the torso's forward, left and up axes) are None for a body built
    from angles, whose limbs have the shape's lengths and whose torso stands
    upright facing +x; a body that follows motion capture (core.sim.motion) gives both.
    """

    joints: np.ndarray          # [13, 3]
    pelvis: np.ndarray          # [3] middle of the hip joints
    neck: np.ndarray            # [3] middle of the shoulder joints
    directions: np.ndarray      # [8, 3] of SEGMENTS
    lengths: np.ndarray | None = None
    torso_frame: np.ndarray | None = None


SEGMENT_JOINTS = (("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("left_shoulder", "left_elbow"),
                  ("left_elbow", "left_wrist"), ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
                  ("left_hip", "left_knee"), ("left_knee", "left_ankle"))
_SEGMENT_START = np.array([JOINT_INDEX[a] for a, _ in SEGMENT_JOINTS])
_SEGMENT_END = np.array([JOINT_INDEX[b] for _, b in SEGMENT_JOINTS])


def kinematics_from_joints(joints: np.ndarray) -> Kinematics:
    """The segment frames of a body given by its 13 joints [13, 3] (any posture: bent, turned, lying).

    Limbs run between their joints; the torso runs from the middle of the hips
    to the middle of the shoulders, its left axis along the hip and shoulder
    lines, its forward axis perpendicular to both.
    """
    joints = np.asarray(joints, dtype=np.float64)
    j = JOINT_INDEX
    vectors = joints[_SEGMENT_END] - joints[_SEGMENT_START]
    lengths = np.linalg.norm(vectors, axis=1)
    directions = vectors / np.maximum(lengths, 1e-6)[:, None]
    pelvis = 0.5 * (joints[j["right_hip"]] + joints[j["left_hip"]])
    neck = 0.5 * (joints[j["right_shoulder"]] + joints[j["left_shoulder"]])
    up = neck - pelvis
    up /= max(float(np.linalg.norm(up)), 1e-6)
    left = (joints[j["left_hip"]] - joints[j["right_hip"]]) + (joints[j["left_shoulder"]] - joints[j["right_shoulder"]])
    left = left - np.dot(left, up) * up
    if np.linalg.norm(left) < 1e-6:  # hips and shoulders on the torso's axis: any left axis will do
        left = np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 1.0, 0.0])
    left /= np.linalg.norm(left)
    forward = np.cross(left, up)
    return Kinematics(joints, pelvis, neck, directions, lengths, np.stack([forward, left, up], axis=1))


def kinematics(shape: BodyShape, angles_deg: np.ndarray, sway: np.ndarray = np.zeros(3)) -> Kinematics:
    """Forward kinematics: the 13 joints of a pose; the lowest ankle rests on the floor (plus ``sway``)."""
    d = segment_directions(angles_deg)
    hip_offset = np.array([0.0, shape.hip_width / 2, 0.0])
    hip_r_rel, hip_l_rel = -hip_offset, hip_offset
    knee_r_rel = hip_r_rel + shape.thigh * d[4]
    knee_l_rel = hip_l_rel + shape.thigh * d[6]
    ankle_r_rel = knee_r_rel + shape.shin * d[5]
    ankle_l_rel = knee_l_rel + shape.shin * d[7]
    pelvis = np.array([0.0, 0.0, shape.ankle_height - min(ankle_r_rel[2], ankle_l_rel[2])]) + sway
    neck = pelvis + np.array([0.0, 0.0, shape.torso])
    shoulder_offset = np.array([0.0, shape.shoulder_width / 2, 0.0])
    shoulder_r, shoulder_l = neck - shoulder_offset, neck + shoulder_offset
    elbow_r = shoulder_r + shape.upper_arm * d[0]
    elbow_l = shoulder_l + shape.upper_arm * d[2]
    joints = np.zeros((NUM_JOINTS, 3))
    joints[JOINT_INDEX["head"]] = neck + np.array([0.01 * shape.height, 0.0, shape.head_above_shoulders])
    joints[JOINT_INDEX["right_shoulder"]] = shoulder_r
    joints[JOINT_INDEX["left_shoulder"]] = shoulder_l
    joints[JOINT_INDEX["right_elbow"]] = elbow_r
    joints[JOINT_INDEX["left_elbow"]] = elbow_l
    joints[JOINT_INDEX["right_wrist"]] = elbow_r + shape.forearm * d[1]
    joints[JOINT_INDEX["left_wrist"]] = elbow_l + shape.forearm * d[3]
    joints[JOINT_INDEX["right_hip"]] = pelvis + hip_r_rel
    joints[JOINT_INDEX["left_hip"]] = pelvis + hip_l_rel
    joints[JOINT_INDEX["right_knee"]] = pelvis + knee_r_rel
    joints[JOINT_INDEX["left_knee"]] = pelvis + knee_l_rel
    joints[JOINT_INDEX["right_ankle"]] = pelvis + ankle_r_rel
    joints[JOINT_INDEX["left_ankle"]] = pelvis + ankle_l_rel
    return Kinematics(joints, pelvis, neck, d)


# --- surfaces ---------------------------------------------------------------

# RCS per unit of (cos^2-weighted) surface area, m^2/m^2: the torso reflects most, hands least.
REFLECTIVITY = {"torso": 2.0, "head": 1.2, "upper_arm": 1.0, "forearm": 0.8, "thigh": 1.0, "shin": 0.8,
                "hand": 0.3}


@dataclasses.dataclass(frozen=True)
class SurfaceTemplate:
    """Surface points of one subject in segment coordinates, fixed for the subject's lifetime.

    ``part`` [N] indexes PARTS; ``u`` [N] the position along the part's axis
    (0..1), ``phi`` [N] the angle around it; ``area`` [N] m^2 the patch each
    point stands for. Spheres use ``u`` as the polar coordinate (cos theta).
    """

    part: np.ndarray
    u: np.ndarray
    phi: np.ndarray
    area: np.ndarray


# Parts: the torso, the head, the 8 limb segments (SEGMENTS order), the two hands.
PARTS = ("torso", "head") + SEGMENTS + ("hand_r", "hand_l")


def _part_kind(name: str) -> str:
    return name.rsplit("_", 1)[0] if name.endswith(("_r", "_l")) else name


def surface_template(shape: BodyShape, rng: np.random.Generator, spacing_m: float = 0.03) -> SurfaceTemplate:
    """Jittered, roughly uniform points over each part's surface, about ``spacing_m`` apart."""
    parts, us, phis, areas = [], [], [], []
    limb_sizes = {"upper_arm": (shape.upper_arm, shape.upper_arm_radius), "forearm": (shape.forearm,
                  shape.forearm_radius), "thigh": (shape.thigh, shape.thigh_radius), "shin": (shape.shin,
                  shape.shin_radius)}
    for index, name in enumerate(PARTS):
        kind = _part_kind(name)
        if kind == "torso":
            a, b = shape.torso_half_width, shape.torso_half_depth
            perimeter = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))  # Ramanujan
            area = perimeter * shape.torso
        elif kind in ("head", "hand"):
            radius = shape.head_radius if kind == "head" else shape.hand_radius
            area = 4 * np.pi * radius ** 2
        else:
            length, radius = limb_sizes[kind]
            area = 2 * np.pi * radius * length
        count = max(8, int(round(area / spacing_m ** 2)))
        # Stratified jitter: evenly spread, never a regular lattice (which would act like a grating).
        u = (np.arange(count) + rng.random(count)) / count
        phi = 2 * np.pi * ((np.arange(count) * 0.6180339887 + rng.random(count) * 0.3) % 1.0)
        if kind in ("head", "hand"):
            u = 2 * u - 1  # cos(theta), uniform over the sphere
        parts.append(np.full(count, index))
        us.append(u)
        phis.append(phi)
        areas.append(np.full(count, area / count))
    return SurfaceTemplate(np.concatenate(parts), np.concatenate(us), np.concatenate(phis), np.concatenate(areas))


def _perpendicular_frames(axis: np.ndarray, forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to each axis [K, 3], the first as close as possible to ``forward``."""
    reference = np.broadcast_to(forward, axis.shape).copy()
    parallel = np.abs(np.einsum("ij,ij->i", axis, reference)) > 0.95
    reference[parallel] = [0.0, 0.0, 1.0]
    e1 = reference - np.einsum("ij,ij->i", reference, axis)[:, None] * axis
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(axis, e1)


def surface_points(shape: BodyShape, template: SurfaceTemplate, kin: Kinematics,
                   breathing: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(points [N, 3], outward normals [N, 3]) of the template in the body frame for one body state.

    ``breathing`` scales the torso depth by ``1 + breathing`` (chest wall motion).
    """
    j = kin.joints
    starts = np.array([j[JOINT_INDEX[n]] for n in ("right_shoulder", "right_elbow", "left_shoulder", "left_elbow",
                                                   "right_hip", "right_knee", "left_hip", "left_knee")])
    lengths = np.array([shape.upper_arm, shape.forearm, shape.upper_arm, shape.forearm, shape.thigh, shape.shin,
                        shape.thigh, shape.shin])
    radii = np.array([shape.upper_arm_radius, shape.forearm_radius, shape.upper_arm_radius, shape.forearm_radius,
                      shape.thigh_radius, shape.shin_radius, shape.thigh_radius, shape.shin_radius])
    if kin.lengths is not None:
        lengths = kin.lengths
    torso_frame = np.eye(3) if kin.torso_frame is None else kin.torso_frame
    forward = torso_frame[:, 0]
    e1, e2 = _perpendicular_frames(kin.directions, forward)
    points = np.zeros((len(template.part), 3))
    normals = np.zeros_like(points)
    part, u, phi = template.part, template.u, template.phi
    # Limbs: cylinders from the proximal joint along the segment.
    limb = part >= 2
    limb &= part < 2 + len(SEGMENTS)
    k = part[limb] - 2
    radial = np.cos(phi[limb])[:, None] * e1[k] + np.sin(phi[limb])[:, None] * e2[k]
    points[limb] = starts[k] + (u[limb] * lengths[k])[:, None] * kin.directions[k] + radii[k][:, None] * radial
    normals[limb] = radial
    # Torso: an elliptic cylinder from the hips to the shoulders, breathing in depth.
    torso = part == 0
    a, b = shape.torso_half_width, shape.torso_half_depth * (1.0 + breathing)
    c, s = np.cos(phi[torso]), np.sin(phi[torso])
    torso_length = shape.torso if kin.torso_frame is None else float(np.linalg.norm(kin.neck - kin.pelvis))
    local = np.stack([b * c, a * s, u[torso] * torso_length], axis=1)
    n = np.stack([c / b, s / a, np.zeros_like(c)], axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    if kin.torso_frame is None:
        points[torso] = kin.pelvis + local
        normals[torso] = n
    else:
        points[torso] = kin.pelvis + local @ torso_frame.T
        normals[torso] = n @ torso_frame.T
    # Head and hands: spheres.
    wrists = {len(PARTS) - 2: (JOINT_INDEX["right_wrist"], 1), len(PARTS) - 1: (JOINT_INDEX["left_wrist"], 3)}
    centres = {1: (j[JOINT_INDEX["head"]], shape.head_radius)}
    for index, (wrist, forearm) in wrists.items():
        centres[index] = (j[wrist] + kin.directions[forearm] * shape.hand_radius * 1.6, shape.hand_radius)
    for index, (centre, radius) in centres.items():
        mask = part == index
        cos_t = u[mask]
        sin_t = np.sqrt(np.clip(1 - cos_t ** 2, 0, None))
        unit = np.stack([sin_t * np.cos(phi[mask]), sin_t * np.sin(phi[mask]), cos_t], axis=1)
        points[mask] = centre + radius * unit
        normals[mask] = unit
    return points, normals


def part_reflectivity() -> np.ndarray:
    return np.array([REFLECTIVITY[_part_kind(name)] for name in PARTS])


# --- motion -----------------------------------------------------------------

def smoothstep(x: np.ndarray | float) -> np.ndarray | float:
    """3x^2 - 2x^3 of x clipped to [0, 1]: the ease-in, ease-out blend of every transition."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


@dataclasses.dataclass(frozen=True)
class Segment:
    """A held pose (``pose_from == pose_to``) or a transition; the angles [8, 2] of both ends."""

    start_s: float
    end_s: float
    pose_from: str
    pose_to: str
    angles_from: np.ndarray
    angles_to: np.ndarray


class MotionSequence:
    """Poses held for a while, joined by smooth (smoothstep) transitions; deterministic for a seed.

    ``hold_s`` and ``transition_s`` are (min, max) ranges drawn per step. The
    poses cycle in a random order through ``poses``, never repeating one
    immediately; the first pose is held from t = 0.
    """

    def __init__(self, poses: tuple[str, ...], duration_s: float, rng: np.random.Generator,
                 hold_s: tuple[float, float] = (2.5, 4.5), transition_s: tuple[float, float] = (0.8, 1.4)):
        unknown = [p for p in poses if p not in POSE_NAMES]
        if unknown:
            raise ValueError(f"unknown pose(s) {unknown}; known: {sorted(POSE_NAMES)}")
        if not poses:
            raise ValueError("a motion sequence needs at least one pose")

        def angles_of(name: str) -> np.ndarray:
            return random_pose(rng) if name == RANDOM_POSE else POSES[name].array()

        self.segments: list[Segment] = []
        t = 0.0
        current = poses[int(rng.integers(len(poses)))]
        current_angles = angles_of(current)
        while t < duration_s:
            hold = float(rng.uniform(*hold_s))
            self.segments.append(Segment(t, t + hold, current, current, current_angles, current_angles))
            t += hold
            choices = [p for p in poses if p != current or p == RANDOM_POSE] or [current]
            following = choices[int(rng.integers(len(choices)))]
            following_angles = angles_of(following)
            # Limbs swing at most about 180 deg/s (the peak of a smoothstep is 1.5 times its mean rate).
            sweep = float(np.abs(following_angles - current_angles).max())
            move = max(float(rng.uniform(*transition_s)), 1.5 * sweep / MAX_LIMB_SPEED_DEG_S)
            self.segments.append(Segment(t, t + move, current, following, current_angles, following_angles))
            t += move
            current, current_angles = following, following_angles
        self._starts = np.array([s.start_s for s in self.segments])

    def segment_index(self, t_s: float) -> int:
        """Index of the segment at time t: even for a held pose, odd for a transition."""
        return int(np.clip(np.searchsorted(self._starts, t_s, side="right") - 1, 0, len(self.segments) - 1))

    def at(self, t_s: float) -> tuple[np.ndarray, str]:
        """(angles [8, 2] in degrees, pose label) at time t; the label is TRANSITION_LABEL between poses."""
        index = self.segment_index(t_s)
        seg = self.segments[index]
        if index % 2 == 0 or (seg.pose_from == seg.pose_to and seg.pose_from != RANDOM_POSE):
            return seg.angles_from.copy(), seg.pose_from
        w = smoothstep((t_s - seg.start_s) / (seg.end_s - seg.start_s))
        angles = (1 - w) * seg.angles_from + w * seg.angles_to
        return angles, TRANSITION_LABEL


@dataclasses.dataclass(frozen=True)
class MicroMotion:
    """Breathing (chest depth), postural sway of the pelvis and small limb tremor, per subject."""

    breathing_hz: float
    breathing_depth: float       # relative torso depth change
    sway_hz: tuple[float, float]
    sway_m: tuple[float, float]
    tremor_deg: float
    phases: tuple[float, ...]

    @classmethod
    def random(cls, rng: np.random.Generator) -> "MicroMotion":
        return cls(breathing_hz=float(rng.uniform(0.2, 0.33)), breathing_depth=float(rng.uniform(0.03, 0.06)),
                   sway_hz=(float(rng.uniform(0.15, 0.4)), float(rng.uniform(0.15, 0.4))),
                   sway_m=(float(rng.uniform(0.005, 0.02)), float(rng.uniform(0.005, 0.02))),
                   tremor_deg=float(rng.uniform(0.5, 2.0)), phases=tuple(rng.uniform(0, 2 * np.pi, 4)))

    def at(self, t_s: float) -> tuple[float, np.ndarray, float]:
        """(breathing, sway [3] m, tremor angle deg) at time t."""
        p = self.phases
        breathing = self.breathing_depth * 0.5 * (1 + np.sin(2 * np.pi * self.breathing_hz * t_s + p[0]))
        sway = np.array([self.sway_m[0] * np.sin(2 * np.pi * self.sway_hz[0] * t_s + p[1]),
                         self.sway_m[1] * np.sin(2 * np.pi * self.sway_hz[1] * t_s + p[2]), 0.0])
        tremor = self.tremor_deg * np.sin(2 * np.pi * 0.45 * t_s + p[3])
        return float(breathing), sway, float(tremor)


class SimulatedPerson:
    """One subject: a body, where it stands (stepping between poses when ``wander_m`` > 0), a motion
    sequence and micro-motion, all from one seed.

    ``state(t)`` gives the scatterers (positions, velocities, RCS) of the
    surface facing the radar and the ground-truth joints in radar_link.
    """

    VELOCITY_STEP_S = 1e-3

    def __init__(self, rng: np.random.Generator, poses: tuple[str, ...], duration_s: float, placement: Placement,
                 shape: BodyShape | None = None, spacing_m: float = 0.03, wander_m: float = 0.0,
                 depth_range_m: tuple[float, float] = (1.5, 3.4)):
        self.shape = shape or BodyShape.random(rng)
        self.placement = placement
        self.sequence = MotionSequence(poses, duration_s, rng)
        self.micro = MicroMotion.random(rng)
        self.template = surface_template(self.shape, rng, spacing_m)
        self._reflectivity = part_reflectivity()[self.template.part]
        # Where the person stands during each held pose: a step of up to wander_m between poses
        # (taken during the transition), within the depth range and 0.6 m of the first position sideways.
        holds = (len(self.sequence.segments) + 1) // 2
        self.placements = [placement]
        for _ in range(holds - 1):
            last = self.placements[-1]
            step = rng.uniform(-wander_m, wander_m, 2)
            self.placements.append(Placement(
                x=float(np.clip(last.x + step[0], *depth_range_m)),
                y=float(np.clip(last.y + step[1], placement.y - 0.6, placement.y + 0.6)),
                yaw=float(np.pi + np.radians(rng.uniform(-25, 25))) if wander_m > 0 else last.yaw,
                floor_z=placement.floor_z))

    def scale_reflectivity(self, factor: float) -> None:
        """Scale the body's backscatter (clothing: wet or metallic fabric reflects more, wool less)."""
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"a reflectivity scale must be positive, got {factor}")
        self._reflectivity = self._reflectivity * float(factor)

    def placement_at(self, t_s: float) -> Placement:
        """The placement at time t: fixed while a pose is held, moving smoothly during a transition."""
        index = self.sequence.segment_index(t_s)
        hold = index // 2
        if index % 2 == 0 or hold + 1 >= len(self.placements):
            return self.placements[min(hold, len(self.placements) - 1)]
        seg = self.sequence.segments[index]
        w = float(smoothstep((t_s - seg.start_s) / (seg.end_s - seg.start_s)))
        a, b = self.placements[hold], self.placements[hold + 1]
        return Placement(x=(1 - w) * a.x + w * b.x, y=(1 - w) * a.y + w * b.y, yaw=(1 - w) * a.yaw + w * b.yaw,
                         floor_z=a.floor_z)

    def _skeleton(self, t_s: float) -> tuple[Kinematics, float, str]:
        """(kinematics in the body frame, breathing, pose label) at time t, micro-motion included."""
        angles, label = self.sequence.at(t_s)
        breathing, sway, tremor = self.micro.at(t_s)
        angles = angles.copy()
        angles[[0, 2], 0] += tremor  # arms
        return kinematics(self.shape, angles, sway), breathing, label

    def _body(self, t_s: float) -> tuple[Kinematics, np.ndarray, np.ndarray, str]:
        kin, breathing, label = self._skeleton(t_s)
        points, normals = surface_points(self.shape, self.template, kin, breathing)
        return kin, points, normals, label

    def joints(self, t_s: float) -> tuple[np.ndarray, str]:
        """Ground truth: the 13 joints [13, 3] in radar_link at time t, and the pose label."""
        kin, _, label = self._skeleton(t_s)
        return self.placement_at(t_s).to_radar(kin.joints), label

    def surface(self, t_s: float) -> np.ndarray:
        """All surface points [N, 3] of the body in radar_link at time t (facing the radar or not)."""
        _, points, _, _ = self._body(t_s)
        return self.placement_at(t_s).to_radar(points)

    def state(self, t_s: float):
        """(Scatterers facing the radar, joints [13, 3] in radar_link, pose label) at time t."""
        kin, points, normals, label = self._body(t_s)
        _, later, _, _ = self._body(t_s + self.VELOCITY_STEP_S)
        placement = self.placement_at(t_s)
        rotation = placement.rotation()
        world = placement.to_radar(points)
        velocity = (self.placement_at(t_s + self.VELOCITY_STEP_S).to_radar(later) - world) / self.VELOCITY_STEP_S
        world_normals = normals @ rotation.T
        to_radar = -world / np.linalg.norm(world, axis=1, keepdims=True)
        cos_incidence = np.einsum("ij,ij->i", world_normals, to_radar)
        facing = cos_incidence > 0
        # Backscatter of a rough surface: sigma = reflectivity * area * cos^2(incidence).
        rcs = self._reflectivity * self.template.area * cos_incidence ** 2
        scatterers = Scatterers(world[facing], velocity[facing], rcs[facing])
        return scatterers, placement.to_radar(kin.joints), label
