"""range_doppler: /radar/adc -> /radar/detections (CFAR + MVDR snapshots) and /radar/range_doppler (dB image).

Wiring only; the processing is radarpose_ros.core.range_doppler, .cfar and
.detections. The radar configuration comes with every RadarFrame; a change of
configuration restarts the processing (and its snapshot history).
"""
from __future__ import annotations

import time

from rclpy.node import Node
from sensor_msgs.msg import Image

from radarpose_msgs.msg import RadarDetections, RadarFrame

from radarpose_ros.core.adc import raw_to_cube
from radarpose_ros.core.cfar import METHODS, CfarParams
from radarpose_ros.core.detections import FrontEndParams, RangeDopplerFrontEnd
from radarpose_ros.core.range_doppler import WINDOWS, RangeDopplerParams, power_db
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import (ConversionError, array_from_radar_frame, detections_to_msg,
                                           image_from_map, radar_config_from_frame)
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes


class RangeDopplerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("range_doppler", **kwargs)
        p = ParameterSet(self)
        self._rd = RangeDopplerParams(
            range_fft=p.declare("range_fft", 0, "range FFT length (0: the fast length >= samples, 144 for 142)",
                                range=(0, 4096)),
            range_window=p.declare("range_window", "hann", "window along samples", choices=WINDOWS),
            doppler_window=p.declare("doppler_window", "hann", "window along chirp loops", choices=WINDOWS),
            clutter_removal=p.declare("clutter_removal", False,
                                      "subtract the mean over chirp loops (static clutter); off in the study"),
        )
        self._cfar = CfarParams(
            guard=(p.declare("cfar_guard_range", 10, "CFAR guard cells per side in range", range=(0, 64)),
                   p.declare("cfar_guard_doppler", 1, "CFAR guard cells per side in Doppler", range=(0, 32))),
            train=(p.declare("cfar_train_range", 5, "CFAR training cells per side in range", range=(0, 64)),
                   p.declare("cfar_train_doppler", 1, "CFAR training cells per side in Doppler", range=(0, 32))),
            pfa=p.declare("cfar_pfa", 1e-4, "probability of false alarm", range=(1e-12, 0.5)),
            method=p.declare("cfar_method", "ca", "ca (cell averaging) or os (ordered statistic)", choices=METHODS),
            os_rank=p.declare("cfar_os_rank", 0.75, "OS-CFAR order statistic, fraction of training cells",
                              range=(0.05, 1.0)),
            peak_grouping=p.declare("peak_grouping", False, "keep only local maxima (3 x 3) among detections"),
            max_detections=p.declare("max_detections", 256, "strongest detections kept per frame",
                                     range=(1, 4096)),
        )
        self._front = FrontEndParams(
            snapshots=p.declare("snapshots", 9, "frames of MVDR snapshots per detection (the study's 9)",
                                range=(1, 64)),
            min_range_m=p.declare("min_range_m", 0.3, "no detections nearer (TX-RX leakage)", range=(0.0, 100.0)),
            max_range_m=p.declare("max_range_m", 0.0, "no detections farther (0 = no limit)", range=(0.0, 100.0)),
            tdm_compensation=p.declare("tdm_compensation", True, "TDM-MIMO Doppler phase compensation"),
        )
        self._publish_image = p.declare("publish_image", True, "publish /radar/range_doppler (dB) while it has "
                                                               "subscribers")
        self._pipeline: RangeDopplerFrontEnd | None = None
        self._layout = None
        self._detections_pub = self.create_publisher(RadarDetections, "/radar/detections", SENSOR_QOS)
        self._image_pub = self.create_publisher(Image, "/radar/range_doppler", SENSOR_QOS)
        self.create_subscription(RadarFrame, "/radar/adc", self._on_frame, SENSOR_QOS)
        self.frames = 0
        self.rejected = 0
        self.last_detections = 0
        self._busy_s = 0.0
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "range-Doppler + CFAR", self._status)

    def _on_frame(self, msg: RadarFrame) -> None:
        start = time.perf_counter()
        try:
            config = radar_config_from_frame(msg)
            cube = raw_to_cube(array_from_radar_frame(msg), config)
        except (ConversionError, ValueError) as error:
            self.rejected += 1
            self.get_logger().warning(f"frame {msg.frame_number} rejected: {error}", throttle_duration_sec=5.0)
            return
        layout = (config.profile, config.tx_order, config.rx_count, config.chirp_loops, config.iq_order)
        if layout != self._layout:
            self._pipeline = RangeDopplerFrontEnd(config, self._rd, self._cfar, self._front)
            self._layout = layout
            self.get_logger().info(
                f"processing {config.chirp_loops} loops x {config.num_virtual_channels} channels x "
                f"{config.samples_per_chirp} samples (range FFT {self._pipeline.processor.range_fft}, "
                f"bin {self._pipeline.processor.range_bin_m * 100:.2f} cm)")
        detections = self._pipeline.process(cube, msg.frame_number)
        self._detections_pub.publish(detections_to_msg(detections, msg.header))
        if self._publish_image and self._image_pub.get_subscription_count():  # built only when listened to
            self._image_pub.publish(image_from_map(power_db(self._pipeline.power_map), msg.header))
        self.frames += 1
        self.last_detections = len(detections)
        self._busy_s += time.perf_counter() - start

    def _status(self):
        values = {"frames": self.frames, "rejected_frames": self.rejected, "detections": self.last_detections,
                  "mean_processing_ms": 1e3 * self._busy_s / max(self.frames, 1)}
        if not self.frames:
            return diagnostics.WARN, "no frames yet", values
        return diagnostics.OK, "processing", values


def main(args=None) -> int:
    return run_nodes([RangeDopplerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
