"""Fuzzing the nodes' inputs over real DDS: messages of the right type with fields at their edges.

range_doppler, mvdr_pointcloud, pose_inference (with people tracking), sim_ground_truth and adc_monitor
(following the people too) run as the demo runs them. A node of the test process publishes, on every
topic they read, valid messages mutated at random: one to three fields set to an edge value (zeros, NaN,
inf, huge and negative numbers, empty or long strings, empty, shortened, lengthened or NaN-filled arrays),
among valid ones, for a bounded time. Every node must live through it, answer valid input afterwards,
never publish a non-finite number, and stop cleanly. gt_labeller is not here: it needs a keypoint model
(its bad images are tested in test_gt_labeller.py).
"""
from __future__ import annotations

import array
import copy
import math
import os
import time

import numpy as np
import pytest
import rclpy
from conftest import REPO, node_command
from geometry_msgs.msg import PoseArray
from radarpose_msgs.msg import RadarDetections, RadarFrame, Skeleton, SkeletonArray
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import log_of, spin_until, start_logged
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene
from radarpose_ros.ros.conversions import (
    ConversionError,
    array_from_pointcloud2,
    detections_to_msg,
    pointcloud2_from_array,
    radar_frame_from_array,
    skeleton_from_array,
)
from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

pytestmark = pytest.mark.graph

FUZZ_SECONDS = 12.0
FLOATS = (0.0, -0.0, math.nan, math.inf, -math.inf, 1e30, -1e30, 1e-45)
INT_RANGES = {"int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "int16": (-2**15, 2**15 - 1),
              "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
              "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1), "byte": (0, 255), "char": (0, 255),
              "octet": (0, 255)}


def _edge(kind: str, value, rng: np.random.Generator):
    """An edge value for a field of ROS type ``kind`` whose valid value is ``value``."""
    base = kind.split("<")[0].split("[")[0]
    if kind.startswith("sequence<") or kind.endswith("]"):
        items = list(value)
        choice = rng.integers(5)
        if choice == 0 or not items:
            return type(value)() if not isinstance(value, array.array) else array.array(value.typecode)
        if choice == 1:
            return value[: int(rng.integers(0, len(items)))]  # shorter: lengths that do not match
        if choice == 2:
            return value + value[: min(len(items), 5000)]  # longer
        if isinstance(value, array.array) and value.typecode in "fd":
            spoiled = array.array(value.typecode, value)
            for k in rng.integers(0, len(spoiled), size=min(3, len(spoiled))):
                spoiled[int(k)] = float(rng.choice(FLOATS))
            return spoiled
        return value
    if base in ("float", "double", "float32", "float64"):
        return float(rng.choice(FLOATS))
    if base in INT_RANGES:
        low, high = INT_RANGES[base]
        return int(rng.choice([0, low, high, 1, high // 2]))
    if base == "boolean":
        return not value
    if base in ("string", "wstring"):
        return str(rng.choice(["", "x" * 10000, "radar_link\u00e9\u2603", "../../etc"]))
    return None  # a nested message: mutated through its own fields


def _mutate(message, rng: np.random.Generator, depth: int = 0):
    """A copy of ``message`` with one to three fields (possibly nested) set to edge values."""
    out = copy.deepcopy(message)
    fields = out.get_fields_and_field_types()
    for name in rng.choice(list(fields), size=min(len(fields), int(rng.integers(1, 4))), replace=False):
        kind = fields[name]
        value = getattr(out, name)
        edge = _edge(kind, value, rng)
        if edge is None and hasattr(value, "get_fields_and_field_types") and depth < 3:
            edge = _mutate(value, rng, depth + 1)
        if edge is None:
            continue
        try:
            setattr(out, name, edge)
        except (AssertionError, TypeError, ValueError, OverflowError):
            pass  # the message type itself refuses it: nothing a node could receive
    return out


def _nonfinite_field(message, path: str = "") -> str | None:
    """The first field of ``message`` (recursively, and a PointCloud2's points) holding a non-finite
    number, or None."""
    if isinstance(message, PointCloud2):
        try:
            points = array_from_pointcloud2(message)
        except ConversionError:
            return path + "(undecodable)"
        return next((path + name for name in points.dtype.names
                     if points.dtype[name].kind == "f" and not np.all(np.isfinite(points[name]))), None)
    for name in message.get_fields_and_field_types():
        value = getattr(message, name)
        if hasattr(value, "get_fields_and_field_types"):
            found = _nonfinite_field(value, f"{path}{name}.")
            if found:
                return found
        elif isinstance(value, (list, tuple)) and value and hasattr(value[0], "get_fields_and_field_types"):
            for k, item in enumerate(value):
                found = _nonfinite_field(item, f"{path}{name}[{k}].")
                if found:
                    return found
        elif isinstance(value, (float, int, array.array, np.ndarray, list, tuple)) and not isinstance(value, bool):
            numbers = np.asarray(value)
            if numbers.dtype.kind == "f" and not np.all(np.isfinite(numbers)):
                return path + name
    return None


def test_no_node_dies_or_publishes_a_nonfinite_value_under_fuzzed_input(ros_context, tmp_path):
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    scene = SimulatedScene(config, SceneSpec(duration_s=1.0, seed=2))
    chain = RawChain(PipelineParams())
    header = Header(frame_id="radar_link")
    frames, detections, clouds = [], [], []
    for k in range(12):
        words, truths = scene.frame(k)
        frames.append(radar_frame_from_array(words, config, header, k))
        cube = raw_to_cube(words, config)
        found = chain.detections(cube, config, k)
        detections.append(detections_to_msg(found, header))
        clouds.append(pointcloud2_from_array(chain.clouds.push(found), header))
    skeleton = skeleton_from_array(truths[0].joints, header, track_id=0)
    valid = {"/radar/adc": (RadarFrame, frames, SENSOR_QOS), "/radar/detections": (RadarDetections, detections,
                                                                                     SENSOR_QOS),
             "/radar/points": (PointCloud2, clouds, SENSOR_QOS), "/radar/skeleton": (Skeleton, [skeleton], RELIABLE_QOS),
             "/ground_truth/skeleton": (Skeleton, [skeleton], RELIABLE_QOS),
             "/radar/skeletons": (SkeletonArray, [SkeletonArray(header=header, skeletons=[skeleton])], RELIABLE_QOS)}

    node = rclpy.create_node("fuzzer", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    publishers = {topic: node.create_publisher(kind, topic, qos) for topic, (kind, _, qos) in valid.items()}
    heard: dict[str, int] = {}
    nonfinite: list[str] = []

    def listen(topic: str):
        def on_message(message) -> None:
            heard[topic] = heard.get(topic, 0) + 1
            field = _nonfinite_field(message)
            if field:
                nonfinite.append(f"{topic}: {field}")
        return on_message

    # Each node's outputs are remapped under /out: what is checked is what the nodes publish, never the
    # fuzzer's own messages on the topics the nodes read.
    outputs = {"/out/detections": (RadarDetections, SENSOR_QOS), "/out/points": (PointCloud2, SENSOR_QOS),
               "/out/skeleton": (Skeleton, RELIABLE_QOS), "/out/skeletons": (SkeletonArray, RELIABLE_QOS),
               "/out/people": (PoseArray, RELIABLE_QOS), "/out/ground_truth": (Skeleton, RELIABLE_QOS)}
    for topic, (kind, qos) in outputs.items():
        node.create_subscription(kind, topic, listen(topic), qos)
    nodes = {"range_doppler": ("-r", "/radar/detections:=/out/detections"),
             "mvdr_pointcloud": ("-r", "/radar/points:=/out/points"),
             "pose_inference": ("-r", "/radar/skeleton:=/out/skeleton", "-r", "/radar/skeletons:=/out/skeletons",
                                "-r", "/radar/people:=/out/people"),
             "sim_ground_truth": ("-p", "scene_seed:=2", "-p", "scene_duration_s:=1.0",
                                  "-r", "/ground_truth/skeleton:=/out/ground_truth"),
             "adc_monitor": ("-p", "people:=true")}
    processes = {name: start_logged(node_command(f"radarpose_ros.nodes.{name}", *args), tmp_path / f"{name}.log")
                 for name, args in nodes.items()}
    rng = np.random.default_rng(int(os.environ.get("RADARPOSE_FUZZ_SEED", "7")))  # another seed: other cases
    sent = 0
    try:
        assert spin_until(executor, lambda: all(node.count_subscribers(t) > 0 for t in ("/radar/adc",
                          "/radar/detections", "/radar/points", "/radar/skeletons"))
                          and node.count_publishers("/out/skeletons") > 0, 60.0)
        spin_until(executor, lambda: False, 1.0)  # pose_inference sees that /out/skeletons is listened to
        deadline = time.monotonic() + FUZZ_SECONDS
        while time.monotonic() < deadline:
            topic = str(rng.choice(list(valid)))
            _, messages, _ = valid[topic]
            message = messages[int(rng.integers(len(messages)))]
            try:
                publishers[topic].publish(_mutate(message, rng) if rng.random() < 0.8 else message)
                sent += 1
            except (SystemError, OverflowError, TypeError, ValueError):
                pass  # not serialisable (a value out of its field's range): nothing a node could receive
            executor.spin_once(timeout_sec=0.01)
            assert all(p.poll() is None for p in processes.values()), \
                {n: p.returncode for n, p in processes.items() if p.poll() is not None}
        # Afterwards every stage still answers valid input.
        heard.clear()

        def answered() -> bool:
            publishers["/radar/adc"].publish(frames[int(rng.integers(len(frames)))])
            publishers["/radar/detections"].publish(detections[int(rng.integers(len(detections)))])
            publishers["/radar/points"].publish(clouds[-1])
            executor.spin_once(timeout_sec=0.05)
            return all(heard.get(t, 0) > 0 for t in ("/out/detections", "/out/points", "/out/skeleton",
                                                     "/out/ground_truth"))

        assert spin_until(executor, answered, 30.0), heard
        alive = {n: p.poll() for n, p in processes.items()}
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.send_signal(2)
        for process in processes.values():
            process.wait(timeout=30)
        logs = {name: log_of(process) for name, process in processes.items()}
        node.destroy_node()
    assert all(code is None for code in alive.values()), alive
    assert sent > 500, sent
    for name, process in processes.items():
        # Messages as text, not tuples: pytest shortens a tuple's repr, and with it the log that says what hung.
        assert process.returncode == 0, f"{name} exited {process.returncode}; its log:\n{logs[name][-3000:]}"
        assert "Traceback" not in logs[name], f"{name}:\n{logs[name][logs[name].find('Traceback') - 200:][:3000]}"
    assert not nonfinite, sorted(set(nonfinite))
