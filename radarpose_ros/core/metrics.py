"""Pose error metrics exactly as the study defines them (thesis equations 3.9-3.11). No ROS import.

For N frames of J joints, predictions P and ground truth G in metres ([N, J, 3]):

- PJE (per-joint error) of joint j: the mean over frames of the Euclidean distance
  ``|P_nj - G_nj|``;
- MPJPE: the mean of the Euclidean distance over all frames and joints;
- MAE: the mean absolute coordinate error over frames, joints and axes; also per axis.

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
    predicted, truth, valid = _check(predicted, truth, valid)
    return float(joint_errors(predicted, truth)[valid].mean())


def mae(predicted, truth, valid=None) -> float:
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
