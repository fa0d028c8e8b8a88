"""Tracks of people on the floor plane over frames. No ROS import.

One constant-velocity Kalman filter per person, state (x, y, vx, vy) in the canonical frame of the
mounting, measurements the candidates' centres (core.pose.people). Every frame:

1. every track is predicted to the frame's time;
2. tracks and measurements are paired by the Hungarian method (scipy's linear_sum_assignment) on the
   Mahalanobis distance, within a gate (``gate``: chi-square of 2 degrees of freedom, 99 % by default)
   and ``max_distance_m``;
3. a paired track is updated; an unpaired measurement starts a tentative track; a tentative track is
   confirmed after ``confirm_hits`` hits of which ``confirm_moving_hits`` were moving (core.pose.people
   ``Candidate.moving``: a new person must have moved; a table or a cabinet stays tentative, unpublished,
   for as long as it is seen) and dropped at its first miss before that; without motion information
   every hit moves; once confirmed, a person may hold still for any time; a confirmed track coasts on
   its prediction and is dropped after ``max_missed`` frames without a measurement (30: a
   second at 30 frames/s), so a person hidden for up to that long keeps the same ``track_id``.

``update`` returns the confirmed tracks, each with the index of its measurement of this frame (None
while it coasts).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclasses.dataclass(frozen=True)
class TrackerParams:
    confirm_hits: int = 5
    confirm_moving_hits: int = 2  # of those hits, how many must have been moving
    max_missed: int = 30
    gate: float = 9.21  # chi-square, 2 dof, 99 %
    max_distance_m: float = 1.0
    measurement_std_m: float = 0.1
    acceleration_std_m_s2: float = 2.0  # the process noise: how fast a walking person changes velocity
    initial_speed_std_m_s: float = 1.0


@dataclasses.dataclass
class Track:
    track_id: int
    state: np.ndarray  # [4] x, y, vx, vy
    covariance: np.ndarray  # [4, 4]
    hits: int = 1
    moving_hits: int = 0
    missed: int = 0
    confirmed: bool = False
    measurement: int | None = None  # index of this frame's measurement, None while coasting

    @property
    def position(self) -> np.ndarray:
        """[2] the filtered floor-plane position (x, y), m."""
        return self.state[:2].copy()

    @property
    def velocity(self) -> np.ndarray:
        """[2] the filtered floor-plane velocity, m/s."""
        return self.state[2:].copy()


_H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])


class PersonTracker:
    def __init__(self, params: TrackerParams = TrackerParams()):
        self.params = params
        self.tracks: list[Track] = []
        self._next_id = 1
        self._time_s: float | None = None

    def reset(self) -> None:
        self.tracks = []
        self._time_s = None

    def update(self, time_s: float, measurements: np.ndarray, moving: np.ndarray | None = None) -> list[Track]:
        """Advance to ``time_s`` with this frame's measurements ([K, 2] x, y) and whether each one moves ([K]
        bool; core.pose.people.Candidate.moving; None: all do); the confirmed tracks."""
        measurements = np.asarray(measurements, dtype=np.float64).reshape(-1, 2)
        moves = (np.ones(len(measurements), dtype=bool) if moving is None
                 else np.asarray(moving, dtype=bool).reshape(-1))
        dt = 0.0 if self._time_s is None else time_s - self._time_s
        if dt < 0 or dt > 2.0:  # time went backwards, or a long gap: nothing carries over
            self.reset()
            dt = 0.0
        self._time_s = time_s
        for track in self.tracks:
            self._predict(track, dt)
            track.measurement = None
        pairs = self._assign(measurements)
        paired_tracks = set()
        paired_measurements = set()
        for t, m in pairs:
            track = self.tracks[t]
            self._correct(track, measurements[m])
            track.hits += 1
            track.moving_hits += int(moves[m])
            track.missed = 0
            track.measurement = m
            track.confirmed = track.confirmed or self._confirms(track)
            paired_tracks.add(t)
            paired_measurements.add(m)
        kept = []
        for index, track in enumerate(self.tracks):
            if index not in paired_tracks:
                track.missed += 1
                if not track.confirmed or track.missed > self.params.max_missed:
                    continue
            kept.append(track)
        for m in range(len(measurements)):
            if m not in paired_measurements:
                kept.append(self._birth(measurements[m], m, bool(moves[m])))
        self.tracks = kept
        return [track for track in self.tracks if track.confirmed]

    # --- the filter ---
    def _predict(self, track: Track, dt: float) -> None:
        if dt <= 0:
            return
        f = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float64)
        q = self.params.acceleration_std_m_s2 ** 2
        g = np.array([[dt * dt / 2, 0], [0, dt * dt / 2], [dt, 0], [0, dt]])
        track.state = f @ track.state
        track.covariance = f @ track.covariance @ f.T + q * (g @ g.T)

    def _innovation(self, track: Track) -> np.ndarray:
        return _H @ track.covariance @ _H.T + np.eye(2) * self.params.measurement_std_m ** 2

    def _correct(self, track: Track, z: np.ndarray) -> None:
        s = self._innovation(track)
        gain = track.covariance @ _H.T @ np.linalg.inv(s)
        track.state = track.state + gain @ (z - _H @ track.state)
        track.covariance = (np.eye(4) - gain @ _H) @ track.covariance

    def _assign(self, measurements: np.ndarray) -> list[tuple[int, int]]:
        if not self.tracks or not len(measurements):
            return []
        cost = np.full((len(self.tracks), len(measurements)), 1e6)
        for t, track in enumerate(self.tracks):
            s_inv = np.linalg.inv(self._innovation(track))
            d = measurements - track.state[:2]
            mahalanobis = np.einsum("ki,ij,kj->k", d, s_inv, d)
            ok = (mahalanobis <= self.params.gate) & (np.hypot(d[:, 0], d[:, 1]) <= self.params.max_distance_m)
            # Confirmed tracks first: a tentative one never takes a measurement a confirmed one could have.
            cost[t, ok] = mahalanobis[ok] + (0.0 if track.confirmed else 1e3)
        rows, cols = linear_sum_assignment(cost)
        return [(int(r), int(c)) for r, c in zip(rows, cols) if cost[r, c] < 1e6]

    def _confirms(self, track: Track) -> bool:
        # Moving hits are some of the hits: never more needed than confirm_hits.
        moving = min(self.params.confirm_moving_hits, self.params.confirm_hits)
        return track.hits >= self.params.confirm_hits and track.moving_hits >= moving

    def _birth(self, z: np.ndarray, index: int, moving: bool) -> Track:
        p = self.params
        covariance = np.diag([p.measurement_std_m ** 2] * 2 + [p.initial_speed_std_m_s ** 2] * 2)
        track = Track(self._next_id, np.array([z[0], z[1], 0.0, 0.0]), covariance, measurement=index,
                      moving_hits=int(moving))
        track.confirmed = self._confirms(track)
        self._next_id += 1
        return track
