"""A point-cloud window -> the CNN's input map (thesis 4.5.7-4.5.8). No ROS import.

The study's mapping: the ``points`` (64) strongest points by intensity, sorted by x,
then y, then z (ascending; lexicographic), laid out row-major in an 8 x 8 map whose
channels are x, y, z, intensity and optionally velocity. A cloud with fewer points
is zero-padded at the end (after sorting). Normalisation (learnt in training,
stored in the model's metadata) is applied afterwards by ``normalise``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

CHANNELS = ("x", "y", "z", "intensity", "velocity")


@dataclasses.dataclass(frozen=True)
class FeatureSpec:
    points: int = 64
    side: int = 8
    channels: tuple[str, ...] = ("x", "y", "z", "intensity")

    def __post_init__(self):
        if self.side * self.side != self.points:
            raise ValueError(f"{self.points} points do not fill a {self.side} x {self.side} map")
        unknown = set(self.channels) - set(CHANNELS)
        if unknown:
            raise ValueError(f"unknown feature channels {sorted(unknown)}; known: {CHANNELS}")

    @property
    def shape(self) -> tuple[int, int, int]:
        """(channels, side, side): the CNN input of one sample, channels first."""
        return len(self.channels), self.side, self.side

    def to_dict(self) -> dict:
        return {"points": self.points, "side": self.side, "channels": list(self.channels)}


def feature_map(cloud: np.ndarray, spec: FeatureSpec = FeatureSpec()) -> np.ndarray:
    """[channels, side, side] float32 map of one cloud (a structured array with the spec's fields)."""
    out = np.zeros((spec.points, len(spec.channels)), dtype=np.float32)
    if len(cloud):
        strongest = cloud[np.argsort(-cloud["intensity"], kind="stable")[: spec.points]]
        order = np.lexsort((strongest["z"], strongest["y"], strongest["x"]))  # x first, then y, then z
        chosen = strongest[order]
        for c, name in enumerate(spec.channels):
            out[: len(chosen), c] = chosen[name]
    return np.ascontiguousarray(out.T.reshape(len(spec.channels), spec.side, spec.side))


def normalise(maps: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(maps - mean) / std per channel; maps [..., channels, side, side]."""
    mean = np.asarray(mean, dtype=np.float32)[:, None, None]
    std = np.asarray(std, dtype=np.float32)[:, None, None]
    return ((maps - mean) / np.where(std > 0, std, 1.0)).astype(np.float32)
