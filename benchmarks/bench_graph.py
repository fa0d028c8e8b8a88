"""Benchmark: the demo graph end to end, every node its own process over DDS, for --duration seconds.

    .venv/bin/python benchmarks/bench_graph.py --duration 60 [--json out.json]
    .venv/bin/python benchmarks/bench_graph.py --duration 600      # the 10-minute endurance run

A fake DCA1000 streams a simulated person at 30 frames/s over UDP on loopback
(a 10 s session, simulated before streaming starts, then looped);
dca1000_ingest, range_doppler, mvdr_pointcloud, pose_inference and
sim_ground_truth run as in `radarpose demo` (adc_monitor is left out). This process listens on /radar/adc,
/radar/skeleton and /ground_truth/skeleton and samples /proc for every node
once a second. It reports:

- frames received on /radar/adc, frame numbers missing, incomplete frames (at
  this listener, best effort), and what dca1000_ingest itself counted (its
  /diagnostics: published, complete, incomplete, missing frames, kernel drops);
- latency of every skeleton: from the arrival of its frame's last UDP packet at
  dca1000_ingest (RadarFrame.last_packet_stamp; the fake card spreads a frame's
  packets over the active frame time, as the real one) to the skeleton's arrival
  here, p50/p99 overall and in the first and the last minute (or first and last
  third of a shorter run); also from the frame's first packet (header.stamp);
- MPJPE of the skeletons against the simulator's truth;
- per node: mean CPU (% of one core) and resident memory after a 10 s warm-up
  and at the end (growth).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import threading
import time
from pathlib import Path

from radarpose_ros.topics import Topic

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(120, 200)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from radarpose_msgs.msg import RadarDetections, RadarFrame, Skeleton  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from radarpose_ros.core.timesync import stamp_ns, time_ns  # noqa: E402
from radarpose_ros.graph.demo import affinity_map, demo_specs  # noqa: E402
from radarpose_ros.graph.launcher import Launcher, NodeFailure, parse_cpus  # noqa: E402
from radarpose_ros.ros.conversions import array_from_skeleton  # noqa: E402
from radarpose_ros.ros.dds import use_graph_dds_profile  # noqa: E402
from radarpose_ros.ros.qos import RECORDER_QOS, RELIABLE_QOS  # noqa: E402

use_graph_dds_profile()  # as the nodes do: this script's listener is one of their peers

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
WARM_UP_S = 10.0


class Listener:
    def __init__(self, context, stages: bool = False):
        self.node = rclpy.create_node("bench_graph_listener", context=context)
        # --stages: when each stage's output arrived here, per frame stamp (ns), to split the latency
        self.arrivals: dict[str, dict[int, int]] = {"adc": {}, "detections": {}, "points": {}}
        self.stage_latencies: dict[str, list[float]] = {"adc": [], "detections": [], "points": [], "skeleton": []}
        self.frames: list[tuple[int, bool]] = []
        # (time since start, latency from the frame's first packet, from its last packet, from its last packet
        # to the skeleton's publication (the DDS source timestamp of the sample); ms)
        self.latencies: list[tuple[float, float, float, float]] = []
        self.last_packet: dict[int, int] = {}  # frame stamp -> last_packet_stamp, ns
        self.frame_stamps: list[int] = []
        self.skeleton_stamps: list[int] = []
        self.truths: dict[int, np.ndarray] = {}
        self.errors: list[float] = []
        self.started = time.monotonic()
        self.node.create_subscription(RadarFrame, Topic.ADC, self._on_frame, RECORDER_QOS)
        self.node.create_subscription(Skeleton, Topic.SKELETON, self._on_skeleton, RELIABLE_QOS)
        self.node.create_subscription(Skeleton, Topic.TRUTH, self._on_truth, RELIABLE_QOS)
        self.node.create_subscription(DiagnosticArray, Topic.DIAGNOSTICS, self._on_diagnostics, 10)
        if stages:
            self.node.create_subscription(RadarDetections, Topic.DETECTIONS,
                                          lambda m: self._arrived("detections", m), RECORDER_QOS)
            self.node.create_subscription(PointCloud2, Topic.POINTS, lambda m: self._arrived("points", m),
                                          RECORDER_QOS)
        self.pending: dict[int, np.ndarray] = {}
        self.ingest: dict[str, str] = {}
        self.processing_ms: dict[str, float] = {}  # each node's own mean callback time, from its /diagnostics

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith("dca1000_ingest"):
                self.ingest = values
            for key in ("mean_processing_ms", "mean_inference_ms"):
                if key in values:
                    self.processing_ms[status.name.split(":")[0]] = float(values[key])

    def _arrived(self, stage: str, msg) -> None:
        arrivals = self.arrivals[stage]
        arrivals[stamp_ns(msg.header)] = time.time_ns()
        if len(arrivals) > 300:
            arrivals.pop(next(iter(arrivals)))

    def _on_frame(self, msg: RadarFrame) -> None:
        self._arrived("adc", msg)
        self.frames.append((msg.frame_number, msg.complete))
        self.frame_stamps.append(stamp_ns(msg.header))
        self.last_packet[stamp_ns(msg.header)] = time_ns(msg.last_packet_stamp)
        if len(self.last_packet) > 300:
            self.last_packet.pop(next(iter(self.last_packet)))

    def _on_truth(self, msg: Skeleton) -> None:
        joints, _ = array_from_skeleton(msg)
        key = stamp_ns(msg.header)
        if key in self.pending:
            self.errors.append(float(np.linalg.norm(self.pending.pop(key) - joints, axis=1).mean()))
        else:
            self.truths[key] = joints
        if len(self.truths) > 300:
            self.truths.pop(next(iter(self.truths)))

    def _on_skeleton(self, msg: Skeleton, info: dict) -> None:  # rclpy passes MessageInfo to two-argument callbacks
        now = time.time_ns()
        published = info.get("source_timestamp", 0) or float("nan")  # ns, the publisher's clock (this machine's)
        key = stamp_ns(msg.header)
        self.skeleton_stamps.append(key)
        last = self.last_packet.pop(key, None)  # None when this listener missed the frame (best effort)
        if last is not None:
            for stage, arrivals in self.arrivals.items():
                if key in arrivals:
                    self.stage_latencies[stage].append((arrivals.pop(key) - last) / 1e6)
            self.stage_latencies["skeleton"].append((now - last) / 1e6)
        self.latencies.append((time.monotonic() - self.started, (now - key) / 1e6,
                               (now - last) / 1e6 if last is not None else float("nan"),
                               (published - last) / 1e6 if last is not None else float("nan")))
        joints, _ = array_from_skeleton(msg)
        truth = self.truths.pop(key, None)
        if truth is not None:
            self.errors.append(float(np.linalg.norm(joints - truth, axis=1).mean()))
        else:
            self.pending[key] = joints
            if len(self.pending) > 300:
                self.pending.pop(next(iter(self.pending)))


def proc_sample(pid: int) -> tuple[float, float] | None:
    """(CPU seconds used so far, resident MB) of a process."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        cpu_s = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
        rss_kb = next(int(line.split()[1]) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                      if line.startswith("VmRSS:"))
        return cpu_s, rss_kb / 1024
    except (OSError, StopIteration, IndexError, ValueError):
        return None


def percentiles(values) -> dict:
    if len(values) == 0:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "count": 0}
    p50, p99 = np.percentile(values, [50, 99])
    return {"p50_ms": float(p50), "p99_ms": float(p99), "count": int(len(values))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of streaming")
    parser.add_argument("--json", help="also write the results here")
    parser.add_argument("--subjects", type=int, default=1,
                        help="simulated people (1-3; with more than one, pose_inference tracks each and "
                             "/radar/skeleton carries the person with the most points, as `radarpose demo "
                             "--subjects N`; no MPJPE then: bench_people.py scores several people)")
    parser.add_argument("--stages", action="store_true",
                        help="also subscribe to /radar/detections and /radar/points and report when each stage's "
                             "output arrives (two more subscribers: they add some load)")
    parser.add_argument("--pipeline-cpus", help="run the four pipeline nodes on these CPUs (as radarpose demo)")
    parser.add_argument("--other-cpus", help="run the other processes, this listener among them, on these CPUs")
    args = parser.parse_args()
    pipeline_cpus, other_cpus = parse_cpus(args.pipeline_cpus), parse_cpus(args.other_cpus)
    if other_cpus:
        os.sched_setaffinity(0, other_cpus)  # before rclpy starts its threads: they inherit it

    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C works when started in the background too
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    listener = Listener(context, args.stages)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener.node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()

    # Only the pipeline runs: the fake card simulates its 10 s loop before it streams, and adc_monitor is left
    # out (this process does the accounting).
    specs = demo_specs(scene_duration_s=10.0, monitor=False, prerender=True, subjects=args.subjects)
    launcher = Launcher(specs, log=lambda _: None, affinity=affinity_map(specs, pipeline_cpus, other_cpus))
    # --duration counts streaming: add the start-up (the card simulating its loop before it answers).
    startup_s = sum(spec.delay_s for spec in specs)
    samples: dict[str, list[tuple[float, float, float]]] = {}
    last_sample = [0.0]

    def tick() -> None:
        now = time.monotonic()
        if now - last_sample[0] < 1.0:
            return
        last_sample[0] = now
        for name, process in launcher.processes.items():
            sample = proc_sample(process.pid)
            if sample is not None:
                samples.setdefault(name, []).append((now, *sample))

    started = time.monotonic()
    try:
        launcher.run(args.duration + startup_s, tick=tick)
    except NodeFailure as failure:
        print(f"bench_graph: {failure}", file=sys.stderr)
        return 1
    finally:
        elapsed = time.monotonic() - started
        stop.set()
        spinner.join(2.0)
        executor.shutdown()
        listener.node.destroy_node()
        rclpy.try_shutdown(context=context)

    numbers = np.array([n for n, _ in listener.frames], dtype=np.int64)
    missing = int(numbers.max() - numbers.min() + 1 - np.unique(numbers).size) if numbers.size else 0
    first_skeleton = min(listener.skeleton_stamps) if listener.skeleton_stamps else None
    frames_since = sum(stamp >= first_skeleton for stamp in listener.frame_stamps) if first_skeleton else 0
    skeletons_since = len(set(listener.skeleton_stamps))
    latency_rows = np.array(listener.latencies).reshape(-1, 4)
    rows_known = latency_rows[np.isfinite(latency_rows[:, 2])]
    published = latency_rows[np.isfinite(latency_rows[:, 3]), 3]
    times, latency = rows_known[:, 0], rows_known[:, 2]
    span = min(60.0, (times.max() - times.min()) / 3) if times.size else 0.0
    first = latency[times <= times.min() + span] if times.size else latency
    last = latency[times >= times.max() - span] if times.size else latency
    nodes = {}
    for name, rows in samples.items():
        rows = np.array(rows)
        steady = rows[rows[:, 0] >= rows[0, 0] + WARM_UP_S] if len(rows) > WARM_UP_S + 2 else rows
        cpu = (steady[-1, 1] - steady[0, 1]) / max(steady[-1, 0] - steady[0, 0], 1e-9) * 100
        nodes[name] = {"cpu_percent": float(cpu), "rss_mb_after_warm_up": float(steady[0, 2]),
                       "rss_mb_end": float(steady[-1, 2]), "rss_growth_mb": float(steady[-1, 2] - steady[0, 2])}
    result = {
        "duration_s": elapsed, "pipeline_cpus": args.pipeline_cpus, "other_cpus": args.other_cpus,
        "frames": int(numbers.size), "frames_missing": missing,
        "frames_incomplete": int(sum(not c for _, c in listener.frames)),
        "incomplete_frame_numbers": [int(n) for n, c in listener.frames if not c][:50],
        "frames_per_s": numbers.size / max(elapsed, 1e-9), "skeletons": int(len(latency_rows)),
        "latency": percentiles(latency), "latency_first": percentiles(first), "latency_last": percentiles(last),
        "latency_from_first_packet": percentiles(latency_rows[:, 1]),
        # From the last packet to the skeleton's publication by pose_inference (no last hop to this listener).
        "latency_to_publication": percentiles(published),
        # From the first skeleton on (the graph is connected): frames seen here and their skeletons.
        "frames_since_first_skeleton": frames_since, "skeletons_since_first_skeleton": skeletons_since,
        "mpjpe_m": float(np.mean(listener.errors)) if listener.errors and args.subjects == 1 else float("nan"),
        "scored_skeletons": len(listener.errors), "nodes": nodes,
        "mean_processing_ms": listener.processing_ms,
        "stage_arrival_from_last_packet": {stage: percentiles(values) for stage, values in
                                           listener.stage_latencies.items() if values} if args.stages else {},
        # What dca1000_ingest itself counted (its last /diagnostics): loss before DDS, not at this listener.
        "ingest": {k: listener.ingest.get(k) for k in ("published_frames", "complete_frames", "incomplete_frames",
                                                       "missing_frames", "lost_bytes", "kernel_drops")},
    }
    print(f"this listener: {result['frames']} frames ({result['frames_per_s']:.1f}/s), {missing} missing, "
          f"{result['frames_incomplete']} incomplete; {result['skeletons']} skeletons; "
          f"MPJPE {100 * result['mpjpe_m']:.1f} cm over {result['scored_skeletons']}; from the first skeleton on: "
          f"{skeletons_since} skeletons for {frames_since} frames")
    print("dca1000_ingest counted: " + ", ".join(f"{k} {v}" for k, v in result["ingest"].items()))
    for key in ("latency", "latency_first", "latency_last", "latency_from_first_packet", "latency_to_publication"):
        r = result[key]
        print(f"{key:<25} p50 {r['p50_ms']:6.1f} ms  p99 {r['p99_ms']:6.1f} ms  ({r['count']} skeletons)")
    print("mean callback time per frame (the nodes' /diagnostics): " +
          ", ".join(f"{name} {ms:.2f} ms" for name, ms in listener.processing_ms.items()))
    for stage, r in result["stage_arrival_from_last_packet"].items():
        print(f"{'/radar/' + stage + ' arrives':<25} p50 {r['p50_ms']:6.1f} ms  p99 {r['p99_ms']:6.1f} ms after the last packet")
    print(f"{'process':<18} {'CPU %':>6} {'RSS MB':>8} {'growth MB':>10}")
    for name, n in nodes.items():
        print(f"{name:<18} {n['cpu_percent']:6.1f} {n['rss_mb_end']:8.1f} {n['rss_growth_mb']:10.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
