"""NumPy <-> ROS message conversion, the one place it happens.

Every conversion is vectorised (no per-point Python loop): arrays go into
messages through ``array.array`` buffers and come out through
``numpy.frombuffer``.
"""
from __future__ import annotations

import array
import struct
import typing

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from radarpose_msgs.msg import RadarDetections, RadarFrame, Skeleton
from sensor_msgs.msg import Image, PointCloud2, PointField
from std_msgs.msg import Header

from radarpose_ros.core.dsp.pointcloud import pointfield_layout, points_from_cloud_message
from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.pose.skeleton import skeleton_arrays, skeleton_fields
from radarpose_ros.core.radar.config import RadarConfig
from radarpose_ros.core.radar.frame_fields import config_from_frame, radar_frame_fields
from radarpose_ros.core.timesync import sec_nanosec

if typing.TYPE_CHECKING:  # core.dsp.detections brings SciPy; nodes that never build Detections start faster
    from radarpose_ros.core.dsp.detections import Detections


class ConversionError(RadarposeError, ValueError):
    """A message that cannot be converted: says which field is wrong."""


def _buffer(typecode: str, values: np.ndarray) -> array.array:
    """Copy a contiguous array into an ``array.array`` (what rclpy stores for sequences)."""
    out = array.array(typecode)
    out.frombytes(memoryview(np.ascontiguousarray(values)).cast("B"))
    return out


# ---------------------------------------------------------------------------
# PointCloud2
# ---------------------------------------------------------------------------

def pointcloud2_from_array(points: np.ndarray, header: Header) -> PointCloud2:
    """Pack a structured array (one record per point) into an unorganised PointCloud2.

    Field names, types and offsets come from ``points.dtype``; our standard
    layout is CLOUD_DTYPE. Little-endian, dense.
    """
    points = np.ascontiguousarray(points).ravel()
    try:
        layout = pointfield_layout(points.dtype)
    except ValueError as error:
        raise ConversionError(str(error)) from None
    fields = [PointField(name=name, offset=offset, datatype=datatype, count=count)
              for name, offset, datatype, count in layout]
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = len(points)
    msg.fields = fields
    msg.is_bigendian = False
    msg.point_step = points.dtype.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = True
    msg.data = _buffer("B", points.view(np.uint8))
    return msg


def array_from_pointcloud2(msg: PointCloud2, fields: tuple[str, ...] | None = None,
                           optional: tuple[str, ...] = ()) -> np.ndarray:
    """Unpack any PointCloud2 into a flat structured array (core.dsp.pointcloud.points_from_cloud_message)."""
    try:
        return points_from_cloud_message(msg, fields, optional)
    except ValueError as error:
        raise ConversionError(str(error)) from None


# ---------------------------------------------------------------------------
# RadarFrame
# ---------------------------------------------------------------------------

class RadarFrameBuilder:
    """RadarFrames of one capture configuration, for a stream: the layout fields are filled once.

    ``build`` sets only what changes from frame to frame and returns the same
    message object every call (it is for publishing right away: rclpy copies a
    message when it is published).

    ``serialize`` returns the same message already serialised (CDR, as the
    middleware would write it), for ``Publisher.publish(bytes)``: the frame's
    bytes are copied once, into the serialised message, instead of into an
    ``array.array``, then into the C message, then into the serialised one.
    Its layout is taken from rclpy's serialisation of the template message
    and checked, when the builder is made, by deserialising a test message
    with rclpy; should a middleware serialise differently,
    ``serialisation_problem`` says why and ``serialize`` raises
    ConversionError (use ``build``).
    """

    def __init__(self, config: RadarConfig, frame_id: str):
        self._words = config.samples_per_frame * 2
        self._msg = radar_frame_from_array(np.zeros(self._words, dtype=np.int16), config, Header(frame_id=frame_id), 0)
        self._layout: _SerialisedRadarFrame | None = None
        self.serialisation_problem: str | None = None
        try:
            self._layout = _SerialisedRadarFrame(self._msg, self._words * 2)
        except ConversionError as error:
            self.serialisation_problem = str(error)

    def _check_size(self, samples: np.ndarray) -> None:
        if samples.nbytes != self._words * 2:
            raise ConversionError(f"a frame of this configuration has {self._words * 2} bytes, got {samples.nbytes}")

    def build(self, samples: np.ndarray, frame_number: int, lost_bytes: int, stamp_ns: int,
              last_packet_stamp_ns: int) -> RadarFrame:
        """``samples``: the frame's raw LVDS words (int16, or their bytes as uint8)."""
        self._check_size(samples)
        msg = self._msg
        sec, nanosec = sec_nanosec(stamp_ns)
        msg.header.stamp = Time(sec=sec, nanosec=nanosec)
        sec, nanosec = sec_nanosec(last_packet_stamp_ns)
        msg.last_packet_stamp = Time(sec=sec, nanosec=nanosec)
        msg.frame_number = int(frame_number)
        msg.lost_bytes = int(lost_bytes)
        msg.complete = lost_bytes == 0
        msg.samples = _buffer("h", samples)
        return msg

    def serialize(self, samples: np.ndarray, frame_number: int, lost_bytes: int, stamp_ns: int,
                  last_packet_stamp_ns: int) -> bytes:
        """``build``'s message, serialised; ``samples`` C-contiguous."""
        self._check_size(samples)
        if self._layout is None:
            raise ConversionError(f"RadarFrames cannot be serialised here: {self.serialisation_problem}")
        return self._layout.pack(samples, frame_number, lost_bytes, stamp_ns, last_packet_stamp_ns)


class _SerialisedRadarFrame:
    """Where a RadarFrame's per-frame fields lie in its CDR serialisation, for one fixed layout.

    Everything before ``samples`` has a fixed size for a given frame_id and
    tx_order, so it is one template; the stamps and frame number are patched
    into it, and ``lost_bytes`` and ``complete`` follow the samples. Offsets
    come from the CDR rules (4-byte encapsulation header, then each field
    aligned to its own size from there); a test message packed this way must
    deserialise, with rclpy, to the message it stands for.
    """

    def __init__(self, template: RadarFrame, sample_bytes: int):
        from rclpy.serialization import deserialize_message, serialize_message

        raw = serialize_message(template)
        tail = 5  # uint32 lost_bytes (already 4-aligned after int16 samples of a whole number of groups), bool
        if len(raw) < sample_bytes + tail + 4 or raw[:2] != b"\x00\x01":
            raise ConversionError("unexpected RadarFrame serialisation (not little-endian CDR)")
        self._prefix = raw[:len(raw) - sample_bytes - tail]
        # Offsets count from after the 4-byte encapsulation header.
        align = lambda offset, size: -(-offset // size) * size  # noqa: E731
        frame_id_end = 12 + len(template.header.frame_id.encode()) + 1  # stamp 8, length 4, characters, NUL
        self._last_stamp_at = 4 + align(frame_id_end, 4)
        self._frame_number_at = 4 + align(self._last_stamp_at - 4 + 8, 8)
        check = RadarFrame()
        for name in check.get_fields_and_field_types():
            setattr(check, name, getattr(template, name))
        check.header = Header(frame_id=template.header.frame_id)
        check.header.stamp.sec, check.header.stamp.nanosec = 1_700_000_001, 123_456_789
        check.last_packet_stamp = Time(sec=1_700_000_002, nanosec=987_654_321)
        check.frame_number, check.lost_bytes, check.complete = 0x0102030405060708, 1456, False
        packed = self.pack(np.frombuffer(memoryview(template.samples).cast("B"), dtype=np.uint8), check.frame_number,
                           check.lost_bytes, 1_700_000_001_123_456_789, 1_700_000_002_987_654_321)
        # Compared as messages: the middleware leaves alignment padding uninitialised, so bytes may differ.
        if len(packed) != len(raw) or deserialize_message(packed, RadarFrame) != check:
            raise ConversionError("the RadarFrame serialisation layout is not the one expected")

    def pack(self, samples: np.ndarray, frame_number: int, lost_bytes: int, stamp_ns: int,
             last_packet_stamp_ns: int) -> bytes:
        head = bytearray(self._prefix)
        struct.pack_into("<iI", head, 4, *sec_nanosec(stamp_ns))
        struct.pack_into("<iI", head, self._last_stamp_at, *sec_nanosec(last_packet_stamp_ns))
        struct.pack_into("<Q", head, self._frame_number_at, frame_number)
        return b"".join((head, samples, struct.pack("<I?", lost_bytes, lost_bytes == 0)))


def radar_frame_from_array(samples: np.ndarray, config: RadarConfig, header: Header, frame_number: int,
                           lost_bytes: int = 0, last_packet_stamp=None) -> RadarFrame:
    """A RadarFrame from raw int16 LVDS words (any shape, LVDS order) and the capture's configuration;
    ``last_packet_stamp`` (builtin_interfaces/Time) defaults to the header's stamp."""
    try:
        fields = radar_frame_fields(samples, config, frame_number, lost_bytes)
    except ValueError as error:
        raise ConversionError(str(error)) from None
    msg = RadarFrame()
    msg.header = header
    if last_packet_stamp is None:  # a copy: the two stamps must not be one object
        last_packet_stamp = Time(sec=header.stamp.sec, nanosec=header.stamp.nanosec)
    msg.last_packet_stamp = last_packet_stamp
    for name, value in fields.items():
        if isinstance(value, np.ndarray):
            value = _buffer("h" if value.dtype == np.int16 else "B", value)
        setattr(msg, name, value)
    return msg


def radar_config_from_frame(msg: RadarFrame) -> RadarConfig:
    """The RadarConfig a RadarFrame describes (so downstream nodes need no .cfg)."""
    try:
        return config_from_frame(msg)
    except ValueError as error:
        raise ConversionError(str(error)) from None


def array_from_radar_frame(msg: RadarFrame) -> np.ndarray:
    """The raw int16 LVDS words of a RadarFrame (a read-only view, no copy)."""
    samples = np.frombuffer(msg.samples, dtype=np.int16)
    expected = int(msg.chirp_loops) * len(msg.tx_order) * int(msg.rx_count) * int(msg.samples_per_chirp) * 2
    if samples.size != expected:
        raise ConversionError(f"RadarFrame {msg.frame_number} carries {samples.size} int16 words; its layout needs {expected}")
    return samples


# ---------------------------------------------------------------------------
# Skeleton
# ---------------------------------------------------------------------------

def skeleton_from_array(joints: np.ndarray, header: Header, confidence: np.ndarray | None = None,
                        score: float = 1.0, track_id: int = Skeleton.NO_TRACK, pose_label: str = "") -> Skeleton:
    """A LAYOUT_STUDY13 Skeleton from a (13, 3) array of joint positions in metres (core.pose.skeleton)."""
    try:
        fields = skeleton_fields(joints, confidence, score, track_id, pose_label)
    except ValueError as error:
        raise ConversionError(str(error)) from None
    msg = Skeleton()
    msg.header = header
    msg.layout = fields["layout"]
    msg.joints = [Point(x=x, y=y, z=z) for x, y, z in fields["joints"]]
    msg.confidence = _buffer("f", fields["confidence"])
    msg.score, msg.track_id, msg.pose_label = fields["score"], fields["track_id"], fields["pose_label"]
    return msg


def array_from_skeleton(msg: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(joints (13, 3) float64 m, confidence (13,) float32) of a LAYOUT_STUDY13 Skeleton (core.pose.skeleton)."""
    try:
        return skeleton_arrays(msg)
    except ValueError as error:
        raise ConversionError(str(error)) from None


# ---------------------------------------------------------------------------
# RadarDetections
# ---------------------------------------------------------------------------

_TYPECODES = {np.dtype(np.int16): "h", np.dtype(np.uint16): "H", np.dtype(np.float32): "f"}  # array.array's


def detections_to_msg(detections: Detections, header: Header) -> RadarDetections:
    """RadarDetections with snapshots laid out row-major [detection][snapshot][channel] (core.dsp.detections)."""
    from radarpose_ros.core.dsp.detections import detection_fields

    msg = RadarDetections()
    msg.header = header
    for name, value in detection_fields(detections).items():
        setattr(msg, name, _buffer(_TYPECODES[value.dtype], value) if isinstance(value, np.ndarray) else value)
    return msg


def detections_from_msg(msg: RadarDetections) -> Detections:
    """The Detections a RadarDetections carries; ConversionError when its arrays disagree."""
    from radarpose_ros.core.dsp.detections import Detections

    n = len(msg.range_bin)
    m, c = int(msg.snapshots), int(msg.channels)
    lengths = {name: len(getattr(msg, name)) for name in ("doppler_bin", "range_m", "velocity_m_s", "snr_db",
                                                          "power_db")}
    if any(length != n for length in lengths.values()):
        raise ConversionError(f"RadarDetections arrays disagree on the number of detections: {n} range bins, {lengths}")
    if len(msg.snapshot_real) != n * m * c or len(msg.snapshot_imag) != n * m * c:
        raise ConversionError(f"RadarDetections snapshots have {len(msg.snapshot_real)} values; "
                              f"{n} detections x {m} snapshots x {c} channels need {n * m * c}")
    if len(msg.channel_azimuth_index) != c or len(msg.channel_elevation_index) != c:
        raise ConversionError(f"RadarDetections channel layout has {len(msg.channel_azimuth_index)} azimuth and "
                              f"{len(msg.channel_elevation_index)} elevation indices; {c} channels need {c} of each")
    snapshots = np.empty((n, m, c), dtype=np.complex64)
    snapshots.real = np.frombuffer(msg.snapshot_real, dtype=np.float32).reshape(n, m, c)
    snapshots.imag = np.frombuffer(msg.snapshot_imag, dtype=np.float32).reshape(n, m, c)
    return Detections(
        frame_number=int(msg.frame_number),
        range_bin=np.frombuffer(msg.range_bin, dtype=np.uint16).copy(),
        doppler_bin=np.frombuffer(msg.doppler_bin, dtype=np.int16).copy(),
        range_m=np.frombuffer(msg.range_m, dtype=np.float32).copy(),
        velocity_m_s=np.frombuffer(msg.velocity_m_s, dtype=np.float32).copy(),
        snr_db=np.frombuffer(msg.snr_db, dtype=np.float32).copy(),
        power_db=np.frombuffer(msg.power_db, dtype=np.float32).copy(),
        snapshots=snapshots,
        channel_azimuth_index=np.frombuffer(msg.channel_azimuth_index, dtype=np.int16).copy(),
        channel_elevation_index=np.frombuffer(msg.channel_elevation_index, dtype=np.int16).copy(),
        wavelength_m=float(msg.wavelength_m),
    )


# ---------------------------------------------------------------------------
# Image (range-Doppler map)
# ---------------------------------------------------------------------------

def image_from_map(values: np.ndarray, header: Header) -> Image:
    """A 32FC1 Image of a 2D float map (rows = Doppler bins, columns = range bins)."""
    values = np.ascontiguousarray(values, dtype="<f4")
    if values.ndim != 2:
        raise ConversionError(f"an image needs a 2D map, got shape {values.shape}")
    msg = Image(header=header, height=values.shape[0], width=values.shape[1], encoding="32FC1",
                is_bigendian=0, step=values.shape[1] * 4)
    msg.data = _buffer("B", values.view(np.uint8))
    return msg


def map_from_image(msg: Image) -> np.ndarray:
    if msg.encoding != "32FC1":
        raise ConversionError(f"image encoding is '{msg.encoding}', not 32FC1")
    if msg.step < msg.width * 4 or len(msg.data) < msg.step * msg.height:
        raise ConversionError(f"image data of {len(msg.data)} bytes does not fit {msg.height} x {msg.width} 32FC1")
    rows = np.frombuffer(msg.data, dtype=np.uint8)[: msg.step * msg.height].reshape(msg.height, msg.step)
    return np.ascontiguousarray(rows[:, : msg.width * 4]).view(">f4" if msg.is_bigendian else "<f4").astype(np.float32)


# ---------------------------------------------------------------------------
# Camera images
# ---------------------------------------------------------------------------

_COLOR_ENCODINGS = {"rgb8": (3, (0, 1, 2)), "bgr8": (3, (2, 1, 0)), "rgba8": (4, (0, 1, 2)),
                    "bgra8": (4, (2, 1, 0)), "mono8": (1, (0, 0, 0))}
_DEPTH_ENCODINGS = {"16UC1": np.uint16, "mono16": np.uint16, "32FC1": np.float32}


def _image_rows(msg: Image, bytes_per_pixel: int) -> np.ndarray:
    if msg.height == 0 or msg.width == 0:
        raise ConversionError("image is empty (0 x 0)")
    if msg.step < msg.width * bytes_per_pixel or len(msg.data) < msg.step * msg.height:
        raise ConversionError(f"image data of {len(msg.data)} bytes (step {msg.step}) does not fit "
                              f"{msg.height} x {msg.width} {msg.encoding}")
    rows = np.frombuffer(msg.data, dtype=np.uint8)[: msg.step * msg.height].reshape(msg.height, msg.step)
    return rows[:, : msg.width * bytes_per_pixel]


def rgb_from_image(msg: Image) -> np.ndarray:
    """HxWx3 uint8 RGB of a color Image (rgb8, bgr8, rgba8, bgra8 or mono8); ConversionError otherwise."""
    if msg.encoding not in _COLOR_ENCODINGS:
        raise ConversionError(f"color image encoding '{msg.encoding}' is not one of {sorted(_COLOR_ENCODINGS)}")
    channels, order = _COLOR_ENCODINGS[msg.encoding]
    pixels = _image_rows(msg, channels).reshape(msg.height, msg.width, channels)
    return np.ascontiguousarray(pixels[:, :, list(order)])


def depth_from_image(msg: Image) -> tuple[np.ndarray, bool]:
    """(HxW depth array, is_metric) of a depth Image: 16UC1/mono16 (integer units, to be scaled by the
    depth scale) or 32FC1 (metres); ConversionError otherwise."""
    if msg.encoding not in _DEPTH_ENCODINGS:
        raise ConversionError(f"depth image encoding '{msg.encoding}' is not one of {sorted(_DEPTH_ENCODINGS)}")
    dtype = np.dtype(_DEPTH_ENCODINGS[msg.encoding]).newbyteorder(">" if msg.is_bigendian else "<")
    rows = np.ascontiguousarray(_image_rows(msg, dtype.itemsize))
    return rows.view(dtype).reshape(msg.height, msg.width).astype(dtype.newbyteorder("=")), msg.encoding == "32FC1"
