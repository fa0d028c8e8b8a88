"""`radarpose record` and `radarpose replay`: rosbag2 (MCAP by default) from and to live topics, as raw CDR.

Messages are never deserialised: the recorder subscribes with ``raw=True`` and
hands the bytes to a writer thread (no file I/O on the executor thread); replay
publishes the bag's bytes as they are. Message classes come from the type names
(``pkg/msg/Type`` -> ``pkg.msg.Type``), so any type installed in the ROS
environment can be recorded and replayed; bag metadata is never executed.
"""
from __future__ import annotations

import importlib
import queue
import threading
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile

from radarpose_ros.offline.bags import RELIABLE_QOS as BAG_RELIABLE
from radarpose_ros.offline.bags import RELIABLE_TYPES, BagError, BagWriter, read_raw
from radarpose_ros.offline.bags import SENSOR_QOS as BAG_SENSOR
from radarpose_ros.ros.qos import RECORDER_QOS, RELIABLE_QOS, SENSOR_QOS


def message_type(name: str):
    """The Python class of a ROS type name, e.g. 'sensor_msgs/msg/PointCloud2'."""
    package, kind, cls = name.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), cls)
    except (ImportError, AttributeError):
        raise BagError(f"message type {name} is not installed in this ROS environment") from None


def qos_for(type_name: str) -> QoSProfile:
    return RELIABLE_QOS if type_name in RELIABLE_TYPES else SENSOR_QOS


class Recorder(Node):
    """Records the given topics as soon as their types are known on the graph.

    With ``split_bytes`` or ``split_duration_s`` (0 = off) the recording goes on in a
    new bag when the current one reaches that size (message bytes) or age: ``out``,
    then ``out_1``, ``out_2``, ... each a complete bag of its own (``bags`` lists them).
    """

    def __init__(self, out: str | Path, topics: list[str], storage: str = "mcap", split_bytes: int = 0,
                 split_duration_s: float = 0.0, **kwargs):
        super().__init__("radarpose_recorder", **kwargs)
        self._out, self._storage = Path(out), storage
        self._split_bytes, self._split_ns = int(split_bytes), int(split_duration_s * 1e9)
        self._writer = BagWriter(out, storage=storage)
        self.bags = [self._out]
        self._topic_types: list[tuple[str, str, object]] = []
        self._bag_bytes, self._bag_start_ns = 0, None
        self._wanted = list(topics)
        self._recording: dict[str, object] = {}
        self._queue: queue.Queue = queue.Queue(maxsize=10_000)
        self.counts: dict[str, int] = {}
        self.dropped = 0
        self.failure: str | None = None  # why writing stopped (a full disk, say), if it did
        self._thread = threading.Thread(target=self._write_loop, name="bag-writer", daemon=True)
        self._thread.start()
        self._discover()
        self.create_timer(0.5, self._discover)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._wanted and topic not in self._recording and types:
                type_name = types[0]
                try:
                    cls = message_type(type_name)
                    qos = BAG_RELIABLE if type_name in RELIABLE_TYPES else BAG_SENSOR
                    self._writer.add_topic(topic, type_name, qos)
                    self._topic_types.append((topic, type_name, qos))
                except BagError as error:
                    self.get_logger().warning(f"not recording {topic}: {error}")
                    self._wanted.remove(topic)
                    continue
                self._recording[topic] = self.create_subscription(
                    cls, topic, lambda data, t=topic: self._enqueue(t, data), RECORDER_QOS, raw=True)
                self.counts[topic] = 0
                self.get_logger().info(f"recording {topic} ({type_name})")

    def _enqueue(self, topic: str, data: bytes) -> None:
        try:
            self._queue.put_nowait((topic, time.time_ns(), data))
        except queue.Full:
            self.dropped += 1

    def _write_loop(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self.failure is not None:
                self.dropped += 1  # writing has failed: the queue is still drained, so nothing blocks
                continue
            try:
                self._write(*item)
            except (OSError, ValueError) as error:  # a full disk, a file size limit, a vanished directory
                self.failure = f"writing {self._writer.path} failed: {error}"
                self.dropped += 1
                self.get_logger().error(f"recording stopped: {self.failure}")

    def _write(self, topic: str, stamp: int, data: bytes) -> None:
        if self._bag_start_ns is None:
            self._bag_start_ns = stamp
        if self._bag_bytes and ((self._split_bytes and self._bag_bytes + len(data) > self._split_bytes)
                                or (self._split_ns and stamp - self._bag_start_ns >= self._split_ns)):
            self._next_bag(stamp)
        self._writer.write(topic, stamp, data)
        self._bag_bytes += len(data)
        self.counts[topic] += 1

    def _next_bag(self, stamp: int) -> None:
        self._writer.close()
        path = self._out.with_name(f"{self._out.name}_{len(self.bags)}")
        self._writer = BagWriter(path, storage=self._storage)
        for topic, type_name, qos in self._topic_types:
            self._writer.add_topic(topic, type_name, qos)
        self.bags.append(path)
        self._bag_bytes, self._bag_start_ns = 0, stamp

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(10.0)
        try:
            self._writer.close()
        except (OSError, ValueError) as error:
            if self.failure is None:
                self.failure = f"closing {self._writer.path} failed: {error}"


class Replayer(Node):
    """Publishes a bag's messages with their original timing (scaled by ``rate``); a pause in the bag longer
    than ``max_gap_s`` (0: none is) is shortened to it, counted in ``gaps_shortened`` and ``skipped_s``."""

    def __init__(self, bag: str | Path, topics: list[str] | None = None, rate: float = 1.0, loop: bool = False,
                 remap: dict[str, str] | None = None, max_gap_s: float = 0.0, **kwargs):
        super().__init__("radarpose_replay", **kwargs)
        self._bag, self._topics, self._rate, self._loop = bag, topics, rate, loop
        self._max_gap_ns = int(max_gap_s * 1e9)
        self.gaps_shortened = 0
        self.skipped_s = 0.0
        self._remap = remap or {}
        self._replay_publishers: dict[str, object] = {}
        self.published = 0
        self.error = ""  # why the replay ended early (a bag damaged part-way), else ''
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name="replay", daemon=True)
        self._thread.start()

    def _publisher(self, topic: str, type_name: str):
        if topic not in self._replay_publishers:
            name = self._remap.get(topic, topic)
            self._replay_publishers[topic] = self.create_publisher(message_type(type_name), name, qos_for(type_name))
        return self._replay_publishers[topic]

    def _play(self) -> None:
        try:
            while not self._stop.is_set():
                start_wall, start_bag, previous = None, None, None
                for topic, type_name, stamp, data in read_raw(self._bag, tuple(self._topics) if self._topics else None):
                    if self._stop.is_set():
                        return
                    publisher = self._publisher(topic, type_name)
                    if start_wall is None:
                        start_wall, start_bag = time.monotonic(), stamp
                    elif self._max_gap_ns and stamp - previous > self._max_gap_ns:
                        excess = stamp - previous - self._max_gap_ns  # the bag's clock jumps: play on
                        start_bag += excess
                        self.gaps_shortened += 1
                        self.skipped_s += excess / 1e9
                        self.get_logger().info(f"a pause of {(stamp - previous) / 1e9:.1f} s in the bag shortened "
                                               f"to {self._max_gap_ns / 1e9:g} s")
                    previous = stamp
                    due = start_wall + (stamp - start_bag) / 1e9 / self._rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                    publisher.publish(data)
                    self.published += 1
                if not self._loop:
                    return
        except BagError as error:
            self.error = str(error)
            self.get_logger().error(str(error))
        finally:
            self.finished.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
