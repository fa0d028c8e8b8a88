"""Where the radar is mounted: height above the floor and pitch. No ROS import.

``radar_link`` pitches with the board (REP 103: x along its boresight). The
*level frame* has the same origin, z straight up and x the boresight's
horizontal direction; it is radar_link turned by the pitch about y. The pose
model works in a *canonical frame*: the level frame moved up or down so that
the floor is ``NOMINAL_HEIGHT_M`` (1 m, the study's mounting) below the
origin. Clouds go radar_link -> canonical before the model, skeletons
canonical -> radar_link after it, so that one model serves any mounting and
the published skeletons stay in radar_link.

Pitch is positive when the boresight points up, negative when it points down
at the floor.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.errors import RadarposeError

NOMINAL_HEIGHT_M = 1.0
HEIGHT_RANGE_M = (0.1, 5.0)
PITCH_RANGE_DEG = (-60.0, 60.0)


class MountingError(RadarposeError, ValueError):
    """A mounting outside its ranges."""


@dataclasses.dataclass(frozen=True)
class Mounting:
    height_m: float = NOMINAL_HEIGHT_M
    pitch_deg: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.height_m) and HEIGHT_RANGE_M[0] <= self.height_m <= HEIGHT_RANGE_M[1]):
            raise MountingError(f"mounting height {self.height_m} m is outside {list(HEIGHT_RANGE_M)} m")
        if not (np.isfinite(self.pitch_deg) and PITCH_RANGE_DEG[0] <= self.pitch_deg <= PITCH_RANGE_DEG[1]):
            raise MountingError(f"mounting pitch {self.pitch_deg} deg is outside {list(PITCH_RANGE_DEG)} deg")

    @property
    def is_nominal(self) -> bool:
        return self.height_m == NOMINAL_HEIGHT_M and self.pitch_deg == 0.0

    @property
    def level_from_radar(self) -> np.ndarray:
        """[3, 3] rotation: level = R @ radar (its columns: radar_link's axes in the level frame)."""
        p = np.radians(self.pitch_deg)
        c, s = np.cos(p), np.sin(p)
        return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])

    @property
    def floor_normal_radar(self) -> np.ndarray:
        """The floor's upward normal in radar_link."""
        return self.level_from_radar.T @ np.array([0.0, 0.0, 1.0])

    def radar_to_level(self, xyz: np.ndarray) -> np.ndarray:
        """[..., 3] points in radar_link -> the level frame (the board's pitch removed; same origin)."""
        return np.asarray(xyz) @ self.level_from_radar.T

    def level_to_radar(self, xyz: np.ndarray) -> np.ndarray:
        """[..., 3] points in the level frame -> radar_link."""
        return np.asarray(xyz) @ self.level_from_radar

    @property
    def canonical_shift_m(self) -> float:
        """What is added to a level-frame z to make the canonical frame's (the floor at -1 m)."""
        return self.height_m - NOMINAL_HEIGHT_M

    def radar_to_canonical(self, xyz: np.ndarray) -> np.ndarray:
        """[..., 3] points in radar_link -> the canonical frame (level, the floor 1 m below the origin)."""
        out = self.radar_to_level(xyz)
        out[..., 2] += self.canonical_shift_m
        return out

    def canonical_to_radar(self, xyz: np.ndarray) -> np.ndarray:
        """[..., 3] points in the canonical frame -> radar_link (a new array)."""
        level = np.array(xyz, dtype=np.float64, copy=True)
        level[..., 2] -= self.canonical_shift_m
        return self.level_to_radar(level)

    def cloud_to_canonical(self, cloud: np.ndarray) -> np.ndarray:
        """A structured cloud (x, y, z fields) with its points in the canonical frame (a copy; same dtype)."""
        if self.is_nominal:
            return cloud
        out = cloud.copy()
        xyz = self.radar_to_canonical(np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=-1).astype(np.float64))
        out["x"], out["y"], out["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        return out
