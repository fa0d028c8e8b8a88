"""Real human motion for the simulator: motion-capture clips driving a simulated body. No ROS import.

A clip is an ``.npz`` in the format of ``../shared/data/mocap`` (its README):
``joints`` float [T, 18, 3] in metres, right-handed, z up, the floor at z = 0,
``fps`` (30), optional ``joint_names`` (CLIP_JOINTS), ``category``, ``subject``
and ``description``. ``MotionClip.load`` checks all of it and says what is wrong
in one ``MotionClipError``.

``ClipPerson`` is a simulated person whose body follows a clip: the clip is
scaled to the person's stature (one factor for the whole clip, about the floor
point under its first pelvis position), turned by a heading and put on the
floor of radar_link (``ClipPlacement``); the surfaces of core.sim.body move with
the clip's segments (limbs between their joints, the torso from the hips to the
shoulders, bending and twisting with them) and carry their true velocities.
The ground truth is the clip's joints mapped to the study's 13 after that
placement. A clip shorter than the session plays forwards, then backwards, and
so on (no jump in position). The pose label is the clip's category.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.npz import NpzError, read_npz
from radarpose_ros.core.pose.skeleton import JOINT_NAMES
from radarpose_ros.core.sim.body import (
    BodyShape,
    MicroMotion,
    kinematics_from_joints,
    part_reflectivity,
    surface_points,
    surface_template,
)
from radarpose_ros.core.sim.fmcw import Scatterers

CLIP_JOINTS = ("head", "neck", "chest", "pelvis", "right_shoulder", "left_shoulder", "right_elbow", "left_elbow",
               "right_wrist", "left_wrist", "right_hip", "left_hip", "right_knee", "left_knee", "right_ankle",
               "left_ankle", "right_toe", "left_toe")
# The study's 13 joints among the clip's 18 (same names).
STUDY_FROM_CLIP = np.array([CLIP_JOINTS.index(name) for name in JOINT_NAMES])
# Our head joint sits at about 0.94 of the stature (core.sim.body; the clips' head point: their index.csv).
HEAD_HEIGHT_FRACTION = 0.94
MAX_CLIP_FRAMES = 1_000_000
MIN_MOTION_RATE, MAX_MOTION_RATE = 0.25, 4.0  # playback rates of MotionClip.retimed
MAX_VARY_DEG, MAX_TURN_DEG = 45.0, 180.0  # limits of MotionClip.varied
MAX_JOINT_SPEED_M_S = 30.0  # a clip whose joints jump faster than this between frames is not motion capture


class MotionClipError(RadarposeError, ValueError):
    """A motion clip that cannot be used; the message names the file and the cause."""


@dataclasses.dataclass(frozen=True)
class MotionClip:
    """One motion-capture clip: ``joints`` [T, 18, 3] float64 in CLIP_JOINTS order, ``fps``."""

    name: str
    joints: np.ndarray
    fps: float
    category: str = ""
    subject: str = ""

    @classmethod
    def load(cls, path: str | Path) -> "MotionClip":
        path = Path(path)
        try:
            data = read_npz(path, ("fps", "joints"), "motion clip")
        except NpzError as error:
            raise MotionClipError(str(error)) from None
        joints, fps = np.asarray(data["joints"]), data["fps"]
        names = [str(n) for n in data["joint_names"]] if "joint_names" in data else list(CLIP_JOINTS)
        text = {key: str(data[key]) if key in data and data[key].ndim == 0 else "" for key in ("category", "subject")}
        if fps.ndim != 0 or not np.issubdtype(fps.dtype, np.number) or not (0 < float(fps) <= 1000):
            raise MotionClipError(f"{path}: fps must be one number in (0, 1000], got {fps!r}")
        if names != list(CLIP_JOINTS):
            raise MotionClipError(f"{path}: joint_names must be {', '.join(CLIP_JOINTS)}; got {', '.join(names)}")
        if joints.ndim != 3 or joints.shape[1:] != (len(CLIP_JOINTS), 3) or not np.issubdtype(joints.dtype,
                                                                                                np.number):
            raise MotionClipError(f"{path}: joints must be numbers of shape [T, {len(CLIP_JOINTS)}, 3], "
                                  f"got {joints.dtype} {list(joints.shape)}")
        if not 2 <= len(joints) <= MAX_CLIP_FRAMES:
            raise MotionClipError(f"{path}: a clip needs 2 to {MAX_CLIP_FRAMES} frames, it has {len(joints)}")
        joints = joints.astype(np.float64)
        if not np.all(np.isfinite(joints)):
            bad = int(np.count_nonzero(~np.isfinite(joints).all(axis=(1, 2))))
            raise MotionClipError(f"{path}: {bad} frame(s) hold NaN or infinite joint positions")
        step = float(np.abs(np.diff(joints, axis=0)).max()) * float(fps)
        if step > MAX_JOINT_SPEED_M_S:
            raise MotionClipError(f"{path}: a joint moves {step:.0f} m/s between frames; positions must be "
                                  "metres at the stated fps")
        return cls(path.stem, joints, float(fps), text["category"], text["subject"])

    @property
    def duration_s(self) -> float:
        return (len(self.joints) - 1) / self.fps

    @property
    def stature_m(self) -> float:
        """The clip's body height: its head's 80th-percentile height over the floor while both feet are on it
        (not in a jump), / HEAD_HEIGHT_FRACTION."""
        head = self.joints[:, CLIP_JOINTS.index("head"), 2]
        feet = self.joints[:, [CLIP_JOINTS.index("right_ankle"), CLIP_JOINTS.index("left_ankle")], 2].max(axis=1)
        grounded = feet < np.percentile(feet, 20) + 0.05
        return float(np.percentile(head[grounded], 80) / HEAD_HEIGHT_FRACTION)

    def cropped(self, first: int, last: int) -> "MotionClip":
        """Frames first..last (inclusive) as a clip of their own."""
        return dataclasses.replace(self, joints=self.joints[first:last + 1])

    def retimed(self, rate: float) -> "MotionClip":
        """The clip played ``rate`` times as fast (the same postures; speeds and the Doppler scale with it)."""
        if not (np.isfinite(rate) and MIN_MOTION_RATE <= rate <= MAX_MOTION_RATE):
            raise MotionClipError(f"{self.name}: a playback rate must be {MIN_MOTION_RATE:g} to {MAX_MOTION_RATE:g}, "
                                  f"got {rate}")
        return dataclasses.replace(self, fps=self.fps * float(rate))

    def with_arms_of(self, donor: "MotionClip") -> "MotionClip":
        """This clip with the arms of ``donor``: at every frame the directions of donor's upper arms and
        forearms in its torso's frame, put into this clip's torso frame with this clip's bone lengths (so
        every bone keeps its length and the arms stay where a shoulder can put them); the donor plays in
        its own time (forwards, then backwards), the trunk, head and legs are this clip's. New
        combinations of real motion: a walk with a dancer's or a boxer's arms."""
        times = np.arange(len(self.joints)) / self.fps
        other = donor.frames_at(times)
        own_frame, donor_frame = _torso_frames(self.joints), _torso_frames(other)
        joints = self.joints.copy()
        for shoulder, elbow, wrist in _ARMS:
            parent = joints[:, shoulder]
            for start, end in ((shoulder, elbow), (elbow, wrist)):
                direction = other[:, end] - other[:, start]
                direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-9)
                local = np.einsum("tij,ti->tj", donor_frame, direction)  # in donor's torso axes
                length = np.linalg.norm(self.joints[:, end] - self.joints[:, start], axis=1, keepdims=True)
                joints[:, end] = parent + length * np.einsum("tij,tj->ti", own_frame, local)
                parent = joints[:, end]
        return dataclasses.replace(self, name=f"{self.name}+arms:{donor.name}", joints=joints)

    def varied(self, seed: int, angle_deg: float, turn_deg: float = 0.0) -> "MotionClip":
        """This clip with smooth random changes to its posture and heading: new motion from the same capture.

        The trunk (everything above the pelvis) bends forward and back by up to 0.7 ``angle_deg``, leans
        sideways by up to 0.35 and twists by up to 0.7 of it about the pelvis, in the torso's own axes; each
        upper arm and forearm turns, relative to the torso, by up to ``angle_deg`` about each axis; the whole
        body turns about the vertical through the pelvis by up to ``turn_deg`` either way, and its path turns
        with it (a walk becomes a curve). Legs and feet are the clip's (they keep the floor contact); every
        bone keeps its length. Each change follows a sum of three sinusoids of 0.1-0.6 Hz (clip time) with
        random amplitudes and phases, drawn from ``seed``. 0 and 0 give the clip back."""
        if not (np.isfinite(angle_deg) and 0 <= angle_deg <= MAX_VARY_DEG):
            raise MotionClipError(f"{self.name}: a posture variation must be 0 to {MAX_VARY_DEG:g} deg, got {angle_deg}")
        if not (np.isfinite(turn_deg) and 0 <= turn_deg <= MAX_TURN_DEG):
            raise MotionClipError(f"{self.name}: a heading variation must be 0 to {MAX_TURN_DEG:g} deg, got {turn_deg}")
        rng = np.random.default_rng([int(seed), 0x7A7])
        times = np.arange(len(self.joints)) / self.fps
        wave = _smooth_waves(rng, times, 12)  # [T, 12] in [-1, 1]
        angle, pelvis_index = np.radians(angle_deg), CLIP_JOINTS.index("pelvis")
        joints = self.joints.copy()
        pelvis = joints[:, pelvis_index:pelvis_index + 1]
        # The trunk about the pelvis, in the torso's axes (forward, left, up).
        frames = _torso_frames(joints)
        local = Rotation.from_rotvec(wave[:, :3] * np.array([0.35, 0.7, 0.7]) * angle).as_matrix()
        trunk = np.einsum("tij,tjk,tlk->til", frames, local, frames)
        upper = np.array([CLIP_JOINTS.index(name) for name in _UPPER_BODY])
        joints[:, upper] = pelvis + np.einsum("tij,tkj->tki", trunk, joints[:, upper] - pelvis)
        # The arms relative to the (turned) torso.
        frames = _torso_frames(joints)
        for k, (shoulder, elbow, wrist) in enumerate(_ARMS):
            parent = joints[:, shoulder]
            for b, (start, end) in enumerate(((shoulder, elbow), (elbow, wrist))):
                offset = 3 + 4 * k + 2 * b  # two waves per bone (about forward, left; about up half their difference)
                axes = np.stack([wave[:, offset], wave[:, offset + 1], 0.5 * (wave[:, offset] - wave[:, offset + 1])],
                                axis=1)
                rotation = np.einsum("tij,tjk,tlk->til", frames, Rotation.from_rotvec(axes * angle).as_matrix(), frames)
                bone = np.einsum("tij,tj->ti", trunk, self.joints[:, end] - self.joints[:, start])
                joints[:, end] = parent + np.einsum("tij,tj->ti", rotation, bone)
                parent = joints[:, end]
        # The heading: every frame turned about its pelvis, the path by its steps turned the same way.
        if turn_deg:
            about_z = Rotation.from_euler("z", np.radians(turn_deg) * wave[:, 11:]).as_matrix()  # [T, 3, 3]
            root = joints[:, pelvis_index].copy()
            steps = np.diff(root, axis=0)
            steps[:, :2] = np.einsum("tij,tj->ti", about_z[:-1, :2, :2], steps[:, :2])
            path = np.concatenate([root[:1], root[:1] + np.cumsum(steps, axis=0)])
            joints = path[:, None] + np.einsum("tij,tkj->tki", about_z, joints - root[:, None])
        return dataclasses.replace(self, name=f"{self.name}+varied:{angle_deg:g}/{turn_deg:g}", joints=joints)

    def frames_at(self, t_s: np.ndarray) -> np.ndarray:
        """All 18 joints [len(t), 18, 3] at session times t (linear between frames)."""
        position = self.clip_time(t_s) * self.fps
        k = np.minimum(position.astype(np.int64), len(self.joints) - 2)
        w = (position - k)[:, None, None]
        return (1 - w) * self.joints[k] + w * self.joints[k + 1]

    def clip_time(self, t_s: float | np.ndarray) -> np.ndarray:
        """Clip time of session time t: forwards, then backwards, and so on."""
        d = self.duration_s
        phase = np.mod(np.asarray(t_s, dtype=np.float64), 2 * d)
        return np.where(phase <= d, phase, 2 * d - phase)

    def at(self, t_s: float) -> np.ndarray:
        """All 18 joints [18, 3] at session time t (linear between frames)."""
        return self.frames_at(np.array([t_s], dtype=np.float64))[0]


_ARMS = [tuple(CLIP_JOINTS.index(f"{side}_{joint}") for joint in ("shoulder", "elbow", "wrist"))
         for side in ("right", "left")]


_UPPER_BODY = ("head", "neck", "chest", "right_shoulder", "left_shoulder", "right_elbow", "left_elbow", "right_wrist",
               "left_wrist")


def _smooth_waves(rng: np.random.Generator, times: np.ndarray, count: int) -> np.ndarray:
    """[len(times), count] smooth random signals in [-1, 1]: each a sum of three sinusoids of 0.1-0.6 Hz with
    random amplitudes and phases, scaled by the sum of its amplitudes."""
    frequency = rng.uniform(0.1, 0.6, (count, 3))
    phase = rng.uniform(0, 2 * np.pi, (count, 3))
    amplitude = rng.uniform(0.3, 1.0, (count, 3))
    waves = np.sin(2 * np.pi * frequency[None] * times[:, None, None] + phase[None])
    return np.einsum("tck,ck->tc", waves, amplitude) / amplitude.sum(axis=1)


def _torso_frames(joints: np.ndarray) -> np.ndarray:
    """[T, 3, 3] the torso's axes (columns forward, left, up) of clip joints [T, 18, 3], frame by frame as the
    simulated body builds its torso (core.sim.body.kinematics_from_joints)."""
    frames = []
    for study_joints in joints[:, STUDY_FROM_CLIP]:
        torso = kinematics_from_joints(study_joints).torso_frame
        assert torso is not None  # a body built from joints always has one
        frames.append(torso)
    return np.stack(frames)


@dataclasses.dataclass(frozen=True)
class ClipPlacement:
    """How a clip is put into radar_link: ``scale`` about the floor point under the first pelvis position,
    ``yaw`` (rad) about the vertical, then that point moved to (x, y) on the floor at ``floor_z``."""

    x: float
    y: float
    yaw: float
    floor_z: float
    scale: float = 1.0

    def apply(self, clip_points: np.ndarray, clip: MotionClip) -> np.ndarray:
        """Clip coordinates [..., 3] -> radar_link."""
        pelvis = clip.joints[0, CLIP_JOINTS.index("pelvis")]
        anchor = np.array([pelvis[0], pelvis[1], 0.0])
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return (self.scale * (np.asarray(clip_points) - anchor)) @ rotation.T + np.array([self.x, self.y,
                                                                                          self.floor_z])


# Where a clip's path is fitted (radar_link floor coordinates, m): in the radar's view, with the whole body
# (0.3 m either side of the pelvis) inside the study's region of interest (x 0.5-4, y -1 to 2 m; the
# point cloud's default is y -2 to 2 m). A person who walks out of the region is cut off in the cloud; to
# follow people farther to the side, widen it (mvdr_pointcloud's roi_y_min / roi_y_max).
FLOOR_AREA_X = (1.4, 3.6)
FLOOR_AREA_Y = (-0.7, 1.4)


def _fits(path: np.ndarray, size: np.ndarray) -> float:
    """How far the path's bounding box exceeds ``size`` (0: it fits)."""
    return float(np.clip(path.max(axis=0) - path.min(axis=0) - size, 0, None).sum())


def fit_placement(clip: MotionClip, scale: float, floor_z: float, rng: np.random.Generator,
                  area_x: tuple[float, float] = FLOOR_AREA_X, area_y: tuple[float, float] = FLOOR_AREA_Y,
                  yaw: float | None = None) -> tuple[ClipPlacement, MotionClip]:
    """(A placement that keeps the clip's pelvis path inside the floor area, the clip it places).

    The heading is random (or ``yaw``); of 24 headings tried, the first whose
    path fits is taken. When none fits (a walk longer than the room), the
    heading that overflows least is kept and the clip is cropped to its
    longest stretch that fits. The path's bounding box is centred in the area,
    with a random shift where it has room.
    """
    size = np.array([area_x[1] - area_x[0], area_y[1] - area_y[0]])
    centre = np.array([sum(area_x) / 2, sum(area_y) / 2])
    pelvis = scale * clip.joints[:, CLIP_JOINTS.index("pelvis"), :2]
    headings = [yaw] if yaw is not None else list(rng.uniform(-np.pi, np.pi, 24))

    def turned(heading: float) -> np.ndarray:
        c, s = np.cos(heading), np.sin(heading)
        return (pelvis - pelvis[0]) @ np.array([[c, -s], [s, c]]).T

    best = min(headings, key=lambda h: _fits(turned(h), size))
    path = turned(best)
    if _fits(path, size) > 0:
        # The longest run of frames [first, last] whose bounding box fits.
        first, last = 0, 0
        for i in range(len(path)):
            rest = path[i:]
            span = np.maximum.accumulate(rest, axis=0) - np.minimum.accumulate(rest, axis=0)
            ok = np.flatnonzero(np.all(span <= size, axis=1))
            end = i + int(ok[-1]) if len(ok) else i
            if end - i > last - first:
                first, last = i, end
            if len(path) - i <= last - first:
                break
        clip = clip.cropped(first, max(last, first + 1))
        pelvis = scale * clip.joints[:, CLIP_JOINTS.index("pelvis"), :2]
        path = turned(best)
    low, high = path.min(axis=0), path.max(axis=0)
    room = np.clip(size - (high - low), 0, None)
    target = centre + rng.uniform(-0.5, 0.5, 2) * room  # where the box's centre goes
    start = target - (low + high) / 2  # the first pelvis position (path origin) in the area
    return ClipPlacement(float(start[0]), float(start[1]), float(best), floor_z, scale), clip


class ClipPerson:
    """A simulated person that moves as a clip (module docstring); the interface of core.sim.body.SimulatedPerson.

    ``stature_m`` None draws the stature as BodyShape.random does; the clip is
    scaled to it and the body's segment lengths are the scaled clip's. A clip
    whose path does not fit the floor area is cropped (``fit_placement``): ``clip``
    is the one played.
    """

    VELOCITY_STEP_S = 1e-3

    def __init__(self, clip: MotionClip, rng: np.random.Generator, floor_z: float, spacing_m: float = 0.03,
                 placement: ClipPlacement | None = None, stature_m: float | None = None,
                 area_x: tuple[float, float] = FLOOR_AREA_X, area_y: tuple[float, float] = FLOOR_AREA_Y):
        shape = BodyShape.random(rng)
        stature = shape.height if stature_m is None else float(stature_m)
        scale = stature / clip.stature_m
        if placement is None:
            placement, clip = fit_placement(clip, scale, floor_z, rng, area_x, area_y)
        self.clip = clip
        self.placement = placement
        joints = scale * clip.joints[:, STUDY_FROM_CLIP]
        lengths = np.median(np.linalg.norm(np.diff(joints[:, [1, 3, 5]], axis=1), axis=2), axis=0)  # r arm
        legs = np.median(np.linalg.norm(np.diff(joints[:, [7, 9, 11]], axis=1), axis=2), axis=0)
        girth = shape.torso_half_width / (0.095 * shape.height)
        base = dataclasses.asdict(BodyShape.average(stature, girth))
        base.update(upper_arm=float(lengths[0]), forearm=float(lengths[1]), thigh=float(legs[0]),
                    shin=float(legs[1]))
        self.shape = BodyShape(**base)
        self.micro = MicroMotion.random(rng)
        self.template = surface_template(self.shape, rng, spacing_m)
        self._reflectivity = part_reflectivity()[self.template.part]
        self.label = clip.category or clip.name

    def scale_reflectivity(self, factor: float) -> None:
        """Scale the body's backscatter (clothing: wet or metallic fabric reflects more, wool less)."""
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"a reflectivity scale must be positive, got {factor}")
        self._reflectivity = self._reflectivity * float(factor)

    def joints(self, t_s: float) -> tuple[np.ndarray, str]:
        """Ground truth: the 13 joints [13, 3] in radar_link at time t, and the label (the clip's category)."""
        return self.placement.apply(self.clip.at(t_s)[STUDY_FROM_CLIP], self.clip), self.label

    def _world_surface(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        joints, _ = self.joints(t_s)
        breathing, _, _ = self.micro.at(t_s)
        return surface_points(self.shape, self.template, kinematics_from_joints(joints), breathing)

    def surface(self, t_s: float) -> np.ndarray:
        """All surface points [N, 3] of the body in radar_link at time t."""
        return self._world_surface(t_s)[0]

    def state(self, t_s: float):
        """(Scatterers facing the radar, joints [13, 3] in radar_link, label) at time t."""
        joints, label = self.joints(t_s)
        points, normals = self._world_surface(t_s)
        later, _ = self._world_surface(t_s + self.VELOCITY_STEP_S)
        velocity = (later - points) / self.VELOCITY_STEP_S
        to_radar = -points / np.linalg.norm(points, axis=1, keepdims=True)
        cos_incidence = np.einsum("ij,ij->i", normals, to_radar)
        facing = cos_incidence > 0
        rcs = self._reflectivity * self.template.area * cos_incidence ** 2
        return Scatterers(points[facing], velocity[facing], rcs[facing]), joints, label
