"""A point-cloud window -> the CNN's input map (thesis 4.5.7-4.5.8). No ROS import.

The study's mapping: the ``points`` (64) strongest points by intensity, sorted by x,
then y, then z (ascending; lexicographic), laid out row-major in an 8 x 8 map whose
channels are x, y, z, intensity and optionally velocity. A cloud with fewer points
is zero-padded at the end (after sorting). Normalisation (learnt in training,
stored in the model's metadata) is applied afterwards by ``normalise``.

Centred models (metadata ``centre_axes``, "xy" or "xyz") see those coordinates
relative to the mean of the map's points (``centre_offsets``, ``centred``) and
predict joints relative to it; the offset is added back to their output. The
mapping is then the same wherever the person stands in the room.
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


def centre_offsets(maps: np.ndarray, channels: tuple[str, ...], axes: str = "xyz") -> np.ndarray:
    """[N, 3] mean (x, y, z) of the real points (not the zero padding) of each map [N, C, side, side];
    zero on the axes not in ``axes`` (e.g. "xy": keep heights absolute, the floor does not move)."""
    maps = np.asarray(maps, dtype=np.float32)
    n = maps.shape[0]
    flat = maps.reshape(n, maps.shape[1], -1)
    real = np.any(flat != 0, axis=1)  # [N, points]
    xyz = flat[:, [channels.index(c) for c in ("x", "y", "z")], :]  # [N, 3, points]
    counts = np.maximum(real.sum(axis=1), 1)[:, None]
    offsets = (xyz * real[:, None, :]).sum(axis=2) / counts
    offsets[:, [axis not in axes for axis in "xyz"]] = 0.0
    return offsets


def centred(maps: np.ndarray, channels: tuple[str, ...], offsets: np.ndarray) -> np.ndarray:
    """Maps with ``offsets`` [N, 3] subtracted from the x, y, z of their real points (padding stays zero)."""
    maps = np.array(maps, dtype=np.float32, copy=True)
    n = maps.shape[0]
    flat = maps.reshape(n, maps.shape[1], -1)
    real = np.any(flat != 0, axis=1)
    for axis, name in enumerate(("x", "y", "z")):
        c = channels.index(name)
        flat[:, c, :] = np.where(real, flat[:, c, :] - offsets[:, axis:axis + 1], 0.0)
    return flat.reshape(maps.shape)


def normalise(maps: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(maps - mean) / std per channel; maps [..., channels, side, side]."""
    mean = np.asarray(mean, dtype=np.float32)[:, None, None]
    std = np.asarray(std, dtype=np.float32)[:, None, None]
    return ((maps - mean) / np.where(std > 0, std, 1.0)).astype(np.float32)
