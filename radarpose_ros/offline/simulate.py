"""``radarpose simulate``: a simulated session -> a rosbag2 (MCAP) with raw frames and ground truth. No ROS import.

Topics: ``/radar/adc`` (radarpose_msgs/RadarFrame, exactly what dca1000_ingest
publishes) and ``/ground_truth/skeleton`` (radarpose_msgs/Skeleton, one per
person and frame, ``track_id`` = the person's index, ``pose_label`` = the pose
held or "transition"), all in ``radar_link`` and stamped with the frame's time.
"""
from __future__ import annotations

import sys
from pathlib import Path

from radarpose_ros.core.radar.config import RadarConfig
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene
from radarpose_ros.offline.bags import RELIABLE_QOS, BagWriter, skeleton_message
from radarpose_ros.offline.raw_import import ADC_TOPIC, FRAME_TYPE, radar_frame_message
from radarpose_ros.topics import Topic

TRUTH_TOPIC = Topic.TRUTH
DEFAULT_START_NS = 1_700_000_000 * 10**9


def simulate_bag(out: str | Path, config: RadarConfig, spec: SceneSpec, storage: str = "mcap",
                 start_ns: int = DEFAULT_START_NS, frame_id: str = "radar_link", progress: bool = False) -> int:
    """Write ``spec.duration_s`` of a simulated session to a bag; returns the number of frames."""
    scene = SimulatedScene(config, spec)
    period_ns = int(round(config.frame_period_s * 1e9))
    frames = scene.frames
    with BagWriter(out, storage=storage) as writer:
        writer.add_topic(ADC_TOPIC, FRAME_TYPE)
        writer.add_topic(TRUTH_TOPIC, "radarpose_msgs/msg/Skeleton", RELIABLE_QOS)
        for index in range(frames):
            stamp_ns = start_ns + index * period_ns
            words, truths = scene.frame(index)
            writer.write(ADC_TOPIC, stamp_ns, radar_frame_message(words, config, stamp_ns, index, frame_id))
            for truth in truths:
                writer.write(TRUTH_TOPIC, stamp_ns, skeleton_message(truth.joints, stamp_ns, frame_id,
                                                                     track_id=truth.track_id,
                                                                     pose_label=truth.pose_label))
            if progress and (index + 1) % 30 == 0:
                sys.stderr.write(f"\rsimulated {index + 1}/{frames} frames")
                sys.stderr.flush()
    if progress and frames >= 30:
        sys.stderr.write("\n")
    return frames
