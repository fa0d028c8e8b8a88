"""Callbacks that cannot take a node down: a message a callback cannot process is counted, logged
(throttled) and reported on /diagnostics, and the node goes on with the next one.

Every subscription and timer of the project's nodes is made through ``subscribe`` and ``every``. The
count and the last error are the node's ``CallbackGuard`` (``guard(node)``), which
``diagnostics.DiagnosticsPublisher`` reads: ``failed_callbacks`` in the values, and WARN while
failures keep coming.
"""
from __future__ import annotations

import threading
from typing import Any, Callable

from rclpy.node import Node

THROTTLE_S = 5.0


class CallbackGuard:
    def __init__(self, node: Node):
        self._node = node
        self._lock = threading.Lock()
        self.failures = 0
        self.last_error = ""

    def wrap(self, callback: Callable[..., Any], what: str) -> Callable[..., Any]:
        def guarded(*args):
            try:
                return callback(*args)
            except Exception as error:  # noqa: BLE001 (the node goes on; the failure is counted and said)
                with self._lock:
                    self.failures += 1
                    count = self.failures
                    self.last_error = f"{what}: {type(error).__name__}: {error}"
                self._node.get_logger().error(
                    f"{what} failed, the message is dropped ({type(error).__name__}: {error}); "
                    f"{count} failure(s) so far", throttle_duration_sec=THROTTLE_S)
                return None

        return guarded


def guard(node: Node) -> CallbackGuard:
    """The node's one CallbackGuard (made on first use)."""
    existing = getattr(node, "_radarpose_guard", None)
    if existing is None:
        existing = CallbackGuard(node)
        node._radarpose_guard = existing
    return existing


def subscribe(node: Node, msg_type, topic: str, callback: Callable[[Any], None], qos):
    """``node.create_subscription`` with the callback guarded."""
    return node.create_subscription(msg_type, topic, guard(node).wrap(callback, f"message on {topic}"), qos)


def every(node: Node, period_s: float, callback: Callable[[], None], what: str = ""):
    """``node.create_timer`` with the callback guarded."""
    name = what or getattr(callback, "__name__", "timer")
    return node.create_timer(period_s, guard(node).wrap(callback, f"timer {name}"))
