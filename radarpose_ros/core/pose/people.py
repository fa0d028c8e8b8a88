"""People in a point cloud: the windowed cloud cut into person candidates. No ROS import.

Works in the canonical frame of the mounting (core.radar.mounting: level, the floor 1 m below the radar,
x along the floor away from the radar), where people stand upright on the floor plane:

1. the points are binned on the floor plane (``cell_m`` squares) and the occupied cells that lie
   within ``cluster_radius_m`` of one another are joined (a dilation, then connected components):
   a person's arms and legs stay with the body; a component holding two torsos (people whose arms
   touch) is split: its smoothed point density has two peaks at least ``split_min_separation_m``
   apart, the second at least ``split_min_density`` of the first, and each point goes to the nearer;
2. a candidate needs ``min_points`` points and a height extent (top minus bottom of its points) of
   ``min_height_m``: a lone reflection or a patch of the floor is not a person. Each candidate says
   whether it moves (``Candidate.moving``: at least ``min_moving_points`` of its points with a radial
   velocity of at least ``moving_m_s``, or a ``micro_motion`` of at least ``min_micro_motion``: a still
   point whose echo's phase moved, as a breathing, swaying person's does and furniture's never,
   core.dsp.pointcloud); whether it is a person is for the tracker to say
   (core.pose.tracking: a new person must have moved), since a still person and a table look alike in
   one window: a still target spreads into the Doppler bins next to zero (the Hann window's main lobe),
   so ``moving_m_s`` must lie beyond one velocity bin of the .cfg (0.27 m/s for
   config/awr1843_pose.cfg), and the Doppler resolution cannot see breathing. A count, not a share: a
   table or a floor patch next to a moving person gets a few tens of moving points from the person's
   range sidelobes;
3. a floor-bounce ghost of a person (core.sim.fmcw: the path via the floor is longer, so its
   points lie farther along the same bearing, and weaker) is dropped: a candidate behind a stronger
   one within ``ghost_bearing_deg``, farther by at most ``ghost_max_gap_m``, with less than
   ``ghost_power_ratio`` of its total intensity.

``segment`` returns the candidates strongest first.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage


@dataclasses.dataclass(frozen=True)
class SegmentParams:
    cell_m: float = 0.1
    cluster_radius_m: float = 0.25
    min_points: int = 150
    min_height_m: float = 0.5
    moving_m_s: float = 0.4  # beyond the zero Doppler bin's neighbours (a still target's leakage)
    min_moving_points: int = 40  # moving points (moving_m_s or faster, or min_micro_motion) that make it moving
    min_micro_motion: float = 0.3  # a still point's phase incoherence that counts as moving (a person ~0.6-0.8)
    ghost_bearing_deg: float = 12.0
    ghost_max_gap_m: float = 3.0
    ghost_power_ratio: float = 0.35
    split_min_separation_m: float = 0.6  # two torsos this far apart in one component are two people
    split_min_density: float = 0.3  # a second torso's density, relative to the component's densest


@dataclasses.dataclass
class Candidate:
    """One person candidate: its points (indices into the cloud), where it stands and how strong it is."""

    indices: np.ndarray  # int64 [n]
    centre: np.ndarray  # [2] x, y on the floor plane (median of its points), m
    height_extent_m: float
    power: float  # sum of the points' intensity
    moving_points: int = 0  # its moving points (0 when the cloud says nothing of motion)
    moving: bool = True  # at least min_moving_points of them (True when the cloud has no velocity)

    @property
    def points(self) -> int:
        return len(self.indices)


def segment(xyz: np.ndarray, intensity: np.ndarray | None = None, params: SegmentParams = SegmentParams(),
            velocity: np.ndarray | None = None, micro_motion: np.ndarray | None = None) -> list[Candidate]:
    """Person candidates of a cloud (``xyz`` [N, 3] in the canonical frame), strongest first, each saying
    whether it moves (``velocity``: radial, m/s, and ``micro_motion``, core.dsp.pointcloud, where the cloud
    has it; without velocity every candidate counts as moving)."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    power_of = np.ones(len(xyz)) if intensity is None else np.asarray(intensity, dtype=np.float64)
    moving = None if velocity is None else np.abs(np.asarray(velocity, dtype=np.float64)) >= params.moving_m_s
    if moving is not None and micro_motion is not None:
        moving |= np.asarray(micro_motion, dtype=np.float64) >= params.min_micro_motion
    if len(xyz) < params.min_points:
        return []
    lo = xyz[:, :2].min(axis=0)
    cells = np.floor((xyz[:, :2] - lo) / params.cell_m).astype(np.int64)
    shape = cells.max(axis=0) + 1
    occupied = np.zeros(shape, dtype=bool)
    occupied[cells[:, 0], cells[:, 1]] = True
    reach = max(1, int(round(params.cluster_radius_m / params.cell_m)))
    disk = np.add.outer(np.arange(-reach, reach + 1) ** 2, np.arange(-reach, reach + 1) ** 2) <= reach ** 2
    # Cells within the radius of one another touch once each is grown by half the radius.
    half = max(1, reach // 2)
    grown = ndimage.binary_dilation(occupied, structure=disk[reach - half:reach + half + 1,
                                                             reach - half:reach + half + 1])
    labels, count = ndimage.label(grown, structure=np.ones((3, 3), dtype=bool))
    point_labels = labels[cells[:, 0], cells[:, 1]]
    order = np.argsort(point_labels, kind="stable")
    bounds = np.searchsorted(point_labels[order], np.arange(1, count + 2))
    density = ndimage.gaussian_filter(np.bincount(cells[:, 0] * shape[1] + cells[:, 1],
                                                  minlength=int(shape[0] * shape[1])).reshape(shape).astype(float),
                                      sigma=0.15 / params.cell_m)
    groups = []
    for k in range(count):
        indices = order[bounds[k]:bounds[k + 1]]
        if len(indices) >= params.min_points:
            groups.extend(_split(indices, cells, xyz[:, 2], density, labels == k + 1, params))
    candidates = []
    for indices in groups:
        if len(indices) < params.min_points:
            continue
        z = xyz[indices, 2]
        extent = float(np.percentile(z, 98) - np.percentile(z, 2))
        if extent < params.min_height_m:
            continue
        count = 0 if moving is None else int(moving[indices].sum())
        candidates.append(Candidate(indices, np.median(xyz[indices, :2], axis=0), extent,
                                    float(power_of[indices].sum()), count,
                                    moving is None or count >= params.min_moving_points))
    candidates.sort(key=lambda c: -c.power)
    return _without_ghosts(candidates, params)


def _split(indices: np.ndarray, cells: np.ndarray, z: np.ndarray, density: np.ndarray, component: np.ndarray,
           params: SegmentParams) -> list[np.ndarray]:
    """One component's points, as one group per torso (density peak) it holds: only parts that are each
    a person (points, height extent) make a split; an arm's peak goes back to its body."""
    if not np.isfinite(params.split_min_separation_m):
        return [indices]
    inside = np.where(component, density, 0.0)
    size = max(3, int(round(params.split_min_separation_m / params.cell_m)) | 1)
    peaks = np.argwhere((inside == ndimage.maximum_filter(inside, size=size)) & (inside > 0))
    if len(peaks) < 2:
        return [indices]
    strength = inside[peaks[:, 0], peaks[:, 1]]
    order = np.argsort(-strength)
    chosen: list[np.ndarray] = []
    for p in peaks[order]:
        if inside[p[0], p[1]] < params.split_min_density * strength.max():
            break
        if all(np.hypot(*(p - q)) * params.cell_m >= params.split_min_separation_m for q in chosen):
            chosen.append(p)
    if len(chosen) < 2:
        return [indices]
    torsos = np.array(chosen)
    nearest = np.argmin(((cells[indices][:, None, :] - torsos[None, :, :]) ** 2).sum(axis=2), axis=1)
    parts = [indices[nearest == j] for j in range(len(torsos))]
    people = [part for part in parts if len(part) >= params.min_points
              and np.percentile(z[part], 98) - np.percentile(z[part], 2) >= params.min_height_m]
    if len(people) < 2:
        return [indices]
    if len(people) < len(parts):  # the parts that are no person go to the nearest person
        centres = np.array([np.median(cells[part], axis=0) for part in people])
        rest = np.concatenate([part for part in parts if not any(part is q for q in people)])
        home = np.argmin(((cells[rest][:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)
        people = [np.sort(np.concatenate([part, rest[home == j]])) for j, part in enumerate(people)]
    return people


def _without_ghosts(candidates: list[Candidate], params: SegmentParams) -> list[Candidate]:
    kept: list[Candidate] = []
    for candidate in candidates:  # strongest first: a ghost is always weaker than its person
        x, y = candidate.centre
        bearing, distance = np.degrees(np.arctan2(y, x)), float(np.hypot(x, y))
        ghost = False
        for person in kept:
            px, py = person.centre
            p_bearing, p_distance = np.degrees(np.arctan2(py, px)), float(np.hypot(px, py))
            if (abs(bearing - p_bearing) <= params.ghost_bearing_deg
                    and 0 < distance - p_distance <= params.ghost_max_gap_m
                    and candidate.power < params.ghost_power_ratio * person.power):
                ghost = True
                break
        if not ghost:
            kept.append(candidate)
    return kept


SHARE_RADIUS_M = 0.7  # a person's share of a cloud: at most this far from them on the floor plane


def person_shares(xy: np.ndarray, positions: np.ndarray, radius_m: float = SHARE_RADIUS_M) -> list[np.ndarray]:
    """Indices of each person's share of a cloud, given where the people are: the points [N, 2] (floor plane)
    nearer to them than to anyone else of ``positions`` [P, 2] and within ``radius_m`` of them. With the true
    positions this is the best split a segmentation could make: training data of several people
    (offline.dataset.dataset_from_simulation) and the diagnostic tools/people_split.py use it."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if not len(positions):
        return []
    distance = np.linalg.norm(xy[:, None, :] - positions[None], axis=2)  # [N, P]
    nearest = distance.argmin(axis=1) if len(xy) else np.zeros(0, dtype=np.int64)
    return [np.flatnonzero((nearest == p) & (distance[:, p] < radius_m)) for p in range(len(positions))]
