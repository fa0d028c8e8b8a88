"""mvdr_pointcloud: /radar/detections -> /radar/points (PointCloud2), one cloud per frame.

Wiring only; the processing is radarpose_ros.core.mvdr and .pointcloud. Each
cloud superimposes the points of the last ``window_frames`` frames (the
study's 9) inside the region of interest.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from radarpose_msgs.msg import RadarDetections

from radarpose_ros.core.mvdr import SELECTIONS, MvdrParams
from radarpose_ros.core.pointcloud import PointCloudBuilder, RegionOfInterest
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, detections_from_msg, pointcloud2_from_array
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes


class MvdrPointCloudNode(Node):
    def __init__(self, **kwargs):
        super().__init__("mvdr_pointcloud", **kwargs)
        p = ParameterSet(self)
        mvdr = MvdrParams(
            azimuth_min_deg=p.declare("azimuth_min_deg", -70.0, "azimuth grid start, deg", range=(-90.0, 0.0)),
            azimuth_max_deg=p.declare("azimuth_max_deg", 70.0, "azimuth grid end, deg", range=(0.0, 90.0)),
            azimuth_step_deg=p.declare("azimuth_step_deg", 1.0, "azimuth grid step, deg", range=(0.05, 10.0)),
            elevation_limit_deg=p.declare("elevation_limit_deg", 45.0, "largest |elevation|, deg",
                                          range=(0.0, 90.0)),
            diagonal_loading=p.declare("diagonal_loading", 0.01, "MVDR diagonal loading, relative to channel power",
                                       range=(0.0, 10.0)),
            forward_backward=p.declare("forward_backward", True,
                                       "forward-backward averaging of the ULA covariance (decorrelates "
                                       "coherent reflections)"),
            selection=p.declare("angle_selection", "top_k", "top_k (the study's K strongest angles) or peaks",
                                choices=SELECTIONS),
            angles_per_detection=p.declare("angles_per_detection", 10, "K", range=(1, 64)),
            peak_threshold_db=p.declare("peak_threshold_db", 6.0, "peaks: within this of the strongest, dB",
                                        range=(0.0, 60.0)),
        )
        roi = RegionOfInterest(
            x=(p.declare("roi_x_min", 0.5, "region of interest, radar_link x min, m", range=(-100.0, 100.0)),
               p.declare("roi_x_max", 4.0, "region of interest, radar_link x max, m", range=(-100.0, 100.0))),
            y=(p.declare("roi_y_min", -1.0, "region of interest, radar_link y min, m", range=(-100.0, 100.0)),
               p.declare("roi_y_max", 2.0, "region of interest, radar_link y max, m", range=(-100.0, 100.0))),
            z=(p.declare("roi_z_min", -1.0, "region of interest, radar_link z min, m", range=(-100.0, 100.0)),
               p.declare("roi_z_max", 2.0, "region of interest, radar_link z max, m", range=(-100.0, 100.0))),
        )
        self._builder = PointCloudBuilder(mvdr, roi, p.declare("window_frames", 9,
                                                                "frames superimposed in each cloud", range=(1, 100)))
        self._publisher = self.create_publisher(PointCloud2, "/radar/points", SENSOR_QOS)
        self.create_subscription(RadarDetections, "/radar/detections", self._on_detections, SENSOR_QOS)
        self.frames = 0
        self.rejected = 0
        self.last_points = 0
        self._busy_s = 0.0
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "MVDR point cloud", self._status)

    def _on_detections(self, msg: RadarDetections) -> None:
        start = time.perf_counter()
        try:
            detections = detections_from_msg(msg)
        except ConversionError as error:
            self.rejected += 1
            self.get_logger().warning(f"detections of frame {msg.frame_number} rejected: {error}",
                                      throttle_duration_sec=5.0)
            return
        cloud = self._builder.push(detections)
        self._publisher.publish(pointcloud2_from_array(cloud, msg.header))
        self.frames += 1
        self.last_points = len(cloud)
        self._busy_s += time.perf_counter() - start

    def _status(self):
        values = {"frames": self.frames, "rejected": self.rejected, "points": self.last_points,
                  "mean_processing_ms": 1e3 * self._busy_s / max(self.frames, 1)}
        if not self.frames:
            return diagnostics.WARN, "no detections yet", values
        return diagnostics.OK, "publishing", values


def main(args=None) -> int:
    return run_nodes([MvdrPointCloudNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
