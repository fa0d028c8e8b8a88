"""Camera ground truth of every person a keypoint model finds, with track ids over frames. No ROS import.

One synchronised color + aligned depth image -> the people in ``radar_link``: the detector's people
(core.camera.yolo_pose: highest score first, at most ``max_people``), each lifted to 3D with the depth
and the intrinsics and moved into ``radar_link`` (core.camera.geometry.lift_keypoints), repaired as the
study does and checked for plausibility (core.camera.geometry.repair); the people kept are tracked over
frames on the floor plane by their hips (core.pose.tracking, every track published from its first
frame), so that a person keeps one ``track_id`` while the detector's order changes. gt_labeller wires
this to its topics; a test drives it with any object that has the detector's ``detect``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.camera.geometry import Extrinsic, Intrinsics, RepairReport, lift_keypoints, repair
from radarpose_ros.core.camera.yolo_pose import study13_keypoints
from radarpose_ros.core.pose.skeleton import JOINT_INDEX
from radarpose_ros.core.pose.tracking import PersonTracker, TrackerParams

HIPS = (JOINT_INDEX["left_hip"], JOINT_INDEX["right_hip"])
NO_TRACK = -1  # a person whose hips have no depth: labelled, not tracked


@dataclasses.dataclass(frozen=True)
class LabellerParams:
    max_people: int = 1  # the best-scored people labelled per image
    min_keypoint_confidence: float = 0.3
    depth_window_px: int = 2
    repair_ankles: bool = True
    repair_wrists: bool = True
    reject_implausible: bool = True
    track_max_missed_frames: int = 30  # frames a person may be missing and keep its track_id


@dataclasses.dataclass
class LabelledPerson:
    track_id: int
    joints: np.ndarray  # [13, 3] radar_link, m
    confidence: np.ndarray  # [13]; 0: the joint is missing (no keypoint or no depth)
    score: float  # the detector's
    report: RepairReport


@dataclasses.dataclass
class LabelledImage:
    people: list[LabelledPerson]  # the people kept, best score first
    detected: int  # people the detector found
    rejected: list[str]  # why each implausible one was left out


class CameraLabeller:
    def __init__(self, detector, extrinsic: Extrinsic, params: LabellerParams = LabellerParams()):
        if params.max_people < 1:
            raise ValueError(f"max_people must be at least 1, got {params.max_people}")
        self.detector = detector
        self.extrinsic = extrinsic
        self.params = params
        self.tracker = PersonTracker(TrackerParams(confirm_hits=1, max_missed=params.track_max_missed_frames))

    def label(self, time_s: float, rgb: np.ndarray, depth: np.ndarray, depth_scale: float,
              intrinsics: Intrinsics) -> LabelledImage:
        """The people of one image pair taken at ``time_s`` (the stamp, s: tracks predict over it).

        Args:
            rgb: [H, W, 3] uint8 color image.
            depth: [H, W] depth aligned to it, in units of ``depth_scale`` metres (0: no depth).
        """
        p = self.params
        found = self.detector.detect(rgb)
        people, rejected = [], []
        for detection in found[:p.max_people]:
            joints, confidence = lift_keypoints(study13_keypoints(detection.keypoints), depth, depth_scale,
                                                intrinsics, self.extrinsic, p.min_keypoint_confidence,
                                                p.depth_window_px)
            joints, confidence, report = repair(joints, confidence, ankles=p.repair_ankles,
                                                wrists=p.repair_wrists, reject=p.reject_implausible)
            if report.rejected:
                rejected.append(report.rejected)
                continue
            people.append(LabelledPerson(NO_TRACK, joints, confidence, float(detection.score), report))
        tracked = [k for k, person in enumerate(people) if np.all(person.confidence[list(HIPS)] > 0)]
        pelvis = np.array([people[k].joints[list(HIPS), :2].mean(axis=0) for k in tracked]).reshape(-1, 2)
        for track in self.tracker.update(time_s, pelvis):
            if track.measurement is not None:
                people[tracked[track.measurement]].track_id = track.track_id
        return LabelledImage(people, len(found), rejected)
