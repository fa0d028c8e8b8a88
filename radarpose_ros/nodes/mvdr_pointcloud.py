"""mvdr_pointcloud: /radar/detections -> /radar/points (PointCloud2), one cloud per frame.

Wiring only; the processing is core.dsp.pipeline's point-cloud stage (core.dsp.mvdr, .pointcloud). Each
cloud superimposes the points of the last ``window_frames`` frames (the
study's 9) inside the region of interest.
"""
from __future__ import annotations

import time

from radarpose_msgs.msg import RadarDetections
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from radarpose_ros.core.dsp.pipeline import MVDR_POINTCLOUD_PARAMETERS, PipelineParams
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, detections_from_msg, pointcloud2_from_array
from radarpose_ros.ros.guard import subscribe
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes
from radarpose_ros.topics import Topic


class MvdrPointCloudNode(Node):
    def __init__(self, **kwargs):
        super().__init__("mvdr_pointcloud", **kwargs)
        p = ParameterSet(self)
        params = PipelineParams.from_values({"mvdr_pointcloud": p.declare_stage(MVDR_POINTCLOUD_PARAMETERS)})
        self._builder = params.cloud_builder()
        self._publisher = self.create_publisher(PointCloud2, Topic.POINTS, SENSOR_QOS)
        subscribe(self, RadarDetections, Topic.DETECTIONS, self._on_detections, SENSOR_QOS)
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
                  "dropped_nonfinite_detections": self._builder.dropped_detections,
                  "mean_processing_ms": 1e3 * self._busy_s / max(self.frames, 1)}
        if not self.frames:
            return diagnostics.WARN, "no detections yet", values
        if self._builder.dropped_detections:
            return diagnostics.WARN, "publishing; detections with non-finite values were dropped", values
        return diagnostics.OK, "publishing", values


def main(args=None) -> int:
    return run_nodes([MvdrPointCloudNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
