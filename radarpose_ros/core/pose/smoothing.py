"""Temporal smoothing of a stream of skeletons. No ROS import.

A causal exponential average of the joint positions,
``s_k = w * x_k + (1 - w) * s_(k-1)``, with ``w`` the weight of the newest
estimate (1: no smoothing). It starts again from the newest estimate after a
gap in the stream longer than ``reset_gap_s`` (nothing seen of the person in
between) or when time goes backwards (a replay restarted). ``pose_inference``
applies it to what it publishes and ``radarpose evaluate`` to what it scores,
with the weight a model recommends in its metadata (``ModelMetadata.smoothing``),
so that live and offline figures agree.

It helps where the per-frame estimates scatter around the truth (MARS: real
clouds of 20-60 points, people moving continuously); where their error is a
bias that persists over many frames (simulated clouds of a person holding a
pose) it only adds lag, and those models recommend no smoothing
(docs/models.md).
"""
from __future__ import annotations

import numpy as np

DEFAULT_RESET_GAP_S = 1.0


def check_weight(weight: float) -> float:
    if not 0.0 < weight <= 1.0:
        raise ValueError(f"the smoothing weight of the newest skeleton must be in (0, 1], got {weight}")
    return float(weight)


def resolve_weight(override: float, recommended: float) -> float:
    """The weight to use: ``override`` (a node parameter, a command option), 0 meaning the model's
    ``recommended`` one."""
    return check_weight(override if override else recommended)


class StreamStage:
    """What the post-processing stages over a stream of skeletons share (this smoother, core.pose.height's
    adaptation): the rule for starting again, after more than ``reset_gap_s`` without a skeleton or when
    time goes backwards."""

    def __init__(self, reset_gap_s: float = DEFAULT_RESET_GAP_S):
        self.reset_gap_ns = int(reset_gap_s * 1e9)
        self._stamp_ns: int | None = None

    def _starts_again(self, stamp_ns: int) -> bool:
        """Whether the skeleton at ``stamp_ns`` begins a new stretch of the stream (the first one does)."""
        previous, self._stamp_ns = self._stamp_ns, stamp_ns
        return previous is None or not 0 <= stamp_ns - previous <= self.reset_gap_ns

    def push(self, stamp_ns: int, joints: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def over_stream(self, stamps_ns, joints: np.ndarray) -> np.ndarray:
        """[N, 13, 3]: ``joints`` of a stream in the order given (stamps ``stamps_ns``), pushed one by one:
        what the node would publish (offline evaluation: the same numbers)."""
        return np.stack([self.push(int(stamp), frame) for stamp, frame in zip(stamps_ns, joints)])


class SkeletonSmoother(StreamStage):
    """The exponential average of one stream, estimate by estimate (the node's)."""

    def __init__(self, weight: float = 1.0, reset_gap_s: float = DEFAULT_RESET_GAP_S):
        super().__init__(reset_gap_s)
        self.weight = check_weight(weight)
        self._state: np.ndarray | None = None

    def push(self, stamp_ns: int, joints: np.ndarray) -> np.ndarray:
        """The smoothed [13, 3] joints at ``stamp_ns`` given this estimate."""
        joints = np.asarray(joints, dtype=np.float32)
        if self._starts_again(stamp_ns) or self.weight == 1.0 or self._state is None:
            self._state = joints.copy()
        else:
            self._state = self.weight * joints + (1.0 - self.weight) * self._state
        return self._state.copy()


def smooth_skeletons(stamps_ns, joints: np.ndarray, weight: float,
                     reset_gap_s: float = DEFAULT_RESET_GAP_S) -> np.ndarray:
    """[N, 13, 3]: ``joints`` of a stream in the order given (stamps ``stamps_ns``) as SkeletonSmoother
    would publish them (offline evaluation: the same numbers)."""
    joints = np.asarray(joints, dtype=np.float32)
    if check_weight(weight) == 1.0 or len(joints) == 0:
        return joints.copy()
    return SkeletonSmoother(weight, reset_gap_s).over_stream(stamps_ns, joints)
