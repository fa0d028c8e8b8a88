"""sim_ground_truth: the true skeletons of a simulated session, live, for every frame on /radar/adc.

When a fake DCA1000 streams a simulated session (``radarpose fake-dca --source
simulate --scene-seed N``), this node rebuilds the same scene from the same
parameters and publishes, for each RadarFrame it sees, the people's 13 joints
at that frame's time on ``/ground_truth/skeleton`` (one Skeleton per person,
``track_id`` = person, ``pose_label``), with the frame's header: what a camera
labeller would give, but exact. The frame number (bytes since the stream
started, divided by the frame size) says which frame of the session it is.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from radarpose_msgs.msg import RadarFrame, Skeleton

from radarpose_ros.core.body import POSE_NAMES, STUDY_POSES
from radarpose_ros.core.scene import SceneSpec, SimulatedScene
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, radar_config_from_frame, skeleton_from_array
from radarpose_ros.ros.markers import skeleton_markers
from radarpose_ros.ros.params import ParameterError, ParameterSet
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes
from radarpose_ros.ros.guard import subscribe


class SimGroundTruthNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sim_ground_truth", **kwargs)
        params = ParameterSet(self)
        self._seed = params.declare("scene_seed", 0, "seed of the simulated scene (the fake DCA1000's --scene-seed)",
                                    range=(0, 2**31 - 1))
        self._duration = params.declare("scene_duration_s", 20.0, "length of the simulated session before it loops "
                                        "(the fake DCA1000's --scene-duration), s", range=(0.1, 3600.0))
        self._subjects = params.declare("subjects", 1, "people in the simulated scene", range=(0, 8))
        poses = params.declare("poses", ",".join(STUDY_POSES), "comma-separated poses the people cycle through, "
                               f"of: {', '.join(sorted(POSE_NAMES))}")
        self._poses = tuple(p.strip() for p in poses.split(",") if p.strip())
        unknown = [p for p in self._poses if p not in POSE_NAMES]
        if unknown or not self._poses:
            raise ParameterError(f"parameter 'poses': unknown pose(s) {unknown or poses!r}; known: {sorted(POSE_NAMES)}")
        self._scene: SimulatedScene | None = None
        self._cycle = 1
        self.published = 0
        self.bad_frames = 0
        subscribe(self, RadarFrame, "/radar/adc", self._on_frame, SENSOR_QOS)
        self._skeleton_pub = self.create_publisher(Skeleton, "/ground_truth/skeleton", RELIABLE_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, "/ground_truth/skeleton/markers", RELIABLE_QOS)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "simulated ground truth", self._status)

    def _on_frame(self, msg: RadarFrame) -> None:
        if self._scene is None:
            try:
                config = radar_config_from_frame(msg)
            except (ConversionError, ValueError) as error:
                self.bad_frames += 1
                self.get_logger().warning(f"frame {msg.frame_number} rejected: {error}", throttle_duration_sec=5.0)
                return
            # Only the people matter here: no room, noise or leakage to build.
            self._scene = SimulatedScene(config, SceneSpec(duration_s=self._duration, seed=self._seed,
                                                           subjects=self._subjects, poses=self._poses, room=None,
                                                           noise=False, leakage=False))
            self._cycle = max(1, self._scene.frames)
        t = self._scene.frame_time_s(msg.frame_number % self._cycle)
        for track, person in enumerate(self._scene.people):
            joints, label = person.joints(t)
            self._skeleton_pub.publish(skeleton_from_array(joints, msg.header, track_id=track, pose_label=label))
            self._marker_pub.publish(skeleton_markers(joints, np.ones(len(joints)), msg.header,
                                                     namespace=f"truth_{track}", color=(0.9, 0.6, 0.1)))
        self.published += 1

    def _status(self):
        level = diagnostics.OK if self.published and not self.bad_frames else diagnostics.WARN
        return level, "publishing" if self.published else "waiting for /radar/adc", {
            "frames": self.published, "bad_frames": self.bad_frames, "scene_seed": self._seed,
            "subjects": self._subjects}


def main(args=None) -> int:
    return run_nodes([SimGroundTruthNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
