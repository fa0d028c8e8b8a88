"""Diagnostics at 1 Hz on /diagnostics for every node (diagnostic_updater is
not available from PyPI, so this is the project's own small updater)."""
from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from radarpose_ros.ros.guard import guard
from radarpose_ros.topics import Topic

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE

StatusCallback = Callable[[], tuple[bytes, str, dict[str, object]]]


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus named '<node name>: <task>' per period.

    ``status`` returns (level, message, values); values become KeyValue pairs.
    """

    def __init__(self, node: Node, task: str, status: StatusCallback, period_s: float = 1.0,
                 hardware_id: str = ""):
        self._node = node
        self._name = f"{node.get_name()}: {task}"
        self._status = status
        self._hardware_id = hardware_id
        self._publisher = node.create_publisher(DiagnosticArray, Topic.DIAGNOSTICS, 10)
        self._guard = guard(node)
        self._failures_reported = 0
        self._timer = node.create_timer(period_s, self._guard.wrap(self.publish, "diagnostics"))

    def publish(self) -> None:
        try:
            level, message, values = self._status()
        except Exception as error:  # noqa: BLE001 (a status that cannot be made is itself the status)
            level, message, values = ERROR, f"status unavailable: {type(error).__name__}: {error}", {}
        failures = self._guard.failures
        values = {**values, "failed_callbacks": failures}
        if failures > self._failures_reported:
            if level < WARN:
                level = WARN
            message = f"{message}; {failures - self._failures_reported} message(s) failed ({self._guard.last_error})"
        self._failures_reported = failures
        status = DiagnosticStatus(level=level, name=self._name, message=message,
                                  hardware_id=self._hardware_id,
                                  values=[KeyValue(key=str(k), value=_format(v)) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _format(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
