"""adc_monitor: checks RadarFrame messages on /radar/adc and reports what it sees.

Decodes every frame into its complex cube, finds the strongest range bin of
the channel-summed range profile, and logs once per period: frames/s, lost
bytes, incomplete frames and the strongest range.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.fft
from rclpy.node import Node

from radarpose_msgs.msg import RadarFrame

from radarpose_ros.core.adc import raw_to_cube
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, array_from_radar_frame, radar_config_from_frame
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes


class AdcMonitorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("adc_monitor", **kwargs)
        params = ParameterSet(self)
        period = params.declare("report_period_s", 1.0, "seconds between report lines", range=(0.1, 60.0))
        self._subscription = self.create_subscription(RadarFrame, "/radar/adc", self._on_frame, SENSOR_QOS)
        self.frames = 0
        self.bad_frames = 0
        self.lost_bytes = 0
        self.incomplete = 0
        self.last_range_m = float("nan")
        self._window_frames = 0
        self._window_start = time.monotonic()
        self._rate = 0.0
        self._timer = self.create_timer(period, self._report)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "adc stream", self._status)

    def _on_frame(self, msg: RadarFrame) -> None:
        try:
            config = radar_config_from_frame(msg)
            cube = raw_to_cube(array_from_radar_frame(msg), config)
        except (ConversionError, ValueError) as error:
            self.bad_frames += 1
            self.get_logger().warning(f"frame {msg.frame_number} rejected: {error}", throttle_duration_sec=5.0)
            return
        profile = np.abs(scipy.fft.fft(cube, axis=-1)).sum(axis=(0, 1))
        self.last_range_m = float(np.argmax(profile[1:]) + 1) * config.range_resolution_m
        self.frames += 1
        self._window_frames += 1
        self.lost_bytes += msg.lost_bytes
        self.incomplete += not msg.complete

    def _report(self) -> None:
        now = time.monotonic()
        self._rate = self._window_frames / max(now - self._window_start, 1e-9)
        self._window_frames, self._window_start = 0, now
        self.get_logger().info(
            f"{self._rate:5.1f} frames/s, {self.frames} frames, {self.lost_bytes} lost bytes, "
            f"{self.incomplete} incomplete, strongest range {self.last_range_m:.2f} m")

    def _status(self):
        level = diagnostics.OK if self.frames and not self.bad_frames else diagnostics.WARN
        message = "receiving" if self.frames else "no frames yet"
        return level, message, {"frames_per_s": self._rate, "frames": self.frames, "bad_frames": self.bad_frames,
                                "lost_bytes": self.lost_bytes, "incomplete_frames": self.incomplete,
                                "strongest_range_m": self.last_range_m}


def main(args=None) -> int:
    return run_nodes([AdcMonitorNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
