"""A simulated session: a room, people in it, the radar beside them -> raw frames + ground truth. No ROS import.

``SimulatedScene(config, SceneSpec(...))`` places ``subjects`` people in a
furnished room in front of the radar (the study's set-up: the radar 1 m above
the floor, people 1.5-3.5 m away, facing it) and makes frame ``k`` on demand:
the int16 LVDS words of the DCA1000 and, per person, the 13 joints in
``radar_link`` with the pose label. Everything is deterministic for the seed,
frame by frame (any frame can be made on its own, in any order).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.body import STUDY_POSES, Placement, SimulatedPerson
from radarpose_ros.core.fmcw_sim import FmcwSimulator, FrontEnd, Paths, Scatterers, direct_paths, floor_bounce_paths
from radarpose_ros.core.radar_config import RadarConfig


@dataclasses.dataclass(frozen=True)
class Box:
    """An axis-aligned box of furniture: centre (x, y, z) and size (dx, dy, dz) in radar_link, m."""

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
    ceiling_z_m: float = 1.6          # above the radar
    wall_reflectivity: float = 0.03
    floor_reflectivity: float = 0.01
    spacing_m: float = 0.12
    furniture: tuple[Box, ...] = (
        Box((4.2, 1.8, -0.62), (0.8, 1.2, 0.76)),    # a table against the left wall
        Box((3.6, -2.3, -0.55), (0.5, 0.5, 0.9)),    # a chair on the right
        Box((5.2, -0.6, -0.1), (0.5, 1.6, 1.8)),     # a cabinet by the back wall
    )

    @property
    def floor_z_m(self) -> float:
        return -self.radar_height_m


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
        c, half = np.asarray(box.centre, float), np.asarray(box.size, float) / 2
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


@dataclasses.dataclass
class FrameTruth:
    """Ground truth of one person in one frame."""

    joints: np.ndarray   # [13, 3] radar_link, m
    pose_label: str
    track_id: int


def _placements(subjects: int, rng: np.random.Generator, floor_z: float) -> list[Placement]:
    """People 1.5-3.5 m in front of the radar, facing it within +-20 deg, at least 0.8 m apart sideways."""
    lateral = np.linspace(-0.9, 0.9, subjects) if subjects > 1 else np.zeros(1)
    return [Placement(x=float(rng.uniform(1.6, 3.2)), y=float(y + rng.uniform(-0.15, 0.15)),
                      yaw=float(np.pi + np.radians(rng.uniform(-20, 20))), floor_z=floor_z) for y in lateral]


class SimulatedScene:
    """Frames and ground truth of a simulated session (see the module docstring)."""

    def __init__(self, config: RadarConfig, spec: SceneSpec = SceneSpec()):
        if spec.subjects < 0:
            raise ValueError("subjects must be 0 or more")
        self.config = config
        self.spec = spec
        rng = np.random.default_rng(spec.seed)
        floor_z = spec.room.floor_z_m if spec.room is not None else -1.0
        self.people = [SimulatedPerson(rng, spec.poses, spec.duration_s, placement, spacing_m=spec.spacing_m,
                                       wander_m=spec.wander_m if spec.subjects <= 1 else 0.0)
                       for placement in _placements(spec.subjects, rng, floor_z)]
        self.simulator = FmcwSimulator(config, spec.front_end, seed=spec.seed, noise=spec.noise,
                                       leakage=spec.leakage)
        self._floor_z = floor_z
        if spec.room is not None:
            clutter = room_scatterers(spec.room, rng)
            self.simulator.add_static(direct_paths(clutter, config, spec.front_end))
            self.clutter_count = len(clutter)
        else:
            self.clutter_count = 0

    @property
    def frames(self) -> int:
        return int(np.floor(self.spec.duration_s / self.config.frame_period_s))

    def frame_time_s(self, index: int) -> float:
        """Session time of frame ``index``: the middle of its chirps."""
        return index * self.config.frame_period_s + 0.5 * self.config.active_frame_time_s

    def paths(self, index: int) -> tuple[Paths, list[FrameTruth]]:
        t = self.frame_time_s(index)
        paths, truths = [], []
        for track, person in enumerate(self.people):
            scatterers, joints, label = person.state(t)
            paths.append(direct_paths(scatterers, self.config, self.spec.front_end))
            if self.spec.multipath:
                paths.append(floor_bounce_paths(scatterers, self.config, self.spec.front_end, self._floor_z,
                                                self.spec.floor_reflection))
            truths.append(FrameTruth(joints, label, track))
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
