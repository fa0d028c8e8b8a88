"""gt_labeller: camera ground truth (the study's RealSense + YOLOv8-pose, thesis 4.6) as a live node.

Subscribes to a color image, the depth image aligned to it and the color
CameraInfo (realsense2_camera's topic names by default; remap as needed),
synchronises them by stamp (core.timesync.ApproximateSync, ``max_slop_s``),
and labels them with core.camera.labeller: people found with a YOLO-pose ONNX
model (core.camera.yolo_pose), the best ``max_people`` (1 by default) lifted
to 3D with the depth and intrinsics, moved into ``radar_link`` with the
camera-to-radar extrinsic (core.camera.geometry), repaired as the study does
when enabled, and tracked over frames; each person is one Skeleton on
``/ground_truth/skeleton`` with its ``track_id`` (and markers on
``/ground_truth/skeleton/markers``).

A frame that cannot be used (an image of the wrong encoding or size, no
person, an implausible skeleton) is counted in /diagnostics and logged,
throttled; the node keeps running.
"""
from __future__ import annotations

import numpy as np
from radarpose_msgs.msg import Skeleton
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from radarpose_ros.core.camera.geometry import OPTICAL_TO_RADAR_UPRIGHT, Extrinsic, Intrinsics, quaternion_matrix
from radarpose_ros.core.camera.labeller import CameraLabeller, LabellerParams
from radarpose_ros.core.camera.yolo_pose import KeypointModelError, YoloPoseDetector
from radarpose_ros.core.timesync import ApproximateSync, stamp_ns
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, depth_from_image, rgb_from_image, skeleton_from_array
from radarpose_ros.ros.guard import every, subscribe
from radarpose_ros.ros.markers import skeleton_markers
from radarpose_ros.ros.params import ParameterError, ParameterSet
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from radarpose_ros.ros.spin import NodeStartError, run_nodes
from radarpose_ros.topics import Topic

# Reliable, a short queue: a 640 x 480 image is bigger than Fast DDS's shared-memory segment and is
# fragmented over UDP, where best effort loses many.
CAMERA_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


class GtLabellerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("gt_labeller", **kwargs)
        p = ParameterSet(self)
        model = p.declare("model", "", "YOLOv8/YOLO11-pose ONNX export (see docs/camera.md for the export)")
        color = p.declare("color_topic", Topic.CAMERA_COLOR, "color image topic")
        depth = p.declare("depth_topic", Topic.CAMERA_DEPTH,
                          "depth image aligned to the color image")
        info = p.declare("camera_info_topic", Topic.CAMERA_INFO, "color CameraInfo topic")
        self._depth_scale = p.declare("depth_scale", 0.001, "metres per unit of a 16UC1 depth image "
                                      "(0.001 for RealSense)", range=(1e-6, 1.0))
        translation = p.declare("camera_to_radar_translation", [0.0, 0.0, 0.0], "[x, y, z] of the camera optical "
                                "frame's origin in radar_link, m")
        rotation = p.declare("camera_to_radar_rotation", list(OPTICAL_TO_RADAR_UPRIGHT), "quaternion [x, y, z, w] "
                             "of the camera optical frame's orientation in radar_link (default: upright camera "
                             "looking along the radar's boresight)")
        source = p.declare("source", "topics", "where frames come from: topics (realsense2_camera or a bag) or "
                           "pyrealsense2 (the camera directly, when pyrealsense2 is installed)",
                           choices=("topics", "pyrealsense2"))
        image_qos = p.declare("image_qos", "reliable", "QoS of the camera subscriptions: reliable (what "
                              "realsense2_camera offers by default; large images survive) or sensor_data (best "
                              "effort, also matches best-effort publishers)", choices=("reliable", "sensor_data"))
        slop = p.declare("max_slop_s", 0.03, "largest stamp difference of a synchronised color/depth/info set, s",
                         range=(0.001, 1.0))
        self._score = p.declare("score_threshold", 0.25, "person score threshold", range=(0.0, 1.0))
        self._min_keypoint = p.declare("min_keypoint_confidence", 0.3, "keypoints below this are missing",
                                       range=(0.0, 1.0))
        self._window = p.declare("depth_window_px", 2, "half-size of the depth median window, pixels",
                                 range=(0, 20))
        self._repair_ankles = p.declare("repair_ankles", True, "rebuild a missing ankle from hip and knee (study)")
        self._repair_wrists = p.declare("repair_wrists", True, "mirror a missing wrist across the mid-plane (study)")
        self._reject = p.declare("reject_implausible", True, "drop skeletons with implausible bones or left/right")
        self._frame_id = p.declare("frame_id", "radar_link", "frame of the published skeletons")
        max_people = p.declare("max_people", 1, "people labelled per image (the best-scored first), each its own "
                               "Skeleton on /ground_truth/skeleton with a track_id kept over frames",
                               range=(1, 16))
        if len(translation) != 3 or len(rotation) != 4:
            raise ParameterError("camera_to_radar_translation needs 3 values and camera_to_radar_rotation 4")
        try:
            quaternion_matrix(rotation)
            self._detector = YoloPoseDetector(model, score_threshold=self._score)
        except (KeypointModelError, ValueError) as error:
            raise NodeStartError(f"gt_labeller: {error}") from None
        self._extrinsic = Extrinsic(tuple(translation), tuple(rotation))
        self._labeller = CameraLabeller(self._detector, self._extrinsic, LabellerParams(
            max_people=max_people, min_keypoint_confidence=self._min_keypoint, depth_window_px=self._window,
            repair_ankles=self._repair_ankles, repair_wrists=self._repair_wrists, reject_implausible=self._reject))
        self.last_people = 0
        self._sync = ApproximateSync(3, slop)
        self._camera = None
        if source == "pyrealsense2":
            self._camera = _RealSense(self)  # NodeStartError when pyrealsense2 or the camera is missing
        else:
            qos = CAMERA_QOS if image_qos == "reliable" else SENSOR_QOS
            subscribe(self, Image, color, lambda m: self._add(0, m), qos)
            subscribe(self, Image, depth, lambda m: self._add(1, m), qos)
            subscribe(self, CameraInfo, info, lambda m: self._add(2, m), qos)
        self._skeleton_pub = self.create_publisher(Skeleton, Topic.TRUTH, RELIABLE_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, Topic.TRUTH_MARKERS, RELIABLE_QOS)
        self.counts = {"sets": 0, "published": 0, "no_person": 0, "bad_images": 0, "rejected": 0,
                       "ankles_rebuilt": 0, "wrists_mirrored": 0}
        self.last_error = ""
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "camera ground truth", self._status)

    def _add(self, stream: int, msg) -> None:
        for color, depth, info in self._sync.add(stream, stamp_ns(msg.header), msg):
            self._label(color, depth, info)

    def _label(self, color: Image, depth: Image, info: CameraInfo) -> None:
        self.counts["sets"] += 1
        try:
            rgb = rgb_from_image(color)
            depth_values, metric = depth_from_image(depth)
            if depth_values.shape != rgb.shape[:2]:
                raise ConversionError(f"depth image {depth_values.shape[1]} x {depth_values.shape[0]} is not aligned "
                                      f"to the {rgb.shape[1]} x {rgb.shape[0]} color image")
            intrinsics = Intrinsics.from_k(info.k, info.width, info.height)
        except (ConversionError, ValueError) as error:
            self._skip("bad_images", str(error))
            return
        self._label_arrays(rgb, depth_values, 1.0 if metric else self._depth_scale, intrinsics, color.header)

    def _label_arrays(self, rgb: np.ndarray, depth_values: np.ndarray, depth_scale: float, intrinsics: Intrinsics,
                      header) -> None:
        labelled = self._labeller.label(stamp_ns(header) * 1e-9, rgb, depth_values, depth_scale, intrinsics)
        for why in labelled.rejected:
            self._skip("rejected", why)
        if not labelled.detected:
            self._skip("no_person", "no person in the image")
        header.frame_id = self._frame_id
        for person in labelled.people:
            self.counts["ankles_rebuilt"] += len(person.report.ankles_rebuilt)
            self.counts["wrists_mirrored"] += len(person.report.wrists_mirrored)
            self._skeleton_pub.publish(skeleton_from_array(person.joints, header, person.confidence,
                                                           score=person.score, track_id=person.track_id))
            self._marker_pub.publish(skeleton_markers(person.joints, person.confidence, header,
                                                      namespace=f"ground_truth_{person.track_id}"
                                                      if self._labeller.params.max_people > 1 else "ground_truth",
                                                      color=(0.9, 0.6, 0.1)))
            self.counts["published"] += 1
        self.last_people = len(labelled.people)

    def close(self) -> None:
        if self._camera is not None:
            self._camera.stop()

    def _skip(self, counter: str, why: str) -> None:
        self.counts[counter] += 1
        self.last_error = why
        self.get_logger().warning(f"frame skipped: {why}", throttle_duration_sec=5.0)

    def _status(self):
        values = dict(self.counts, sync_dropped=self._sync.dropped, last_problem=self.last_error,
                      people=self.last_people)
        if not self.counts["sets"]:
            return diagnostics.WARN, "no synchronised color/depth/camera_info yet", values
        if self.counts["bad_images"] or self.counts["published"] == 0:
            return diagnostics.WARN, self.last_error or "no skeleton yet", values
        return diagnostics.OK, "labelling", values


class _RealSense:
    """Direct capture with pyrealsense2 (optional): color + depth aligned to color, 640 x 480 at 30 Hz,
    polled by a timer; the frames go through the same labelling as the topics. Not tested here (no camera)."""

    def __init__(self, node: GtLabellerNode):
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise NodeStartError("gt_labeller: source pyrealsense2 needs the pyrealsense2 package "
                                 "(pip install pyrealsense2), or use source:=topics with realsense2_camera") from None
        self._rs, self._node = rs, node
        config = rs.config()
        config.enable_stream(rs.stream.color, 640, 480, rs.format.rgb8, 30)
        config.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 30)
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as error:
            raise NodeStartError(f"gt_labeller: no RealSense camera could be started ({error})") from None
        self._depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
        self._align = rs.align(rs.stream.color)
        every(node, 1.0 / 60, self._poll)

    def _poll(self) -> None:
        frames = self._pipeline.poll_for_frames()
        if not frames:
            return
        frames = self._align.process(frames)
        color, depth = frames.get_color_frame(), frames.get_depth_frame()
        if not color or not depth:
            return
        k = color.profile.as_video_stream_profile().intrinsics
        intrinsics = Intrinsics(k.fx, k.fy, k.ppx, k.ppy, k.width, k.height)
        stamp = self._node.get_clock().now().to_msg()
        self._node.counts["sets"] += 1
        self._node._label_arrays(np.asanyarray(color.get_data()), np.asanyarray(depth.get_data()),
                                 self._depth_scale, intrinsics, Header(stamp=stamp))

    def stop(self) -> None:
        self._pipeline.stop()


def main(args=None) -> int:
    return run_nodes([GtLabellerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
