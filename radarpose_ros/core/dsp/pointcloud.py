"""Detections + angles -> points in radar_link, region of interest, multi-frame window. No ROS import.

A detection at range ``r`` with direction cosines ``(u, w)`` (core.dsp.mvdr) is the point
``x = r sqrt(1 - u^2 - w^2)`` (boresight), ``y = r u`` (left), ``z = r w`` (up),
REP 103. This is the study's spherical-to-Cartesian transform (its equation 4.1)
written for radar_link's axes.
"""
from __future__ import annotations

import collections
import dataclasses

import numpy as np

from radarpose_ros.core.dsp.mvdr import MvdrEstimator, MvdrParams
from radarpose_ros.core.radar.mounting import Mounting

# Point fields every cloud has: x, y, z (m, radar_link), radial velocity (m/s, positive away), intensity
# (dB, the MVDR power of the point's angle), range (m).
CLOUD_FIELDS = ("x", "y", "z", "velocity", "intensity", "range")
CLOUD_DTYPE = np.dtype([(name, "<f4") for name in CLOUD_FIELDS])
# /radar/points (PointCloudBuilder) adds ``micro_motion`` (function ``micro_motion``): how much the phase of a still
# point's echo moved over the detection's snapshot frames; clouds without it (MARS's, older bags) are read too.
MICRO_MOTION = "micro_motion"
# ... and ``frame_age``: how many frames before the newest of the window the point's frame was (0 for the
# newest frame's points, window_frames - 1 for the oldest), so that a reader can tell where a mover is now.
FRAME_AGE = "frame_age"
BUILT_CLOUD_DTYPE = np.dtype(CLOUD_DTYPE.descr + [(MICRO_MOTION, "<f4"), (FRAME_AGE, "<f4")])
# Fields a reader takes when a cloud has them (``points_from_cloud_message``'s ``optional``).
OPTIONAL_FIELDS = (MICRO_MOTION, FRAME_AGE)


def micro_motion(snapshots: np.ndarray, still: np.ndarray) -> np.ndarray:
    """[N] float32 in [0, 1]: 1 - the slow-time phase coherence of each still detection's cell, 0 for the others.

    ``snapshots`` [N, M, C] (core.dsp.detections: the cell's complex value in each of the last M frames,
    per virtual channel), ``still`` [N] bool (the zero-Doppler detections). The coherence |mean z| / mean
    |z| over the M frames, averaged over the channels, is 1 for a reflector whose phase does not move
    (furniture, walls) and falls as it moves by fractions of a wavelength (3.9 mm at 77 GHz): a standing
    person's breathing and sway give a coherence of 0.3-0.45 over 9 frames (tools/slow_time_coherence.py), which the
    Doppler bins cannot see. 0 with fewer than two frames of snapshots.
    """
    out = np.zeros(len(still), dtype=np.float32)
    if snapshots.ndim != 3 or snapshots.shape[1] < 2 or not np.any(still):
        return out
    z = snapshots[still]
    # |sum z| / sum |z|: the frames not yet seen (zeros, core.dsp.detections) add to neither sum.
    coherence = (np.abs(z.sum(axis=1)) / np.maximum(np.abs(z).sum(axis=1), 1e-30)).mean(axis=1)
    out[still] = np.clip(1.0 - coherence, 0.0, 1.0)
    return out

# sensor_msgs/PointField datatype constants.
POINTFIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_NUMPY_TO_POINTFIELD = {code: datatype for datatype, code in POINTFIELD_TYPES.items()}


def pointfield_layout(dtype: np.dtype) -> list[tuple[str, int, int, int]]:
    """(name, offset, PointField datatype, count) of every field of a little-endian structured dtype."""
    if dtype.names is None or dtype.fields is None:
        raise ValueError("points must be a structured array with named fields")
    layout = []
    for name in dtype.names:
        field_dtype, offset = dtype.fields[name][:2]
        base = field_dtype.base
        code = base.str[1:]
        if code not in _NUMPY_TO_POINTFIELD or (base.itemsize > 1 and base.byteorder == ">"):
            raise ValueError(f"field '{name}' has type {field_dtype}, which PointCloud2 cannot carry")
        count = int(np.prod(field_dtype.shape)) if field_dtype.shape else 1
        layout.append((name, int(offset), _NUMPY_TO_POINTFIELD[code], count))
    return layout


@dataclasses.dataclass(frozen=True)
class RegionOfInterest:
    """Axis-aligned box in radar_link, metres. Defaults: the study's subspace (thesis 4.5.7), depth
    0.5-4 m along boresight and height [-1, 2] m, and laterally its [-1, 2] m made symmetric, [-2, 2] m:
    a person 1 m to the right is as whole in the cloud as one 1 m to the left."""

    x: tuple[float, float] = (0.5, 4.0)
    y: tuple[float, float] = (-2.0, 2.0)
    z: tuple[float, float] = (-1.0, 2.0)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """[N] bool: which points (fields x, y, z, m) are inside the box, bounds included."""
        return ((points["x"] >= self.x[0]) & (points["x"] <= self.x[1]) & (points["y"] >= self.y[0])
                & (points["y"] <= self.y[1]) & (points["z"] >= self.z[0]) & (points["z"] <= self.z[1]))


def cloud_message_dtype(msg) -> np.dtype:
    """The structured dtype of one point of ``msg``, honouring offsets, padding and endianness."""
    order = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for field in msg.fields:
        if field.datatype not in POINTFIELD_TYPES:
            raise ValueError(f"field '{field.name}' has unknown PointField datatype {field.datatype}")
        base = order + POINTFIELD_TYPES[field.datatype]
        formats.append(base if field.count <= 1 else (base, (field.count,)))
        names.append(field.name)
        offsets.append(field.offset)
    try:
        return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": msg.point_step})
    except ValueError as error:
        raise ValueError(f"inconsistent PointCloud2 fields for point_step {msg.point_step}: {error}") from None


def points_from_cloud_message(msg, fields: tuple[str, ...] | None = None,
                              optional: tuple[str, ...] = ()) -> np.ndarray:
    """Unpack any sensor_msgs/PointCloud2 (an rclpy or a rosbags message) into a flat structured
    array in native byte order, packed.

    ``fields`` selects and orders fields (all when None); a missing field is a
    ValueError. ``optional`` fields follow them where the message has them (e.g.
    OPTIONAL_FIELDS, which older clouds lack). Organised clouds (height > 1) and
    row padding are handled.
    """
    dtype = cloud_message_dtype(msg)
    names = dtype.names or ()
    layout: dict = dict(dtype.fields or {})
    wanted = tuple(fields) if fields is not None else names
    wanted += tuple(name for name in optional if name in names and name not in wanted)
    missing = [name for name in wanted if name not in names]
    if missing:
        raise ValueError(f"PointCloud2 has no field(s) {missing}; it has {list(names)}")
    data = np.frombuffer(msg.data, dtype=np.uint8)
    need = msg.row_step * (msg.height - 1) + msg.point_step * msg.width if msg.height else 0
    if data.size < need or msg.row_step < msg.point_step * msg.width:
        raise ValueError(
            f"PointCloud2 data has {data.size} bytes, fewer than its {msg.height} x {msg.width} points need")
    if msg.height == 0 or msg.width == 0:
        points = np.zeros(0, dtype=dtype)
    elif msg.height == 1 or msg.row_step == msg.point_step * msg.width:
        points = np.frombuffer(data[: msg.point_step * msg.width * msg.height], dtype=dtype)
    else:
        rows = data[: msg.row_step * msg.height].reshape(msg.height, msg.row_step)[:, : msg.point_step * msg.width]
        points = np.ascontiguousarray(rows).view(dtype).ravel()
    out_dtype = np.dtype([(name, layout[name][0].newbyteorder("=")) for name in wanted])
    out = np.empty(points.shape[0], dtype=out_dtype)
    for name in wanted:
        out[name] = points[name]
    return out


def points_from_angles(range_m: np.ndarray, velocity_m_s: np.ndarray, u: np.ndarray, w: np.ndarray,
                       power: np.ndarray, micro: np.ndarray | None = None) -> np.ndarray:
    """A CLOUD_DTYPE array, one point per (range, u, w); BUILT_CLOUD_DTYPE with ``micro`` (``micro_motion``;
    ``frame_age`` 0)."""
    points = np.empty(len(range_m), dtype=CLOUD_DTYPE if micro is None else BUILT_CLOUD_DTYPE)
    if micro is not None:
        points[MICRO_MOTION] = micro
        points[FRAME_AGE] = 0.0
    cos_x = np.sqrt(np.maximum(1.0 - u ** 2 - w ** 2, 0.0))
    points["x"] = range_m * cos_x
    points["y"] = range_m * u
    points["z"] = range_m * w
    points["velocity"] = velocity_m_s
    points["intensity"] = 10.0 * np.log10(np.maximum(power, 1e-30))
    points["range"] = range_m
    return points


class SlidingWindow:
    """The points of the last ``frames`` frames, superimposed (the study superimposes 9). With ``stamp_age``,
    the window's points get their ``frame_age`` (FRAME_AGE, where the points have that field)."""

    def __init__(self, frames: int = 9, stamp_age: bool = False):
        if frames < 1:
            raise ValueError("the window needs at least one frame")
        self._frames: collections.deque[np.ndarray] = collections.deque(maxlen=frames)
        self.stamp_age = stamp_age

    @property
    def frames(self) -> int:
        return int(self._frames.maxlen or 0)

    def push(self, points: np.ndarray) -> np.ndarray:
        self._frames.append(points)
        cloud = np.concatenate(self._frames) if len(self._frames) > 1 else points.copy()
        if self.stamp_age and FRAME_AGE in (points.dtype.names or ()):
            ages = np.arange(len(self._frames) - 1, -1, -1, dtype=np.float32)
            cloud[FRAME_AGE] = np.repeat(ages, [len(frame) for frame in self._frames])
        return cloud

    def clear(self) -> None:
        self._frames.clear()


class PointCloudBuilder:
    """Detections -> MVDR angles -> points inside the region of interest -> the window of the last frames.

    What mvdr_pointcloud publishes for every frame, and what offline evaluation
    computes from raw frames. The estimator follows the detections' virtual-array
    layout; a new layout starts a new window.
    """

    def __init__(self, mvdr: MvdrParams | None = None, roi: RegionOfInterest = RegionOfInterest(),
                 window_frames: int = 9, mounting: Mounting = Mounting()):
        self.mvdr_params = mvdr or MvdrParams()
        self.roi = roi
        self.mounting = mounting  # the region of interest is tested in its canonical frame (core.radar.mounting)
        self.window = SlidingWindow(window_frames, stamp_age=True)
        self._estimator: MvdrEstimator | None = None
        self._layout: tuple[bytes, bytes] | None = None
        self.dropped_detections = 0  # detections with a non-finite range, velocity or snapshot

    def push(self, detections) -> np.ndarray:
        """The cloud (BUILT_CLOUD_DTYPE) after adding one frame's Detections (core.dsp.detections). Detections
        with a non-finite value are dropped (counted in ``dropped_detections``): no point is ever NaN."""
        detections = self._finite(detections)
        layout = (detections.channel_azimuth_index.tobytes(), detections.channel_elevation_index.tobytes())
        if layout != self._layout:
            self._estimator = MvdrEstimator(detections.channel_azimuth_index, detections.channel_elevation_index,
                                            self.mvdr_params)
            self._layout = layout
            self.window.clear()
        assert self._estimator is not None  # made for the first layout above
        angles = self._estimator.estimate(detections.snapshots, detections.snr_db)
        micro = micro_motion(detections.snapshots, detections.velocity_m_s == 0)
        points = points_from_angles(detections.range_m[angles.detection], detections.velocity_m_s[angles.detection],
                                    angles.u, angles.w, angles.power, micro[angles.detection])
        return self.window.push(points[self.roi.contains(self.mounting.cloud_to_canonical(points))])

    def _finite(self, detections):
        n = len(detections.range_m)
        ok = np.isfinite(detections.range_m) & np.isfinite(detections.velocity_m_s)
        if detections.snapshots.size:
            ok &= np.isfinite(detections.snapshots.reshape(n, -1)).all(axis=1)
        if ok.all():
            return detections
        self.dropped_detections += int(n - ok.sum())
        return dataclasses.replace(
            detections, range_bin=detections.range_bin[ok], doppler_bin=detections.doppler_bin[ok],
            range_m=detections.range_m[ok], velocity_m_s=detections.velocity_m_s[ok],
            snr_db=detections.snr_db[ok], power_db=detections.power_db[ok], snapshots=detections.snapshots[ok])
