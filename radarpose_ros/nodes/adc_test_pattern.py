"""adc_test_pattern: publishes RadarFrame test frames (one point target) on /radar/adc.

A stand-in radar for smoke tests and the smoke demo: no UDP, no hardware.
"""
from __future__ import annotations

from radarpose_msgs.msg import RadarFrame
from rclpy.node import Node
from std_msgs.msg import Header

from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.radar.test_pattern import point_target_frame
from radarpose_ros.paths import DEFAULT_RADAR_CFG, config_path
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import radar_frame_from_array
from radarpose_ros.ros.guard import every
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes
from radarpose_ros.topics import Topic


class AdcTestPatternNode(Node):
    def __init__(self, **kwargs):
        super().__init__("adc_test_pattern", **kwargs)
        params = ParameterSet(self)
        cfg_path = params.declare("radar_cfg", "",
                                  "mmWave SDK .cfg describing the frames to produce "
                                  "(empty: the package's config/awr1843_pose.cfg)")
        cfg_path = cfg_path or str(config_path(DEFAULT_RADAR_CFG))
        self._range_m = params.declare("target_range_m", 2.0, "range of the point target, m", range=(0.1, 50.0))
        self._velocity = params.declare("target_velocity_m_s", 0.0, "radial velocity of the target, m/s",
                                        range=(-20.0, 20.0))
        self._noise = params.declare("noise_std", 10.0, "receiver noise standard deviation, ADC counts",
                                     range=(0.0, 10000.0))
        self._frame_id = params.declare("frame_id", "radar_link", "frame_id of the published frames")
        self._config = load_cfg(cfg_path, log=self.get_logger().info)
        rate = params.declare("frame_rate_hz", float(self._config.frame_rate_hz),
                              "frames per second (default: the .cfg's frame period)", range=(0.1, 1000.0))
        self._publisher = self.create_publisher(RadarFrame, Topic.ADC, SENSOR_QOS)
        self._frame_number = 0
        self._timer = every(self, 1.0 / rate, self._publish_frame)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "test pattern", self._status)
        self.get_logger().info(
            f"publishing {rate:.2f} frames/s of a target at {self._range_m} m from {cfg_path}")

    def _publish_frame(self) -> None:
        words = point_target_frame(self._config, self._range_m, velocity_m_s=self._velocity,
                                   noise_std=self._noise, frame_index=self._frame_number)
        header = Header(frame_id=self._frame_id, stamp=self.get_clock().now().to_msg())
        self._publisher.publish(radar_frame_from_array(words, self._config, header, self._frame_number))
        self._frame_number += 1

    def _status(self):
        return diagnostics.OK, "publishing", {"frames": self._frame_number, "target_range_m": self._range_m}


def main(args=None) -> int:
    return run_nodes([AdcTestPatternNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
