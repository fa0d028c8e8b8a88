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

import dataclasses

import numpy as np
from radarpose_msgs.msg import RadarFrame, Skeleton
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from radarpose_ros.core.sim.body import POSE_NAMES, STUDY_POSES
from radarpose_ros.core.sim.clips import load_clips
from radarpose_ros.core.sim.motion import MAX_MOTION_RATE, MAX_TURN_DEG, MAX_VARY_DEG, MIN_MOTION_RATE, MotionClipError
from radarpose_ros.core.sim.scene import MAX_STAND_Y_M, SceneSpec, SimulatedScene, randomised_spec
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import ConversionError, radar_config_from_frame, skeleton_from_array
from radarpose_ros.ros.guard import subscribe
from radarpose_ros.ros.markers import skeleton_markers
from radarpose_ros.ros.params import ParameterError, ParameterSet
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes
from radarpose_ros.topics import Topic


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
        motions = params.declare("motions", [""], "motion-capture clips (files or folders) the people follow instead "
                                 "of poses (the fake DCA1000's --motion); [''] = none")
        self._motions = tuple(m for m in motions if m)
        self._mount_height = params.declare("mount_height_m", 0.0, "the radar's height above the floor (the fake "
                                            "DCA1000's --mount-height); 0 = the default 1 m", range=(0.0, 5.0))
        self._mount_pitch = params.declare("mount_pitch_deg", 0.0, "the radar's pitch (--mount-pitch), deg",
                                           range=(-60.0, 60.0))
        self._crossing = params.declare("crossing", False, "with motions: the people walk across the view, passing "
                                        "each other (the fake DCA1000's --crossing)")
        self._randomise = params.declare("randomise", False, "the scene drawn as `--randomise` draws it (with `subjects` people)")
        self._stand_y = params.declare("stand_y_m", 0.0, "one person holding poses stands this far to the side of "
                                       "boresight (the fake DCA1000's --stand-y), m", range=(-MAX_STAND_Y_M, MAX_STAND_Y_M))
        if self._stand_y and (self._subjects != 1 or self._motions):
            raise ParameterError("parameter 'stand_y_m' places one person holding poses: subjects 1 and no motions")
        self._motion_rate = params.declare("motion_rate", 1.0, "with motions: every clip played this many times as "
                                           "fast (the fake DCA1000's --motion-rate)",
                                           range=(MIN_MOTION_RATE, MAX_MOTION_RATE))
        arms = params.declare("motion_arms", [""], "with motions: person k moves its arms as this clip k does (the "
                              "fake DCA1000's --motion-arms); [''] = none")
        self._motion_arms = tuple(a for a in arms if a)
        self._motion_vary = params.declare("motion_vary_deg", 0.0, "with motions: smooth random trunk and arm "
                                           "variation up to this (the fake DCA1000's --motion-vary), deg",
                                           range=(0.0, MAX_VARY_DEG))
        self._motion_turn = params.declare("motion_turn_deg", 0.0, "with motions: smooth random turns of the body "
                                           "and its path up to this (the fake DCA1000's --motion-turn), deg",
                                           range=(0.0, MAX_TURN_DEG))
        # The scene fields these parameters set (named as the parameters), where not at their defaults: a
        # parameter at its default leaves the scene's own value (a randomised mounting, say).
        self._changes = {field: value for field, value, default in (
            ("mount_height_m", self._mount_height, 0.0), ("mount_pitch_deg", self._mount_pitch, 0.0),
            ("stand_y_m", self._stand_y, 0.0), ("motion_rate", self._motion_rate, 1.0),
            ("motion_arms", self._motion_arms, ()), ("motion_vary_deg", self._motion_vary, 0.0),
            ("motion_turn_deg", self._motion_turn, 0.0)) if value != default}
        changed = [field for field in self._changes if field.startswith("motion_")]
        if changed and not self._motions:
            raise ParameterError(f"parameter(s) {', '.join(changed)} change the motions' clips: set 'motions'")
        for name, clips in (("motions", self._motions), ("motion_arms", self._motion_arms)):
            try:
                load_clips(clips)  # a bad clip: one error at start
            except MotionClipError as error:
                raise ParameterError(f"parameter '{name}': {error}") from None
        self._scene: SimulatedScene | None = None
        self._cycle = 1
        self.published = 0
        self.bad_frames = 0
        subscribe(self, RadarFrame, Topic.ADC, self._on_frame, SENSOR_QOS)
        self._skeleton_pub = self.create_publisher(Skeleton, Topic.TRUTH, RELIABLE_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, Topic.TRUTH_MARKERS, RELIABLE_QOS)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "simulated ground truth", self._status)

    def _on_frame(self, msg: RadarFrame) -> None:
        if self._scene is None:
            try:
                config = radar_config_from_frame(msg)
            except (ConversionError, ValueError) as error:
                self.bad_frames += 1
                self.get_logger().warning(f"frame {msg.frame_number} rejected: {error}", throttle_duration_sec=5.0)
                return
            self._scene = SimulatedScene(config, self._spec())
            self._cycle = max(1, self._scene.frames)
        t = self._scene.frame_time_s(msg.frame_number % self._cycle)
        mounting = self._scene.mounting
        for track, person in enumerate(self._scene.people):
            joints, label = person.joints(t)
            if mounting.pitch_deg:
                joints = mounting.level_to_radar(joints)
            self._skeleton_pub.publish(skeleton_from_array(joints, msg.header, track_id=track, pose_label=label))
            self._marker_pub.publish(skeleton_markers(joints, np.ones(len(joints)), msg.header,
                                                     namespace=f"truth_{track}", color=(0.9, 0.6, 0.1)))
        self.published += 1

    def _spec(self) -> SceneSpec:
        """The fake card's scene, people only: no room, noise or leakage to build (they do not move people)."""
        if self._randomise:
            spec = randomised_spec(self._seed, self._duration, self._motions, self._poses, self._subjects)
        else:
            spec = SceneSpec(duration_s=self._duration, seed=self._seed, subjects=self._subjects, poses=self._poses,
                             motions=self._motions, crossing=self._crossing and bool(self._motions))
        return dataclasses.replace(spec, room=None, noise=False, leakage=False, **self._changes)

    def _status(self):
        level = diagnostics.OK if self.published and not self.bad_frames else diagnostics.WARN
        return level, "publishing" if self.published else "waiting for /radar/adc", {
            "frames": self.published, "bad_frames": self.bad_frames, "scene_seed": self._seed,
            "subjects": self._subjects}


def main(args=None) -> int:
    return run_nodes([SimGroundTruthNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
