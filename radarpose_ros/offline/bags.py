"""rosbag2 files (MCAP by default, sqlite3 as an option) through rosbags, without ROS.

Our message types are registered from the same .msg text that generates the
live type support (``msg_defs/msg``, installed as ``share/radarpose_msgs/msg``),
so a bag written here plays in ``ros2 bag play`` and Foxglove, and a bag
recorded by ROS reads here. Nothing in a bag is executed: types come only from
the standard Jazzy store and our own .msg files, never from a bag's metadata.
"""
from __future__ import annotations

import functools
import struct
import sys
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from radarpose_ros.core import timesync
from radarpose_ros.core.dsp.pointcloud import pointfield_layout
from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.pose.skeleton import skeleton_fields
from radarpose_ros.core.timesync import sec_nanosec

# A message header's stamp in ns (core.timesync), for the readers of bags' messages.
stamp_ns = timesync.stamp_ns

OUR_PACKAGE = "radarpose_msgs"
_SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"

_ZERO = QosTime(sec=0, nsec=0)
_DEFAULT_LEASE = QosTime(sec=0, nsec=0)
SENSOR_QOS = Qos(QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT, QosDurability.VOLATILE, _ZERO, _ZERO,
                 QosLiveliness.AUTOMATIC, _DEFAULT_LEASE, False)
RELIABLE_QOS = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE, _ZERO, _ZERO,
                   QosLiveliness.AUTOMATIC, _DEFAULT_LEASE, False)


class BagError(RadarposeError, RuntimeError):
    """A bag that cannot be written or read; names the file and the cause."""


def msg_dir() -> Path:
    """Where radarpose_msgs' .msg files are: the installed share directory, else the source tree."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(OUR_PACKAGE)) / "msg")
    except Exception:  # not a ROS environment, or the package is not installed
        pass
    candidates += [Path(sys.prefix) / "share" / OUR_PACKAGE / "msg", _SOURCE_MSG_DIR]
    for candidate in candidates:
        if (candidate / "RadarFrame.msg").is_file():
            return candidate
    raise BagError(f"radarpose_msgs .msg files not found (looked in {', '.join(map(str, candidates))})")


@functools.lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy type store with radarpose_msgs added."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for path in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{OUR_PACKAGE}/msg/{path.stem}"))
    store.register(types)
    return store


def message_class(msgtype: str):
    """The rosbags dataclass of a message type, e.g. 'radarpose_msgs/msg/RadarFrame'."""
    try:
        return typestore().types[msgtype]
    except KeyError:
        raise BagError(f"unknown message type {msgtype}") from None


def stamp(ns: int) -> Any:
    """builtin_interfaces/Time of a nanosecond timestamp."""
    Time = message_class("builtin_interfaces/msg/Time")
    sec, nanosec = sec_nanosec(ns)
    return Time(sec=sec, nanosec=nanosec)


def header(ns: int, frame_id: str) -> Any:
    Header = message_class("std_msgs/msg/Header")
    return Header(stamp=stamp(ns), frame_id=frame_id)


def pointcloud2_message(points: np.ndarray, stamp_ns: int, frame_id: str):
    """A rosbags sensor_msgs/PointCloud2 of a structured array."""
    PointCloud2 = message_class("sensor_msgs/msg/PointCloud2")
    PointField = message_class("sensor_msgs/msg/PointField")
    fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in pointfield_layout(points.dtype)]
    data = np.ascontiguousarray(points).view(np.uint8).ravel()
    return PointCloud2(header=header(stamp_ns, frame_id), height=1, width=len(points), fields=fields,
                       is_bigendian=False, point_step=points.dtype.itemsize,
                       row_step=points.dtype.itemsize * len(points), data=data, is_dense=True)


def skeleton_message(joints: np.ndarray, stamp_ns: int, frame_id: str, confidence: np.ndarray | None = None,
                     score: float = 1.0, track_id: int = -1, pose_label: str = ""):
    """A rosbags radarpose_msgs/Skeleton of a [13, 3] joint array (core.pose.skeleton)."""
    Skeleton = message_class("radarpose_msgs/msg/Skeleton")
    Point = message_class("geometry_msgs/msg/Point")
    fields = skeleton_fields(joints, confidence, score, track_id, pose_label)
    fields["joints"] = [Point(x=x, y=y, z=z) for x, y, z in fields["joints"]]
    return Skeleton(header=header(stamp_ns, frame_id), **fields)


ROS_DISTRO = "jazzy"
# The types our nodes publish reliably (the rest best effort): a bag records them with that QoS.
RELIABLE_TYPES = {"radarpose_msgs/msg/Skeleton", "radarpose_msgs/msg/SkeletonArray",
                  "visualization_msgs/msg/MarkerArray", "diagnostic_msgs/msg/DiagnosticArray"}


def _mcap_string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


try:  # rosbags' MCAP storage; another rosbags version without it writes bags without the hashes
    from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel

    class _McapWriter(McapWriter):
        """MCAP channels with the metadata rosbag2 Jazzy's MCAP storage writes and reads: the offered QoS
        and ``topic_type_hash`` (the type's RIHS01 hash)."""

        def add_connection(self, connection, offered_qos_profiles: str) -> None:
            metadata = b"".join(_mcap_string(text) for text in (
                "offered_qos_profiles", offered_qos_profiles, "topic_type_hash", connection.digest or ""))
            self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format, metadata))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    class _Writer(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapWriter}
except ImportError:  # pragma: no cover
    _Writer = Writer


class BagWriter:
    """A rosbag2 writer for a fixed set of topics; ``write`` takes rosbags messages or raw CDR. Its bags say
    ``ros_distro: jazzy`` and their MCAP channels carry each type's hash where rosbag2 Jazzy looks for it."""

    def __init__(self, path: str | Path, storage: str = "mcap"):
        if storage not in ("mcap", "sqlite3"):
            raise BagError(f"storage must be 'mcap' or 'sqlite3', got '{storage}'")
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already; choose another output")
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = _Writer(self.path, version=9, storage_plugin=plugin)
        self._connections: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._writer.open()

    def add_topic(self, topic: str, msgtype: str, qos: Qos = SENSOR_QOS) -> None:
        message_class(msgtype)
        self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=typestore(),
                                                               offered_qos_profiles=[qos])
        self._types[topic] = msgtype

    def write(self, topic: str, timestamp_ns: int, message: Any) -> None:
        data = message if isinstance(message, (bytes, bytearray, memoryview)) else \
            typestore().serialize_cdr(message, self._types[topic])
        self._writer.write(self._connections[topic], int(timestamp_ns), data)

    def close(self) -> None:
        self._writer.close()
        metadata = self.path / "metadata.yaml"
        if metadata.exists():  # rosbags names itself as the distribution
            text = metadata.read_text()
            metadata.write_text(text.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}"))

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_messages(path: str | Path, topics: tuple[str, ...] | None = None, start: int = 0,
                  stop: int | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, timestamp ns, message) of every message, in time order. BagError for a bad bag.

    ``start`` and ``stop`` select messages by their index among those of ``topics``:
    the ones before ``start`` are skipped without being deserialised."""
    for index, (topic, msgtype, timestamp, raw, reader) in enumerate(_iterate(path, topics)):
        if index < start:
            continue
        if stop is not None and index >= stop:
            return
        try:
            message = reader.deserialize(raw, msgtype)
        except Exception as error:  # a corrupt message: rosbags raises whatever its decoder hit
            raise BagError(f"{path}: message on {topic} at {timestamp} cannot be decoded "
                           f"({type(error).__name__}: {error})") from None
        yield topic, timestamp, message


def _check_bag_path(path: Path) -> None:
    """BagError for a path that is no bag: missing, or a folder without metadata.yaml."""
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if path.is_dir() and not (path / "metadata.yaml").exists():
        if list(path.glob("*.mcap")):
            raise BagError(f"{path}: no metadata.yaml beside its .mcap: a recording cut short? "
                           f"`radarpose repair {path}` recovers what it holds")
        raise BagError(f"{path}: not a bag (no metadata.yaml)")


def bag_topics(path: str | Path) -> dict[str, dict[str, Any]]:
    """{topic: {type, count, rate_hz}} of a bag, from its index (no message is read)."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(path)
    _check_bag_path(path)
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            duration_s = max((reader.end_time - reader.start_time) / 1e9, 1e-9)
            out: dict[str, dict[str, Any]] = {}
            for connection in reader.connections:
                entry = out.setdefault(connection.topic, {"type": connection.msgtype, "count": 0})
                entry["count"] += connection.msgcount
            for entry in out.values():
                entry["rate_hz"] = (entry["count"] - 1) / duration_s if entry["count"] > 1 else 0.0
            return out
    except AnyReaderError as error:
        raise BagError(f"{path}: cannot read the bag: {error}") from None
    except Exception as error:  # noqa: BLE001 (a damaged file surfaces as many exception types)
        raise BagError(f"{path}: cannot read the bag: {type(error).__name__}: {error}") from None


def bag_pauses(path: str | Path, min_gap_s: float = 5.0) -> dict[str, Any]:
    """Where a bag's clock jumps (a recording stopped and started again, MARS's movements): ``pauses`` as
    (seconds from the first message, length s) of every gap between consecutive messages longer than
    ``min_gap_s``, ``active_s`` (the bag's span without them) and, per topic, ``rate_hz`` over that span
    (``bag_topics``' rate counts the pauses). Reads every message's stamp, not its data's meaning."""
    stamps, per_topic = [], {}
    for topic, _, stamp, _, _ in _iterate(path, None):
        stamps.append(stamp)
        per_topic[topic] = per_topic.get(topic, 0) + 1
    if len(stamps) < 2:
        return {"pauses": [], "active_s": 0.0, "rate_hz": {topic: 0.0 for topic in per_topic}}
    times = np.asarray(stamps, dtype=np.int64)
    steps = np.diff(times) / 1e9
    gaps = np.flatnonzero(steps > min_gap_s)
    active_s = float((times[-1] - times[0]) / 1e9 - steps[gaps].sum())
    return {"pauses": [(float((times[k] - times[0]) / 1e9), float(steps[k])) for k in gaps],
            "active_s": active_s,
            "rate_hz": {topic: (count - 1) / active_s if count > 1 and active_s > 0 else 0.0
                        for topic, count in per_topic.items()}}


def read_raw(path: str | Path, topics: tuple[str, ...] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, message type, timestamp ns, CDR bytes) of every message, in time order, not deserialised."""
    for topic, msgtype, timestamp, raw, _ in _iterate(path, topics):
        yield topic, msgtype, timestamp, bytes(raw)


def _iterate(path: str | Path, topics: tuple[str, ...] | None):
    """The messages of a bag with their reader. Any failure of the file is one BagError that says how
    far reading got; the messages yielded before it stay with the caller."""
    from rosbags.highlevel import AnyReader

    path = Path(path)
    _check_bag_path(path)
    count = 0
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            connections = [c for c in reader.connections if topics is None or c.topic in topics]
            for connection, timestamp, raw in reader.messages(connections=connections):
                yield connection.topic, connection.msgtype, timestamp, raw, reader
                count += 1
    except BagError:
        raise
    except Exception as error:  # truncated or corrupt files surface as many exception types
        where = f"after {count} messages" if count else "at the start"
        raise BagError(f"{path}: cannot read the bag {where}: {type(error).__name__}: {error}") from None
