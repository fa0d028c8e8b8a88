"""A simulated session: a room, people in it, the radar beside them -> raw frames + ground truth. No ROS import.

``SimulatedScene(config, SceneSpec(...))`` places ``subjects`` people in a
furnished room in front of the radar (by default the study's set-up: the radar
1 m above the floor, level, people 1.5-3.5 m away, facing it) and makes frame
``k`` on demand: the int16 LVDS words of the DCA1000 and, per person, the 13
joints in ``radar_link`` with the pose label. Everything is deterministic for
the seed, frame by frame (any frame can be made on its own, in any order).

People either cycle through poses (core.sim.body) or follow motion-capture clips
(``motions``, core.sim.motion). The radar can be mounted at any height and pitch
(``mount_height_m``, ``mount_pitch_deg``): the room, the people and the floor's
mirror images are made in the level frame (the radar at the origin, z up, the
floor at ``-mount_height_m``) and turned into radar_link, which pitches with
the board. Each virtual channel can carry a gain and phase error
(``channel_gains``, or random ones of ``channel_phase_deg`` / ``channel_gain_db``
spread), as an uncalibrated board does. ``randomised_spec`` draws all of this
(and the room, its materials and the receiver's noise) for training data.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.radar.config import RadarConfig
from radarpose_ros.core.radar.mounting import Mounting
from radarpose_ros.core.sim.body import STUDY_POSES, BodyShape, Placement, SimulatedPerson
from radarpose_ros.core.sim.clips import load_clips
from radarpose_ros.core.sim.fmcw import FmcwSimulator, FrontEnd, Paths, Scatterers, direct_paths, floor_bounce_paths
from radarpose_ros.core.sim.motion import FLOOR_AREA_X, FLOOR_AREA_Y, ClipPerson, fit_placement


@dataclasses.dataclass(frozen=True)
class Box:
    """An axis-aligned box of furniture, m: centre (x, y) in the level frame's floor plan and z above the
    floor; size (dx, dy, dz)."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    reflectivity: float = 0.05


@dataclasses.dataclass(frozen=True)
class Room:
    """A rectangular room in radar_link; the radar sits ``radar_height_m`` above the floor.

    Walls and furniture are rough surfaces with backscatter ``sigma0 * cos^2``
    of the incidence angle per unit area (``*_reflectivity``, m^2/m^2).
    """

    radar_height_m: float = 1.0
    back_wall_x_m: float = 5.5
    side_wall_y_m: float = 3.0
    ceiling_height_m: float = 2.6     # above the floor
    wall_reflectivity: float = 0.03
    floor_reflectivity: float = 0.01
    spacing_m: float = 0.12
    furniture: tuple[Box, ...] = (
        Box((4.2, 1.8, 0.38), (0.8, 1.2, 0.76)),     # a table against the left wall
        Box((3.6, -2.3, 0.45), (0.5, 0.5, 0.9)),     # a chair on the right
        Box((5.2, -0.6, 0.9), (0.5, 1.6, 1.8)),      # a cabinet by the back wall
    )

    @property
    def floor_z_m(self) -> float:
        return -self.radar_height_m

    @property
    def ceiling_z_m(self) -> float:
        """The ceiling's height above the radar."""
        return self.ceiling_height_m - self.radar_height_m


def _plane_samples(rng: np.random.Generator, origin: np.ndarray, edge_a: np.ndarray, edge_b: np.ndarray,
                   normal: np.ndarray, reflectivity: float, spacing_m: float) -> Scatterers:
    """A jittered grid over the parallelogram origin + s edge_a + t edge_b; backscatter sigma0 cos^2."""
    na = max(1, int(np.linalg.norm(edge_a) / spacing_m))
    nb = max(1, int(np.linalg.norm(edge_b) / spacing_m))
    s = (np.arange(na)[:, None] + rng.random((na, nb))) / na
    t = (np.arange(nb)[None, :] + rng.random((na, nb))) / nb
    points = origin + s.reshape(-1, 1) * edge_a + t.reshape(-1, 1) * edge_b
    area = np.linalg.norm(np.cross(edge_a, edge_b)) / (na * nb)
    to_radar = -points / np.linalg.norm(points, axis=1, keepdims=True)
    cos_incidence = to_radar @ normal
    facing = cos_incidence > 0
    rcs = reflectivity * area * cos_incidence[facing] ** 2
    return Scatterers(points[facing], np.zeros((int(facing.sum()), 3)), rcs)


def room_scatterers(room: Room, rng: np.random.Generator) -> Scatterers:
    """Static clutter: back and side walls, the floor, the ceiling and the furniture boxes."""
    fz, cz, bx, sy = room.floor_z_m, room.ceiling_z_m, room.back_wall_x_m, room.side_wall_y_m
    near = 0.3  # the room begins just in front of the radar
    e = np.eye(3)
    parts = [
        _plane_samples(rng, np.array([bx, -sy, fz]), 2 * sy * e[1], (cz - fz) * e[2], -e[0],
                       room.wall_reflectivity, room.spacing_m),
        _plane_samples(rng, np.array([near, sy, fz]), (bx - near) * e[0], (cz - fz) * e[2], -e[1],
                       room.wall_reflectivity, room.spacing_m),
        _plane_samples(rng, np.array([near, -sy, fz]), (bx - near) * e[0], (cz - fz) * e[2], e[1],
                       room.wall_reflectivity, room.spacing_m),
        _plane_samples(rng, np.array([near, -sy, fz]), (bx - near) * e[0], 2 * sy * e[1], e[2],
                       room.floor_reflectivity, room.spacing_m),
        _plane_samples(rng, np.array([near, -sy, cz]), (bx - near) * e[0], 2 * sy * e[1], -e[2],
                       room.floor_reflectivity, room.spacing_m),
    ]
    for box in room.furniture:
        c, half = np.asarray(box.centre, float) + np.array([0.0, 0.0, fz]), np.asarray(box.size, float) / 2
        for axis in range(3):
            for sign in (-1.0, 1.0):
                normal = sign * e[axis]
                a_axis, b_axis = [k for k in range(3) if k != axis]
                origin = c + sign * half[axis] * e[axis] - half[a_axis] * e[a_axis] - half[b_axis] * e[b_axis]
                parts.append(_plane_samples(rng, origin, 2 * half[a_axis] * e[a_axis], 2 * half[b_axis] * e[b_axis],
                                            normal, box.reflectivity, room.spacing_m / 2))
    return Scatterers.concatenate(parts)


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """What to simulate. ``poses`` cycle per subject; ``duration_s`` bounds the motion sequences."""

    duration_s: float = 20.0
    seed: int = 0
    subjects: int = 1
    poses: tuple[str, ...] = STUDY_POSES
    room: Room | None = Room()
    multipath: bool = False
    floor_reflection: float = 0.3
    front_end: FrontEnd = FrontEnd()
    noise: bool = True
    leakage: bool = True
    spacing_m: float = 0.03
    wander_m: float = 0.3  # a step of up to this (x and y) between two held poses; 0 = stand still
    stand_y_m: float = 0.0  # one person holding poses: where they stand sideways (radar_link y, m; 0 = boresight)
    motions: tuple[str, ...] = ()  # motion-capture clips (files or folders): person k follows clip k mod len
    crossing: bool = False  # with motions: people walk across the view in depth bands 0.8 m apart, passing
    motion_rate: float = 1.0  # with motions: every clip played this many times as fast (MotionClip.retimed)
    motion_arms: tuple[str, ...] = ()  # with motions: clip k moves its arms as clip k mod len of these does
    motion_vary_deg: float = 0.0  # with motions: smooth random trunk and arm changes up to this (MotionClip.varied)
    motion_turn_deg: float = 0.0  # with motions: smooth random turns of the heading and path up to this either way
    mount_height_m: float | None = None  # None: the room's radar_height_m (1 m without a room)
    mount_pitch_deg: float = 0.0
    channel_gains: tuple[complex, ...] | None = None  # per virtual channel; None: drawn (below) or none
    channel_phase_deg: float = 0.0  # rms of a random phase error per virtual channel
    channel_gain_db: float = 0.0  # rms of a random gain error per virtual channel
    reflectivity_scale: tuple[float, ...] = ()  # per person (clothing); missing entries 1
    reflector_range_m: float = 0.0  # > 0: a corner reflector on boresight this far away (for `radarpose calibrate`)
    only_person: int | None = None  # of the ``subjects`` drawn, simulate only this one (the same body, place,
    #                                 poses or path, room and noise): what the others change, by comparison

    @property
    def mounting(self) -> Mounting:
        height = self.mount_height_m if self.mount_height_m is not None else (
            self.room.radar_height_m if self.room is not None else 1.0)
        return Mounting(height, self.mount_pitch_deg)


@dataclasses.dataclass
class FrameTruth:
    """Ground truth of one person in one frame."""

    joints: np.ndarray   # [13, 3] radar_link, m
    pose_label: str
    track_id: int


MAX_STAND_Y_M = 2.0  # |SceneSpec.stand_y_m|: about 35 deg off boresight at 3 m


def _placements(subjects: int, rng: np.random.Generator, floor_z: float, stand_y_m: float = 0.0) -> list[Placement]:
    """People 1.6-3.2 m in front of the radar, facing back along its boresight (towards -x) within +-20 deg, at
    least 0.8 m apart sideways; one person ``stand_y_m`` to the side (within 0.15 m)."""
    lateral = np.linspace(-0.9, 0.9, subjects) if subjects > 1 else np.full(subjects, stand_y_m)
    return [Placement(x=float(rng.uniform(1.6, 3.2)), y=float(y + rng.uniform(-0.15, 0.15)),
                      yaw=float(np.pi + np.radians(rng.uniform(-20, 20))), floor_z=floor_z) for y in lateral]


MAX_SUBJECTS = 8
CROSSING_GAP_M = 0.8  # depth between the bands of crossing people
LANE_GAP_M = 0.8  # between the lanes of people who follow clips side by side
MAX_CROSSING = 3  # bands of at least 0.2 m in the floor area's 2.2 m of depth


def _crossing_people(clips, spec: "SceneSpec", floor_z: float) -> list:
    """People who walk across the radar's view, each in a depth band of its own (bands 0.8 m apart), in
    alternate directions: they pass each other on the same bearing, the nearer one hiding the farther."""
    from radarpose_ros.core.sim.motion import CLIP_JOINTS

    if spec.subjects > MAX_CROSSING:
        raise ValueError(f"crossing takes at most {MAX_CROSSING} people (depth bands {CROSSING_GAP_M} m apart)")
    rng = np.random.default_rng([spec.seed, 0xC055])
    depth = FLOOR_AREA_X[1] - FLOOR_AREA_X[0]
    width = (depth - CROSSING_GAP_M * (spec.subjects - 1)) / max(spec.subjects, 1)
    people = []
    for k in range(spec.subjects):
        clip = clips[k % len(clips)]
        pelvis = clip.joints[:, CLIP_JOINTS.index("pelvis"), :2]
        travel = pelvis[-1] - pelvis[0]
        # Turn the clip's net travel onto +y (even people) or -y (odd people).
        yaw = float(np.arctan2(1.0 if k % 2 == 0 else -1.0, 0.0) - np.arctan2(travel[1], travel[0]))
        near = FLOOR_AREA_X[0] + k * (width + CROSSING_GAP_M)
        shape_rng = np.random.default_rng([spec.seed, k, 0xB0D1])
        stature = BodyShape.random(shape_rng).height
        placement, played = fit_placement(clip, stature / clip.stature_m, floor_z, rng, (near, near + width),
                                          FLOOR_AREA_Y, yaw=yaw)
        people.append(ClipPerson(played, shape_rng, floor_z, spacing_m=spec.spacing_m, placement=placement,
                                 stature_m=stature))
    return people


def _chair(person: SimulatedPerson) -> tuple[Box, Box]:
    """A chair under a seated person (core.sim.body's ``sit``): the seat under the thighs and a backrest."""
    shape, placement = person.shape, person.placement
    seat_top = shape.ankle_height + shape.shin - shape.thigh_radius
    depth = 0.85 * shape.thigh + 0.12
    seat = placement.to_radar(np.array([[0.85 * shape.thigh / 2 - 0.06, 0.0, 0.0]]))[0]
    back = placement.to_radar(np.array([[-0.15, 0.0, 0.0]]))[0]
    return (Box((float(seat[0]), float(seat[1]), seat_top / 2), (depth, 0.45, seat_top), 0.05),
            Box((float(back[0]), float(back[1]), seat_top + 0.25), (0.05, 0.45, 0.5), 0.05))


CORNER_REFLECTOR_RCS_M2 = 10.0  # a trihedral of 7 cm edges at 77 GHz


def corner_reflector(range_m: float) -> Scatterers:
    """A corner reflector on the radar's boresight (radar_link x axis), ``range_m`` away."""
    return Scatterers(np.array([[range_m, 0.0, 0.0]]), np.zeros((1, 3)), np.array([CORNER_REFLECTOR_RCS_M2]))


def channel_gains(spec: SceneSpec, channels: int) -> np.ndarray | None:
    """The complex gain of every virtual channel of the simulated board (None: ideal)."""
    if spec.channel_gains is not None:
        gains = np.asarray(spec.channel_gains, dtype=np.complex128)
        if gains.shape != (channels,):
            raise ValueError(f"channel_gains needs {channels} values (one per virtual channel), got {gains.size}")
        return gains
    if spec.channel_phase_deg <= 0 and spec.channel_gain_db <= 0:
        return None
    rng = np.random.default_rng([spec.seed, 0xCA1])
    phase = np.radians(rng.normal(0.0, spec.channel_phase_deg, channels))
    gain = 10 ** (rng.normal(0.0, spec.channel_gain_db, channels) / 20)
    return gain * np.exp(1j * phase)


class SimulatedScene:
    """Frames and ground truth of a simulated session (see the module docstring)."""

    def __init__(self, config: RadarConfig, spec: SceneSpec = SceneSpec()):
        if not 0 <= spec.subjects <= MAX_SUBJECTS:
            raise ValueError(f"subjects must be 0 to {MAX_SUBJECTS} (people stand at least 0.8 m apart)")
        if not (np.isfinite(spec.stand_y_m) and abs(spec.stand_y_m) <= MAX_STAND_Y_M):
            raise ValueError(f"stand_y_m must be -{MAX_STAND_Y_M:g} to {MAX_STAND_Y_M:g} m, got {spec.stand_y_m}")
        if spec.stand_y_m and (spec.subjects != 1 or spec.motions):
            raise ValueError("stand_y_m places one person holding poses (subjects 1, no motions)")
        self.config = config
        self.spec = spec
        self.mounting = spec.mounting
        rng = np.random.default_rng(spec.seed)
        room = spec.room
        if room is not None and room.radar_height_m != self.mounting.height_m:
            room = dataclasses.replace(room, radar_height_m=self.mounting.height_m)
        floor_z = -self.mounting.height_m
        clips = load_clips(spec.motions, spec.duration_s, spec.seed) if spec.motions else []
        if spec.motion_arms and not clips:
            raise ValueError("motion_arms needs motion clips (motions) whose arms they replace")
        donors = load_clips(spec.motion_arms, spec.duration_s, spec.seed + 1) if spec.motion_arms else []
        if donors:
            clips = [clip.with_arms_of(donors[k % len(donors)]) for k, clip in enumerate(clips)]
        if spec.motion_vary_deg or spec.motion_turn_deg:
            if not clips:
                raise ValueError("motion_vary_deg and motion_turn_deg change motion clips: give motions")
            clips = [clip.varied(spec.seed + k, spec.motion_vary_deg, spec.motion_turn_deg)
                     for k, clip in enumerate(clips)]
        if spec.motion_rate != 1.0:
            clips = [clip.retimed(spec.motion_rate) for clip in clips]
        if spec.crossing and not clips:
            raise ValueError("crossing needs motion clips (motions) for the people to walk")
        if clips and spec.crossing:
            self.people = _crossing_people(clips, spec, floor_z)
        elif clips:
            clip_rng = np.random.default_rng([spec.seed, 0x3C4])
            # One lane of the floor area per person, 0.8 m between lanes: people at least 0.8 m apart.
            lanes = np.linspace(FLOOR_AREA_Y[0], FLOOR_AREA_Y[1], spec.subjects + 1)
            gap = LANE_GAP_M / 2 if spec.subjects > 1 else 0.0
            self.people = [ClipPerson(clips[k % len(clips)], clip_rng, floor_z, spacing_m=spec.spacing_m,
                                      area_x=FLOOR_AREA_X, area_y=(float(lanes[k]) + gap, float(lanes[k + 1]) - gap))
                           for k in range(spec.subjects)]
        else:
            seated = "sit" in spec.poses
            self.people = [SimulatedPerson(rng, spec.poses, spec.duration_s, placement, spacing_m=spec.spacing_m,
                                           wander_m=spec.wander_m if spec.subjects <= 1 and not seated else 0.0)
                           for placement in _placements(spec.subjects, rng, floor_z, spec.stand_y_m)]
        for person, scale in zip(self.people, spec.reflectivity_scale):
            person.scale_reflectivity(scale)
        self._track_ids = list(range(len(self.people)))
        if spec.only_person is not None:
            if not 0 <= spec.only_person < spec.subjects:
                raise ValueError(f"only_person must be one of the {spec.subjects} subjects (0 to {spec.subjects - 1})")
            self.people = [self.people[spec.only_person]]
            self._track_ids = [spec.only_person]
        self.simulator = FmcwSimulator(config, spec.front_end, seed=spec.seed, noise=spec.noise,
                                       leakage=spec.leakage,
                                       channel_gains=channel_gains(spec, config.num_virtual_channels))
        self._floor_z = floor_z
        if room is not None:
            if "sit" in spec.poses and not clips:
                chairs = tuple(box for person in self.people for box in _chair(person))
                room = dataclasses.replace(room, furniture=room.furniture + chairs)
            clutter = self._to_radar(room_scatterers(room, rng))
            self.simulator.add_static(direct_paths(clutter, config, spec.front_end))
            self.clutter_count = len(clutter)
        else:
            self.clutter_count = 0
        if spec.reflector_range_m > 0:
            self.simulator.add_static(direct_paths(corner_reflector(spec.reflector_range_m), config, spec.front_end))

    def _to_radar(self, scatterers: Scatterers) -> Scatterers:
        """Scatterers of the level frame -> radar_link (the board's pitch)."""
        if self.mounting.pitch_deg == 0.0:
            return scatterers
        return Scatterers(self.mounting.level_to_radar(scatterers.positions),
                          self.mounting.level_to_radar(scatterers.velocities), scatterers.rcs_m2)

    @property
    def frames(self) -> int:
        return int(np.floor(self.spec.duration_s / self.config.frame_period_s))

    def frame_time_s(self, index: int) -> float:
        """Session time of frame ``index``: the middle of its chirps."""
        return index * self.config.frame_period_s + 0.5 * self.config.active_frame_time_s

    def paths(self, index: int) -> tuple[Paths, list[FrameTruth]]:
        """The propagation paths of frame ``index`` (people, their floor bounces; the room's static paths
        are added by the simulator) and every person's ground truth at the frame's time."""
        t = self.frame_time_s(index)
        paths, truths = [], []
        for track, person in zip(self._track_ids, self.people):
            scatterers, joints, label = person.state(t)
            scatterers = self._to_radar(scatterers)
            paths.append(direct_paths(scatterers, self.config, self.spec.front_end))
            if self.spec.multipath:
                paths.append(floor_bounce_paths(scatterers, self.config, self.spec.front_end, self._floor_z,
                                                self.spec.floor_reflection, self.mounting.floor_normal_radar))
            truths.append(FrameTruth(self.mounting.level_to_radar(joints) if self.mounting.pitch_deg else joints,
                                     label, track))
        return Paths.concatenate(paths), truths

    def frame(self, index: int) -> tuple[np.ndarray, list[FrameTruth]]:
        """(int16 LVDS words of frame ``index``, ground truth per person)."""
        paths, truths = self.paths(index)
        return self.simulator.frame_words(paths, index), truths

    def frame_source(self, cycle: int | None = None, prerender: bool = False):
        """A fake-DCA frame source: frame k -> LVDS bytes of frame k (mod ``cycle`` frames, default the session).

        ``prerender`` makes every frame of the cycle first (0.25 MB each for the study's configuration).
        """
        cycle = cycle or max(1, self.frames)
        if prerender:
            frames = [self.frame(k)[0].tobytes() for k in range(cycle)]
            return lambda k: frames[k % cycle]
        return lambda k: self.frame(k % cycle)[0].tobytes()


def randomised_spec(seed: int, duration_s: float = 20.0, motions: tuple[str, ...] = (),
                    poses: tuple[str, ...] = STUDY_POSES, subjects: int = 1) -> SceneSpec:
    """A session of ``subjects`` people (one by default) with everything a real room and board vary drawn at
    random from ``seed``:

    room size (back wall 3.5-7 m, side walls 1.8-4 m, ceiling 2.3-3.2 m), wall and floor materials,
    furniture (0-4 boxes of wood or metal along the walls), floor multipath (on in 90 % of sessions,
    reflection 0.15-0.5), radar mounting height 0.5-2.0 m and pitch -20 to +10 deg, the board's residual
    channel errors after calibration (phase rms 0-8 deg, gain rms 0-1 dB), the receiver's noise figure
    (12-18 dB) and the clothing's reflectivity (x 0.6-1.5, per person). ``motions`` (clips) or ``poses`` drive
    the people; several stand or follow their clips side by side as in any scene (SimulatedScene). The draws
    for one person do not depend on ``subjects`` beyond the second person's clothing.
    """
    rng = np.random.default_rng([seed, 0x7A2D])
    height = float(rng.uniform(0.5, 2.0))
    back, side = float(rng.uniform(3.5, 7.0)), float(rng.uniform(1.8, 4.0))
    furniture = []
    for _ in range(int(rng.integers(0, 5))):
        size = (float(rng.uniform(0.3, 1.2)), float(rng.uniform(0.3, 1.5)), float(rng.uniform(0.4, 2.0)))
        along_back = rng.random() < 0.4
        x = back - size[0] / 2 - 0.05 if along_back else float(rng.uniform(1.0, back - 0.5))
        y = float(rng.uniform(-side + 0.5, side - 0.5)) if along_back else float(
            rng.choice([-1, 1]) * (side - size[1] / 2 - 0.05))
        furniture.append(Box((float(x), y, size[2] / 2), size, float(rng.choice([0.05, 0.1, 0.3]))))
    room = Room(radar_height_m=height, back_wall_x_m=back, side_wall_y_m=side,
                ceiling_height_m=float(max(rng.uniform(2.3, 3.2), height + 0.3)),
                wall_reflectivity=float(rng.uniform(0.01, 0.1)), floor_reflectivity=float(rng.uniform(0.005, 0.03)),
                furniture=tuple(furniture))
    return SceneSpec(duration_s=duration_s, seed=seed, subjects=subjects, poses=poses, room=room,
                     multipath=bool(rng.random() < 0.9), floor_reflection=float(rng.uniform(0.15, 0.5)),
                     front_end=FrontEnd(noise_figure_db=float(rng.uniform(12, 18))), motions=tuple(motions),
                     mount_height_m=height, mount_pitch_deg=float(rng.uniform(-20, 10)),
                     channel_phase_deg=float(rng.uniform(0, 8)), channel_gain_db=float(rng.uniform(0, 1)),
                     reflectivity_scale=(float(rng.uniform(0.6, 1.5)),)
                     + tuple(float(v) for v in rng.uniform(0.6, 1.5, max(subjects - 1, 0))))
