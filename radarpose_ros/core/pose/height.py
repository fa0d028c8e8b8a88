"""Height adaptation: undo a network's pull towards the average body height, over the stream. No ROS import.

A network that cannot tell a person's height well from one radar cloud hedges
towards the height it saw most in training: on held-out simulated subjects the
shipped views network's body height (head z minus the mean of the ankles' z)
correlates at 0.97 with the true one when averaged over a recording, but
spreads half as wide (docs/models.md). Tall people come out short, short people
tall, by up to 8 cm at the head.

The average over many frames carries the height the single frame could not, so
this stage estimates it over the stream and scales each skeleton to it:

1. ``mean``: the running mean of the predicted body height, ``m_k = m_(k-1) +
   max(alpha, 1/k) (h_k - m_(k-1))``: a plain mean over the first ``1 / alpha``
   skeletons, then an exponential average with time constant ``1 / alpha``
   skeletons. It restarts after a gap longer than ``reset_gap_s`` or when time
   goes backwards (another person, a replay), as core.pose.smoothing does.
2. ``target = intercept + slope * mean``: the true height given the averaged
   predicted one, a straight line fitted on the model's validation data (never
   its test data; ``tools/height_fit.py``), stored in the model's metadata.
3. Every joint moves away from (or towards) the ankles' midpoint by the factor
   ``target / mean``, clipped to [``MIN_FACTOR``, ``MAX_FACTOR``]: the whole body
   scales with height, limbs included.

A model without this in its metadata is left as it is.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.pose.skeleton import JOINT_NAMES
from radarpose_ros.core.pose.smoothing import DEFAULT_RESET_GAP_S, StreamStage

HEAD = JOINT_NAMES.index("head")
ANKLES = [JOINT_NAMES.index("right_ankle"), JOINT_NAMES.index("left_ankle")]
MIN_FACTOR, MAX_FACTOR = 0.8, 1.25  # no real person is scaled further than this from a network's estimate
MIN_HEIGHT_M = 0.3  # a mean predicted height below this is not a standing person: no scaling


@dataclasses.dataclass(frozen=True)
class HeightAdaptation:
    intercept: float  # m
    slope: float
    alpha: float  # weight of the newest height in the running mean once 1 / alpha skeletons were seen

    def __post_init__(self):
        if not np.isfinite(self.intercept) or not 0.0 < self.slope < 10.0 or not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"height adaptation needs a finite intercept, 0 < slope < 10 and 0 < alpha <= 1, "
                             f"got {self.intercept}, {self.slope}, {self.alpha}")

    @classmethod
    def from_dict(cls, values: dict | None) -> "HeightAdaptation | None":
        """From a model's metadata entry (None or empty: no adaptation). ValueError when malformed."""
        if not values:
            return None
        try:
            return cls(float(values["intercept"]), float(values["slope"]), float(values["alpha"]))
        except (KeyError, TypeError) as error:
            raise ValueError(f"height adaptation needs intercept, slope and alpha, got {values}") from error

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def body_height(joints: np.ndarray) -> np.ndarray:
    """Head z minus the mean z of the two ankles, of [..., 13, 3] joints (m)."""
    joints = np.asarray(joints)
    return joints[..., HEAD, 2] - joints[..., ANKLES, 2].mean(axis=-1)


def scale_about_ankles(joints: np.ndarray, factor: float) -> np.ndarray:
    """[13, 3] ``joints`` scaled by ``factor`` about the midpoint of the ankles."""
    centre = joints[ANKLES].mean(axis=0)
    return (centre + (joints - centre) * factor).astype(np.float32)


class HeightAdapter(StreamStage):
    """Height adaptation of one stream, skeleton by skeleton (the node's)."""

    def __init__(self, adaptation: HeightAdaptation, reset_gap_s: float = DEFAULT_RESET_GAP_S):
        super().__init__(reset_gap_s)
        self.adaptation = adaptation
        self._mean = 0.0
        self._count = 0

    @property
    def factor(self) -> float:
        """The scale applied to the latest skeleton (1 before any)."""
        if self._count == 0 or self._mean < MIN_HEIGHT_M:
            return 1.0
        a = self.adaptation
        return float(np.clip((a.intercept + a.slope * self._mean) / self._mean, MIN_FACTOR, MAX_FACTOR))

    def push(self, stamp_ns: int, joints: np.ndarray) -> np.ndarray:
        """The adapted [13, 3] joints at ``stamp_ns`` given this estimate."""
        joints = np.asarray(joints, dtype=np.float32)
        if self._starts_again(stamp_ns):
            self._count = 0
        self._count += 1
        weight = max(self.adaptation.alpha, 1.0 / self._count)
        self._mean += weight * (float(body_height(joints)) - self._mean)
        return scale_about_ankles(joints, self.factor)


def adapt_heights(stamps_ns, joints: np.ndarray, adaptation: HeightAdaptation | None,
                  reset_gap_s: float = DEFAULT_RESET_GAP_S) -> np.ndarray:
    """[N, 13, 3]: ``joints`` of a stream in the order given as HeightAdapter would publish them (offline
    evaluation: the same numbers); unchanged without an adaptation."""
    joints = np.asarray(joints, dtype=np.float32)
    if adaptation is None or len(joints) == 0:
        return joints.copy()
    return HeightAdapter(adaptation, reset_gap_s).over_stream(stamps_ns, joints)
