"""pose_inference: /radar/points -> /radar/skeleton (radarpose_msgs/Skeleton) + /radar/skeleton/markers.

Wiring only; the model is radarpose_ros.core.pose.model (onnxruntime). Clouds with
fewer than ``min_points`` points give no skeleton (counted); otherwise the
skeleton's score grows with the number of points, up to 1 at a full feature map.
Skeletons are scaled to the person's height estimated over the stream when the
model carries a height adaptation and ``height_adaptation`` is on
(core.pose.height), then smoothed over the stream with the model's weight unless
the ``smoothing`` parameter sets one (core.pose.smoothing).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Pose, PoseArray
from radarpose_msgs.msg import Skeleton, SkeletonArray
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from radarpose_ros.core.dsp.pipeline import POSE_INFERENCE_PARAMETERS, PeopleStage, PipelineParams, PoseStage
from radarpose_ros.core.dsp.pointcloud import FRAME_AGE, OPTIONAL_FIELDS
from radarpose_ros.core.pose.features import missing_frame_age
from radarpose_ros.core.pose.model import ModelError, PoseModel
from radarpose_ros.core.timesync import stamp_ns
from radarpose_ros.paths import DEFAULT_POSE_MODEL, config_path
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, array_from_pointcloud2, skeleton_from_array
from radarpose_ros.ros.guard import subscribe
from radarpose_ros.ros.markers import skeleton_markers, track_colour
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from radarpose_ros.ros.spin import NodeStartError, run_nodes
from radarpose_ros.topics import Topic


class PoseInferenceNode(Node):
    def __init__(self, **kwargs):
        super().__init__("pose_inference", **kwargs)
        p = ParameterSet(self)
        model_path = p.declare("model", "", "skeleton model (.onnx with radarpose metadata); empty: the package's "
                                            f"config/models/{DEFAULT_POSE_MODEL}") or str(config_path(
                                                f"models/{DEFAULT_POSE_MODEL}"))
        providers = p.declare("providers", ["cpu"], "onnxruntime execution providers in order of preference: "
                                                    "cpu, cuda, tensorrt (or full provider names)")
        trt_cache = p.declare("tensorrt_engine_cache", "", "folder where the TensorRT provider keeps the engines it "
                                                           "builds (a restart then loads them); '' = no cache")
        trt_fp16 = p.declare("tensorrt_fp16", False, "let the TensorRT provider run in FP16")
        params = PipelineParams.from_values({"pose_inference": p.declare_stage(POSE_INFERENCE_PARAMETERS)})
        try:
            self._model = PoseModel(model_path, list(providers), log=self.get_logger().warning,
                                    tensorrt_cache=trt_cache, tensorrt_fp16=trt_fp16)
        except ModelError as error:
            raise NodeStartError(f"pose model refused: {error}") from None
        # `ros2 param get /pose_inference model` shows the model loaded, not the '' that means the default.
        p.set_read("model", str(Path(model_path).resolve()))
        # A model trained on windows of several single-frame clouds (MARS) sees the same here.
        self._stage = PoseStage(self._model, params)
        self._people = PeopleStage(self._model, params)
        self._skeleton_from = params.pose_inference["skeleton_from"]
        self._skeleton_pub = self.create_publisher(Skeleton, Topic.SKELETON, RELIABLE_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, Topic.SKELETON_MARKERS, RELIABLE_QOS)
        self._skeletons_pub = self.create_publisher(SkeletonArray, Topic.SKELETONS, RELIABLE_QOS)
        self._people_pub = self.create_publisher(PoseArray, Topic.PEOPLE, RELIABLE_QOS)
        self._people_marker_pub = self.create_publisher(MarkerArray, Topic.SKELETONS_MARKERS, RELIABLE_QOS)
        self.people_frames = 0
        self.last_people = 0
        subscribe(self, PointCloud2, Topic.POINTS, self._on_cloud, SENSOR_QOS)
        self.clouds = 0
        self.skeletons = 0
        self.skipped = 0
        self.rejected = 0
        self.without_frame_age = 0  # clouds without the field that the model's recent/age channels read
        self._busy_s = 0.0
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "pose inference", self._status)
        context = f", with the window {self._stage.context_s:g} s earlier" if self._stage.context_s else ""
        self.get_logger().info(f"model {model_path} on {self._model.providers}, input {self._model.input_shape}"
                               f"{context}, window {self._model.metadata.window} cloud(s), smoothing weight "
                               f"{self._stage.weight:g}, height adaptation "
                               f"{'on' if self._stage.adaptation else 'off'}, mounting "
                               f"{self._stage.mounting.height_m:g} m, pitch {self._stage.mounting.pitch_deg:g} deg")

    def _on_cloud(self, msg: PointCloud2) -> None:
        start = time.perf_counter()
        self.clouds += 1
        try:
            # The optional fields where the cloud has them: micro_motion tells the people tracker who moved.
            cloud = array_from_pointcloud2(msg, fields=self._model.spec.cloud_fields, optional=OPTIONAL_FIELDS)
        except ConversionError as error:
            self.rejected += 1
            self.get_logger().warning(f"cloud rejected: {error}", throttle_duration_sec=5.0)
            return
        missing = missing_frame_age(self._model.spec, cloud.dtype.names)
        if missing:
            self.without_frame_age += 1
            self.get_logger().warning(f"{Topic.POINTS} {missing}", once=True)
        people = self._publish_people(msg.header, cloud)
        track = Skeleton.NO_TRACK
        if self._skeleton_from == "person":  # the most confident person: the one with the most points
            best = max(people or [], key=lambda person: person.points, default=None)
            joints, points, track = (best.joints, best.points, best.track_id) if best else (None, 0, track)
        else:
            joints, points = self._stage.push(stamp_ns(msg.header), cloud)
        if joints is None:
            self.skipped += 1
            return
        score = min(1.0, points / self._model.spec.full_cloud)
        confidence = np.full(len(joints), score, dtype=np.float32)
        self._skeleton_pub.publish(skeleton_from_array(joints, msg.header, confidence, score=score, track_id=track))
        if self._marker_pub.get_subscription_count():  # built only when listened to
            self._marker_pub.publish(skeleton_markers(joints, confidence, msg.header))
        self.skeletons += 1
        self._busy_s += time.perf_counter() - start

    def _publish_people(self, header, cloud) -> list | None:
        """One tracked skeleton per person, while anyone listens to /radar/skeletons, /radar/people or their
        markers (the tracks start again when listening starts), and every frame with skeleton_from 'person'.
        Returns the people (core.dsp.pipeline.PersonEstimate), or None when tracking did not run."""
        listening = (self._skeletons_pub.get_subscription_count() + self._people_pub.get_subscription_count()
                     + self._people_marker_pub.get_subscription_count())
        if (not listening and self._skeleton_from != "person") or self._people.max_people == 0:
            return None
        people = self._people.push(stamp_ns(header), cloud)
        self.people_frames += 1
        self.last_people = len(people)
        if not listening:
            return people
        full = self._model.spec.full_cloud
        skeletons = SkeletonArray(header=header)
        poses = PoseArray(header=header)
        markers = MarkerArray()
        for person in people:
            score = min(1.0, person.points / full)
            confidence = np.full(len(person.joints), score, dtype=np.float32)
            skeletons.skeletons.append(skeleton_from_array(person.joints, header, confidence, score=score,
                                                           track_id=person.track_id))
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = (float(v) for v in person.position)
            yaw = float(np.arctan2(person.velocity[1], person.velocity[0]))  # the heading of its motion
            pose.orientation.z, pose.orientation.w = float(np.sin(yaw / 2)), float(np.cos(yaw / 2))
            poses.poses.append(pose)
            if self._people_marker_pub.get_subscription_count():
                markers.markers.extend(skeleton_markers(person.joints, confidence, header,
                                                        namespace=f"person_{person.track_id}",
                                                        color=track_colour(person.track_id)).markers)
        self._skeletons_pub.publish(skeletons)
        self._people_pub.publish(poses)
        if markers.markers:
            self._people_marker_pub.publish(markers)
        return people

    def _status(self):
        values = {"clouds": self.clouds, "skeletons": self.skeletons, "skipped_small_clouds": self.skipped,
                  "rejected_clouds": self.rejected, "clouds_without_frame_age": self.without_frame_age,
                  "dropped_nonfinite_points": self._stage.dropped_points,
                  "nonfinite_skeletons_withheld": self._stage.nonfinite_outputs,
                  "mean_inference_ms": 1e3 * self._busy_s / max(self.skeletons, 1),
                  "providers": ",".join(self._model.providers)}
        values["people"] = self.last_people
        values["people_frames"] = self.people_frames
        if self._stage.height_factor is not None:
            values["height_factor"] = round(self._stage.height_factor, 4)
        if self._stage.context_s:  # a stream's first windows, and any after a gap, have no earlier one
            values["windows_without_earlier_window"] = self._stage.without_earlier
        if not self.skeletons:
            return diagnostics.WARN, "no skeleton yet", values
        if self._stage.nonfinite_outputs or self._stage.dropped_points:
            return diagnostics.WARN, "estimating; non-finite input or output was dropped", values
        if self.without_frame_age:
            return diagnostics.WARN, f"estimating; clouds without {FRAME_AGE}, which the model's input needs", values
        return diagnostics.OK, "estimating", values


def main(args=None) -> int:
    return run_nodes([PoseInferenceNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
