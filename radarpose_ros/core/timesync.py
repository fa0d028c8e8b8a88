"""Pairing by time stamp, vectorised. No ROS import."""
from __future__ import annotations

from typing import Any

import numpy as np


def time_ns(stamp: Any) -> int:
    """Nanoseconds of a builtin_interfaces/Time (rclpy or rosbags message)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_ns(header: Any) -> int:
    """Nanoseconds of a std_msgs/Header's stamp (rclpy or rosbags message)."""
    return time_ns(header.stamp)


def sec_nanosec(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Time for a nanosecond timestamp."""
    return int(ns // 1_000_000_000), int(ns % 1_000_000_000)


def nearest_in_time(reference_ns, query_ns, max_slop_s: float) -> np.ndarray:
    """For every query stamp, the index of the nearest reference stamp, or -1 when it is farther than
    ``max_slop_s``. Reference stamps need not be sorted; indices refer to their original order."""
    reference = np.asarray(reference_ns, dtype=np.int64)
    query = np.asarray(query_ns, dtype=np.int64)
    if reference.size == 0:
        return np.full(query.shape, -1, dtype=np.int64)
    order = np.argsort(reference, kind="stable")
    ordered = reference[order]
    right = np.clip(np.searchsorted(ordered, query), 0, len(ordered) - 1)
    left = np.clip(right - 1, 0, len(ordered) - 1)
    pick = np.where(np.abs(ordered[left] - query) <= np.abs(ordered[right] - query), left, right)
    best = order[pick]
    best[np.abs(reference[best] - query) > max_slop_s * 1e9] = -1
    return best


class ApproximateSync:
    """Approximate-time synchronisation of several streams (message_filters is not everywhere).

    ``add(stream, stamp_ns, item)`` queues a message and returns the sets
    completed by it: tuples with one item per stream, all within ``max_slop_s``
    of each other. The pivot is the newest of the streams' oldest messages;
    every other stream contributes its message nearest to the pivot; a set is
    emitted when its spread is within the slop, and everything up to it is
    dropped (counted). Otherwise the oldest message of all is dropped (with
    streams arriving in stamp order it can no longer be in a set). Queues are
    bounded (the oldest goes first).
    """

    def __init__(self, streams: int, max_slop_s: float, queue_size: int = 30):
        if streams < 2:
            raise ValueError("synchronise at least two streams")
        self.max_slop_ns = int(max_slop_s * 1e9)
        self.queue_size = queue_size
        self.queues: list[list[tuple[int, object]]] = [[] for _ in range(streams)]
        self.dropped = 0
        self.emitted = 0

    def add(self, stream: int, stamp_ns: int, item) -> list[tuple]:
        queue = self.queues[stream]
        queue.append((int(stamp_ns), item))
        queue.sort(key=lambda entry: entry[0])
        if len(queue) > self.queue_size:
            del queue[0]
            self.dropped += 1
        out = []
        while all(self.queues):
            pivot = max(q[0][0] for q in self.queues)
            chosen = []
            for q in self.queues:
                index = min(range(len(q)), key=lambda i: abs(q[i][0] - pivot))
                chosen.append(index)
            stamps = [q[i][0] for q, i in zip(self.queues, chosen)]
            if max(stamps) - min(stamps) <= self.max_slop_ns:
                out.append(tuple(q[i][1] for q, i in zip(self.queues, chosen)))
                self.emitted += 1
                for q, i in zip(self.queues, chosen):
                    self.dropped += i
                    del q[:i + 1]
                continue
            # No set around the pivot: drop the oldest message of all and look again.
            oldest = min(range(len(self.queues)), key=lambda s: self.queues[s][0][0])
            del self.queues[oldest][0]
            self.dropped += 1
        return out
