"""Pose error metrics exactly as the study defines them (thesis equations 3.9-3.11). No ROS import.

For N frames of J joints, predictions P and ground truth G in metres ([N, J, 3]):

- PJE (per-joint error) of joint j: the mean over frames of the Euclidean distance
  ``|P_nj - G_nj|``;
- MPJPE: the mean of the Euclidean distance over all frames and joints;
- MAE: the mean absolute coordinate error over frames, joints and axes; also per axis.

Not the study's, for telling where an error comes from: the *centre error* is the distance between the
two skeletons' centres (the mean of their joints), the *centred MPJPE* the MPJPE once each estimate is
moved onto the true centre (its shape and posture alone).

Joints whose ground truth is missing (``valid`` False, e.g. confidence 0) are left
out of every mean.
"""
from __future__ import annotations

import numpy as np


def _check(predicted: np.ndarray, truth: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray,
                                                                                        np.ndarray]:
    predicted, truth = np.asarray(predicted, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    if predicted.shape != truth.shape or predicted.ndim != 3 or predicted.shape[-1] != 3:
        raise ValueError(f"predictions {predicted.shape} and truth {truth.shape} must both be [frames, joints, 3]")
    valid = np.ones(truth.shape[:2], dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    if valid.shape != truth.shape[:2]:
        raise ValueError(f"valid must be [frames, joints] = {truth.shape[:2]}, got {valid.shape}")
    return predicted, truth, valid


def joint_errors(predicted, truth) -> np.ndarray:
    """[frames, joints] Euclidean error of every joint, m."""
    return np.linalg.norm(np.asarray(predicted, float) - np.asarray(truth, float), axis=-1)


def mpjpe(predicted, truth, valid=None) -> float:
    """Mean per-joint position error, m (thesis eq. 3.9): [frames, 13, 3] each, ``valid`` [frames, 13]."""
    predicted, truth, valid = _check(predicted, truth, valid)
    return float(joint_errors(predicted, truth)[valid].mean())


def mae(predicted, truth, valid=None) -> float:
    """Mean absolute error over the valid joints' coordinates, m (thesis eq. 3.11)."""
    predicted, truth, valid = _check(predicted, truth, valid)
    return float(np.abs(predicted - truth)[valid].mean())


def mae_per_axis(predicted, truth, valid=None) -> np.ndarray:
    """[3] mean absolute error along x, y, z, m."""
    predicted, truth, valid = _check(predicted, truth, valid)
    return np.abs(predicted - truth)[valid].mean(axis=0)


def pje(predicted, truth, valid=None) -> np.ndarray:
    """[joints] mean Euclidean error of each joint over the frames, m (NaN for a joint never valid)."""
    predicted, truth, valid = _check(predicted, truth, valid)
    errors = np.where(valid, joint_errors(predicted, truth), 0.0)
    counts = valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, errors.sum(axis=0) / counts, np.nan)


def pje_per_label(predicted, truth, labels, valid=None) -> dict[str, np.ndarray]:
    """{pose label: [joints] PJE over the frames with that label}."""
    predicted, truth, valid = _check(predicted, truth, valid)
    labels = np.asarray(labels)
    return {str(label): pje(predicted[labels == label], truth[labels == label], valid[labels == label])
            for label in np.unique(labels)}


def _centres(joints: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """[frames, 3] mean of each frame's valid joints (NaN for a frame with none)."""
    counts = valid.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(valid[..., None], joints, 0.0).sum(axis=1) / counts


def centre_error(predicted, truth, valid=None) -> float:
    """Mean distance between the estimated and the true skeleton's centre (mean of the valid joints), m."""
    predicted, truth, valid = _check(predicted, truth, valid)
    distances = np.linalg.norm(_centres(predicted, valid) - _centres(truth, valid), axis=-1)
    return float(distances[valid.any(axis=1)].mean())


def centre_error_per_axis(predicted, truth, valid=None) -> np.ndarray:
    """[3] root-mean-square of the centre's error along x, y and z (m): which way the skeleton sits wrong."""
    predicted, truth, valid = _check(predicted, truth, valid)
    errors = (_centres(predicted, valid) - _centres(truth, valid))[valid.any(axis=1)]
    return np.sqrt(np.mean(errors ** 2, axis=0))


def centred_mpjpe(predicted, truth, valid=None) -> float:
    """MPJPE after moving every estimate onto the true centre: the error of shape and posture alone, m."""
    predicted, truth, valid = _check(predicted, truth, valid)
    shift = _centres(truth, valid) - _centres(predicted, valid)
    return mpjpe(predicted + np.nan_to_num(shift)[:, None, :], truth, valid)


# Several people (the multi-person issue): estimated and true people matched frame by frame.
PEOPLE_GATE_M = 0.5  # a match's largest pelvis distance in the floor plane


def pelvis_xy(joints: np.ndarray) -> np.ndarray:
    """[..., 2] floor-plane position of skeletons [..., 13, 3]: the mean of the two hips (radar_link)."""
    from radarpose_ros.core.pose.skeleton import JOINT_INDEX

    joints = np.asarray(joints, dtype=np.float64)
    return joints[..., [JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"]], :2].mean(axis=-2)


class PeopleScore:
    """Found, missed and false people, identity switches and the MPJPE of the people found, over a stream.

    Every frame (``add``), true and estimated people are matched by the Hungarian method on their pelvis
    distance in the floor plane; a pair farther apart than ``gate_m`` is no match. A true person without a
    match is missed; a frame with an estimate left unmatched has a false person; a true person whose
    matched ``track_id`` differs from the one it last had is an identity switch. ``summary`` gives the
    figures ``radarpose evaluate --json`` reports for several people.
    """

    def __init__(self, gate_m: float = PEOPLE_GATE_M):
        self.gate_m = float(gate_m)
        self.frames = self.person_frames = self.found = self.false_frames = self.id_switches = 0
        self._errors: list[float] = []
        self._last_track: dict[int, int] = {}

    def new_stream(self) -> None:
        """The next frames are of another recording: its people and tracks are not the last one's (no
        identity switch is counted across the boundary); the figures go on adding up."""
        self._last_track.clear()

    def add(self, truths: list[tuple[int, np.ndarray]],
            estimates: list[tuple[int, np.ndarray]]) -> list[tuple[int, int]]:
        """One frame: ``truths`` as (person id, joints [13, 3]), ``estimates`` as (track_id, joints [13, 3]).
        Returns the matches as (index in ``truths``, index in ``estimates``)."""
        from scipy.optimize import linear_sum_assignment

        self.frames += 1
        self.person_frames += len(truths)
        matches: list[tuple[int, int]] = []
        if truths and estimates:
            true_xy = pelvis_xy(np.array([j for _, j in truths]))
            est_xy = pelvis_xy(np.array([j for _, j in estimates]))
            cost = np.linalg.norm(true_xy[:, None] - est_xy[None], axis=2)
            for row, col in zip(*linear_sum_assignment(cost)):
                if cost[row, col] > self.gate_m:
                    continue
                matches.append((int(row), int(col)))
                person, truth = truths[row]
                track, joints = estimates[col]
                self._errors.append(float(joint_errors(joints, truth).mean()))
                if person in self._last_track and self._last_track[person] != track:
                    self.id_switches += 1
                self._last_track[person] = track
        self.found += len(matches)
        self.false_frames += len(matches) < len(estimates)
        return matches

    def summary(self, frame_period_s: float) -> dict:
        """``mpjpe_m`` over the people found (NaN when none), ``people_missed_rate`` (of true person-frames),
        ``false_people_rate`` (of frames), ``id_switches`` (a count) and per minute of ``frame_period_s``
        frames, ``found_rate``, ``frames``, ``person_frames``."""
        minutes = self.frames * frame_period_s / 60.0
        found_rate = self.found / self.person_frames if self.person_frames else float("nan")
        return {"frames": self.frames, "person_frames": self.person_frames,
                "mpjpe_m": float(np.mean(self._errors)) if self._errors else float("nan"),
                "found_rate": found_rate, "people_missed_rate": 1.0 - found_rate if self.person_frames else float("nan"),
                "false_people_rate": self.false_frames / self.frames if self.frames else float("nan"),
                "id_switches": self.id_switches,
                "id_switches_per_min": self.id_switches / minutes if minutes > 0 else float("nan")}
