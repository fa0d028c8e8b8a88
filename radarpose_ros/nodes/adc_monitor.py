"""adc_monitor: checks what flows on /radar/adc (and /radar/points, /radar/skeleton) and reports what it sees.

Decodes every frame into its complex cube, finds the strongest range bin of
the channel-summed range profile beyond the board's TX-RX coupling (0.3 m),
and logs once per period: frames/s, lost bytes, incomplete frames and the
strongest range; and, when point clouds
arrive, their rate, size and centroid; when skeletons arrive, their rate; and
when ground truth arrives on /ground_truth/skeleton too (a camera labeller, or
sim_ground_truth for a simulated session), the MPJPE of the estimated skeletons
against the true skeleton with the same stamp, over the last period and since
the start; and the latency of each skeleton: from the arrival of its frame's
last UDP packet at dca1000_ingest (RadarFrame.last_packet_stamp; from the
frame's stamp when this node missed the frame) to its arrival here, p50 and p99
over the period. With ``people`` on, it also listens to /radar/skeletons (one
tracked skeleton per person) and reports the people seen and, against the
truth, the share of true people found, of arrays with a false person, and the
identity switches (core.pose.metrics.PeopleScore, as `radarpose evaluate` scores
several people). With ``snapshot_png`` set it also draws the latest
cloud with the estimated and the true skeleton to that PNG, every
``snapshot_period_s`` and at exit.
"""
from __future__ import annotations

import collections
import threading
import time

import numpy as np
from radarpose_msgs.msg import RadarFrame, Skeleton, SkeletonArray
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from radarpose_ros.core.dsp.range_doppler import strongest_range_m
from radarpose_ros.core.pose.metrics import PeopleScore, joint_errors
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.timesync import stamp_ns, time_ns
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import (
    ConversionError,
    array_from_pointcloud2,
    array_from_radar_frame,
    array_from_skeleton,
    radar_config_from_frame,
)
from radarpose_ros.ros.guard import every, subscribe
from radarpose_ros.ros.params import ParameterSet
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from radarpose_ros.ros.spin import run_nodes
from radarpose_ros.topics import Topic


class AdcMonitorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("adc_monitor", **kwargs)
        params = ParameterSet(self)
        period = params.declare("report_period_s", 1.0, "seconds between report lines", range=(0.1, 60.0))
        self._snapshot_png = params.declare("snapshot_png", "", "write the latest cloud with the estimated and true "
                                            "skeletons to this PNG ('' = never)")
        snapshot_period = params.declare("snapshot_period_s", 5.0, "seconds between snapshots", range=(0.5, 3600.0))
        people = params.declare("people", False, "also follow /radar/skeletons (one skeleton per tracked person) "
                                "and score the people against the truth")
        self._subscription = subscribe(self, RadarFrame, Topic.ADC, self._on_frame, SENSOR_QOS)
        subscribe(self, PointCloud2, Topic.POINTS, self._on_cloud, SENSOR_QOS)
        subscribe(self, Skeleton, Topic.SKELETON, self._on_skeleton, RELIABLE_QOS)
        subscribe(self, Skeleton, Topic.TRUTH, self._on_truth, RELIABLE_QOS)
        self._truths: collections.OrderedDict[int, list[tuple[int, np.ndarray]]] = collections.OrderedDict()
        self.people_score = PeopleScore()
        self.last_people: list[int] = []  # track_ids of the latest /radar/skeletons
        if people:
            subscribe(self, SkeletonArray, Topic.SKELETONS, self._on_people, RELIABLE_QOS)
        self._window_errors: list[float] = []
        self.scored = 0
        self._error_sum = 0.0
        self.skeletons = 0
        self._window_skeletons = 0
        self.clouds = 0
        self._window_clouds = 0
        self._cloud_rate = 0.0
        self.last_cloud_size = 0
        self.last_centroid = (float("nan"),) * 3
        self.frames = 0
        self.bad_frames = 0
        self.lost_bytes = 0
        self.incomplete = 0
        self.last_range_m = float("nan")
        self._window_frames = 0
        self._window_start = time.monotonic()
        self._rate = 0.0
        self._timer = every(self, period, self._report)
        self._latencies_ms: list[float] = []
        self._last_packet_ns: collections.OrderedDict[int, int] = collections.OrderedDict()  # frame stamp -> ns
        self._last_points = np.zeros((0, 3))
        self._last_estimate: tuple[np.ndarray, np.ndarray | None] | None = None
        self._snapshot_thread: threading.Thread | None = None
        if self._snapshot_png:
            every(self, snapshot_period, self.write_snapshot)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "adc stream", self._status)

    def _on_frame(self, msg: RadarFrame) -> None:
        self._last_packet_ns[stamp_ns(msg.header)] = time_ns(msg.last_packet_stamp)
        while len(self._last_packet_ns) > 120:
            self._last_packet_ns.popitem(last=False)
        try:
            config = radar_config_from_frame(msg)
            cube = raw_to_cube(array_from_radar_frame(msg), config)
        except (ConversionError, ValueError) as error:
            self.bad_frames += 1
            self.get_logger().warning(f"frame {msg.frame_number} rejected: {error}", throttle_duration_sec=5.0)
            return
        self.last_range_m = strongest_range_m(cube, config)
        self.frames += 1
        self._window_frames += 1
        self.lost_bytes += msg.lost_bytes
        self.incomplete += not msg.complete

    def _on_cloud(self, msg: PointCloud2) -> None:
        try:
            points = array_from_pointcloud2(msg, fields=("x", "y", "z"))
        except ConversionError:
            return
        self.clouds += 1
        self._window_clouds += 1
        self.last_cloud_size = len(points)
        self._last_points = np.stack([points["x"], points["y"], points["z"]], axis=1)
        if len(points):
            self.last_centroid = tuple(float(np.mean(points[axis])) for axis in ("x", "y", "z"))

    def _on_truth(self, msg: Skeleton) -> None:
        try:
            joints, confidence = array_from_skeleton(msg)
        except ConversionError:
            return
        if np.all(confidence > 0):
            self._truths.setdefault(stamp_ns(msg.header), []).append((int(msg.track_id), joints))
            while len(self._truths) > 120:  # four seconds of frames
                self._truths.popitem(last=False)

    def _on_skeleton(self, msg: Skeleton) -> None:
        self.skeletons += 1
        self._window_skeletons += 1
        stamp = stamp_ns(msg.header)
        self._latencies_ms.append((time.time_ns() - self._last_packet_ns.pop(stamp, stamp)) / 1e6)
        try:
            joints, _ = array_from_skeleton(msg)
        except ConversionError:
            return
        truths = self._truths.get(stamp_ns(msg.header))
        self._last_estimate = (joints, None)
        if truths:
            # Several people: score against the nearest one.
            errors = [float(joint_errors(joints[None], truth[None]).mean()) for _, truth in truths]
            error = min(errors)
            self._last_estimate = (joints, truths[int(np.argmin(errors))][1])
            self._window_errors.append(error)
            self.scored += 1
            self._error_sum += error

    def _on_people(self, msg: SkeletonArray) -> None:
        estimates = []
        for skeleton in msg.skeletons:
            try:
                estimates.append((int(skeleton.track_id), array_from_skeleton(skeleton)[0]))
            except ConversionError:
                continue
        self.last_people = [track for track, _ in estimates]
        truths = self._truths.get(stamp_ns(msg.header))
        if truths:
            self.people_score.add(truths, estimates)

    def _report(self) -> None:
        now = time.monotonic()
        elapsed = max(now - self._window_start, 1e-9)
        self._rate = self._window_frames / elapsed
        self._cloud_rate = self._window_clouds / elapsed
        skeleton_rate = self._window_skeletons / elapsed
        self._window_frames, self._window_clouds, self._window_skeletons, self._window_start = 0, 0, 0, now
        line = (f"{self._rate:5.1f} frames/s, {self.frames} frames, {self.lost_bytes} lost bytes, "
                f"{self.incomplete} incomplete, strongest range {self.last_range_m:.2f} m")
        if self.clouds:
            x, y, z = self.last_centroid
            line += (f"; {self._cloud_rate:5.1f} clouds/s, {self.last_cloud_size} points, "
                     f"centroid ({x:.2f}, {y:.2f}, {z:.2f}) m")
        if self.skeletons:
            line += f"; {skeleton_rate:5.1f} skeletons/s"
        if self._latencies_ms:
            p50, p99 = np.percentile(self._latencies_ms, [50, 99])
            line += f", latency p50 {p50:.1f} ms p99 {p99:.1f} ms"
            self._latencies_ms = []
        if self.people_score.frames:
            score = self.people_score.summary(1.0)
            line += (f"; {len(self.last_people)} people (ids {', '.join(map(str, self.last_people)) or '-'}), found "
                     f"{100 * score['found_rate']:.0f} %, false people in {100 * score['false_people_rate']:.0f} % "
                     f"of frames, {score['id_switches']} id switches")
        if self._window_errors:
            line += (f"; MPJPE {100 * np.mean(self._window_errors):.1f} cm (last {len(self._window_errors)}), "
                     f"{100 * self._error_sum / self.scored:.1f} cm over {self.scored}")
        self._window_errors = []
        self.get_logger().info(line)

    def write_snapshot(self) -> None:
        """Draw the latest cloud and skeletons on a thread of its own (matplotlib takes ~0.1 s: not on the
        executor thread); a snapshot still being drawn is not started again."""
        if not self._snapshot_png or self._last_estimate is None:
            return
        if self._snapshot_thread is not None and self._snapshot_thread.is_alive():
            return
        estimate, truth = self._last_estimate
        title = f"adc_monitor: {len(self._last_points)} points, skeleton {self.skeletons}"
        if truth is not None:
            title += f", MPJPE {100 * float(joint_errors(estimate[None], truth[None]).mean()):.1f} cm"
        self._snapshot_thread = threading.Thread(target=self._draw, args=(self._last_points, estimate, truth, title),
                                                 name="snapshot", daemon=True)
        self._snapshot_thread.start()

    def _draw(self, points: np.ndarray, estimate: np.ndarray, truth: np.ndarray | None, title: str) -> None:
        from radarpose_ros.offline.plots import plot_skeletons

        try:
            plot_skeletons(points, estimate, truth, title, self._snapshot_png)
        except (ImportError, OSError, ValueError) as error:
            self.get_logger().warning(f"snapshot {self._snapshot_png} not written: {error}", throttle_duration_sec=30)

    def close(self) -> None:
        """At exit: wait for a snapshot being drawn, then draw the last one."""
        if self._snapshot_thread is not None:
            self._snapshot_thread.join(10.0)
        self.write_snapshot()
        if self._snapshot_thread is not None:
            self._snapshot_thread.join(10.0)

    def _status(self):
        level = diagnostics.OK if self.frames and not self.bad_frames else diagnostics.WARN
        message = "receiving" if self.frames else "no frames yet"
        return level, message, {"frames_per_s": self._rate, "frames": self.frames, "bad_frames": self.bad_frames,
                                "lost_bytes": self.lost_bytes, "incomplete_frames": self.incomplete,
                                "strongest_range_m": self.last_range_m, "clouds": self.clouds,
                                "clouds_per_s": self._cloud_rate, "cloud_points": self.last_cloud_size,
                                "skeletons": self.skeletons, "scored_skeletons": self.scored,
                                "mpjpe_m": self._error_sum / self.scored if self.scored else float("nan"),
                                **self._people_status()}

    def _people_status(self) -> dict:
        if not self.people_score.frames:
            return {}
        score = self.people_score.summary(1.0)
        return {"people": len(self.last_people), "people_found_rate": score["found_rate"],
                "false_people_rate": score["false_people_rate"], "id_switches": score["id_switches"],
                "people_mpjpe_m": score["mpjpe_m"]}


def main(args=None) -> int:
    return run_nodes([AdcMonitorNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
