"""Bad input does not take a node down, and no stage publishes a non-finite value (issue: faults, round 2).

Over real DDS: range_doppler fed crafted frames no radar could send, pose_inference fed real MARS clouds
with NaN and inf in them, a node whose callback raises; in the core: the pose stage and the cloud builder
with non-finite input; offline: evaluate and import-mars with NaN rows."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import rclpy
from conftest import REPO, node_command
from diagnostic_msgs.msg import DiagnosticArray
from radarpose_msgs.msg import RadarDetections, RadarFrame
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import skeleton_listener, spin_until
from std_msgs.msg import Header, String

from radarpose_ros.core.dsp.pipeline import PipelineParams, PoseStage
from radarpose_ros.core.pose.model import PoseModel
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene
from radarpose_ros.offline.bags import RELIABLE_QOS as RELIABLE_QOS_BAGS
from radarpose_ros.offline.bags import SENSOR_QOS as SENSOR_QOS_BAGS
from radarpose_ros.offline.mars import read_pair
from radarpose_ros.ros.conversions import array_from_skeleton, pointcloud2_from_array, radar_frame_from_array
from radarpose_ros.ros.qos import SENSOR_QOS


def _diagnostics_listener(node):
    latest: dict[str, dict] = {}

    def on_diagnostics(msg):
        for status in msg.status:
            latest[status.name] = {"level": status.level, "message": status.message,
                                   **{kv.key: kv.value for kv in status.values}}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    return latest


def _crafted(msg: RadarFrame, case: str) -> RadarFrame:
    if case == "sample rate 0":
        msg.sample_rate_hz = 0.0
    elif case == "sample rate NaN":
        msg.sample_rate_hz = float("nan")
    elif case == "slope 0":
        msg.slope_hz_per_s = 0.0
    elif case == "slope NaN":
        msg.slope_hz_per_s = float("nan")
    elif case == "TX index 3":
        msg.tx_order = [0, 3, 1]
    elif case == "zero chirp time":
        msg.idle_time_s, msg.ramp_end_time_s = 0.0, 0.0
    elif case == "tiny chirp time":  # positive, but shorter than the samples: infinite velocities
        msg.idle_time_s, msg.ramp_end_time_s = 1e-45, 1e-45
    elif case == "frame period inf":
        msg.frame_period_s = float("inf")
    elif case == "short samples":
        msg.samples = msg.samples[:100]
    return msg


CASES = ("sample rate 0", "sample rate NaN", "slope 0", "slope NaN", "TX index 3", "zero chirp time",
         "tiny chirp time", "frame period inf", "short samples")


def test_range_doppler_counts_frames_no_radar_could_send_and_goes_on(ros_context):
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    words = SimulatedScene(config, SceneSpec(duration_s=0.1, seed=1)).frame(0)[0]  # a person in a room
    node = rclpy.create_node("fault_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    detections = []
    node.create_subscription(RadarDetections, "/radar/detections", detections.append, SENSOR_QOS)
    diagnostics = _diagnostics_listener(node)
    publisher = node.create_publisher(RadarFrame, "/radar/adc", SENSOR_QOS)
    process = subprocess.Popen(node_command("radarpose_ros.nodes.range_doppler"), stderr=subprocess.PIPE, text=True)
    header = Header(frame_id="radar_link")
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/adc") > 0, 30.0)
        number = 0

        def good() -> None:
            nonlocal number
            publisher.publish(radar_frame_from_array(words, config, header, number))
            number += 1

        assert spin_until(executor, lambda: (good(), bool(detections))[1], 20.0)
        for case in CASES:
            publisher.publish(_crafted(radar_frame_from_array(words, config, header, number), case))
            number += 1
            spin_until(executor, lambda: False, 0.05)
        count = len(detections)
        assert spin_until(executor, lambda: (good(), len(detections) > count + 3)[1], 20.0), \
            "range_doppler stopped after the crafted frames"
        status = "range_doppler: range-Doppler + CFAR"
        assert spin_until(executor, lambda: int(diagnostics.get(status, {}).get("rejected_frames", 0))
                          >= len(CASES), 10.0), diagnostics.get(status)
    finally:
        process.send_signal(2)
        _, stderr = process.communicate(timeout=20)
        node.destroy_node()
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert all(np.all(np.isfinite(np.asarray(d.range_m))) and np.all(np.isfinite(np.asarray(d.velocity_m_s)))
               for d in detections)


def test_pose_inference_never_publishes_a_nonfinite_skeleton(node_processes, ros_context, shared_data):
    """Real MARS clouds, some with a NaN intensity, an inf velocity or NaN positions: the skeletons stay
    finite and keep coming; /diagnostics counts the dropped points and turns WARN."""
    _, clouds, _ = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                             shared_data / "mars" / "subject4_kinect_validate.csv")
    node, executor, skeletons, publisher = skeleton_listener(ros_context, "nan_listener")
    diagnostics = _diagnostics_listener(node)
    model = REPO / "config" / "models" / "pose_sim.onnx"  # with height adaptation and smoothing: state to poison
    process = node_processes.start("radarpose_ros.nodes.pose_inference", "-p", f"model:={model}")
    header = Header(frame_id="radar_link")
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/points") > 0, 30.0)
        for k in range(60):
            cloud = clouds[1000 + k].copy()
            if k % 10 == 3:
                cloud["intensity"][0] = np.nan
            elif k % 10 == 6:
                cloud["velocity"][1] = np.inf
            elif k == 20:
                cloud["x"][:] = np.nan
            publisher.publish(pointcloud2_from_array(cloud, header))
            spin_until(executor, lambda: False, 0.02)
        assert spin_until(executor, lambda: len(skeletons) >= 40, 30.0), len(skeletons)
        status = "pose_inference: pose inference"
        assert spin_until(executor, lambda: int(diagnostics.get(status, {}).get("dropped_nonfinite_points", 0)) > 0,
                          10.0), diagnostics.get(status)
        assert diagnostics[status]["level"] == b"\x01"  # WARN
    finally:
        code = node_processes.stop(process)
        node.destroy_node()
    assert code == 0
    for skeleton in skeletons:
        joints, confidence = array_from_skeleton(skeleton)
        assert np.all(np.isfinite(joints)) and np.all(np.isfinite(confidence))


def test_pose_inference_counts_clouds_without_the_frame_ages_its_model_reads(node_processes, ros_context,
                                                                           shared_data):
    """Real MARS clouds have no frame_age field; a model with the recent/age channels gets skeletons from them
    all the same, the node logs why they are worse once (not per cloud), and /diagnostics counts them, WARN."""
    import subprocess

    _, clouds, _ = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                             shared_data / "mars" / "subject4_kinect_validate.csv")
    node, executor, skeletons, publisher = skeleton_listener(ros_context, "age_listener")
    diagnostics = _diagnostics_listener(node)
    model = REPO / "config" / "models" / "pose_motion.onnx"
    process = node_processes.start("radarpose_ros.nodes.pose_inference", "-p", f"model:={model}",
                                   stderr=subprocess.PIPE, text=True)
    header = Header(frame_id="radar_link")
    status = "pose_inference: pose inference"
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/radar/points") > 0, 30.0)
        for k in range(30):
            publisher.publish(pointcloud2_from_array(clouds[1000 + k], header))
            spin_until(executor, lambda: False, 0.02)
        assert spin_until(executor, lambda: len(skeletons) >= 20, 30.0), len(skeletons)
        assert spin_until(executor, lambda: int(diagnostics.get(status, {}).get("clouds_without_frame_age", 0))
                          >= 20, 10.0), diagnostics.get(status)
        assert diagnostics[status]["level"] == b"\x01" and "frame_age" in diagnostics[status]["message"]
    finally:
        code = node_processes.stop(process)
        stderr = process.stderr.read()
        node.destroy_node()
    assert code == 0, stderr
    assert stderr.count("has no 'frame_age' field") == 1, stderr
    assert "Traceback" not in stderr


def test_pose_stage_drops_nonfinite_points_and_withholds_nonfinite_outputs(shared_data):
    _, clouds, _ = read_pair(shared_data / "mars" / "subject4_radar_validate.csv",
                             shared_data / "mars" / "subject4_kinect_validate.csv")
    model = PoseModel(str(REPO / "config" / "models" / "pose_sim.onnx"))
    stage = PoseStage(model, PipelineParams())
    for k in range(30):
        cloud = clouds[500 + k].copy()
        if k == 10:
            cloud["intensity"][:5] = np.nan
        joints, _ = stage.push(k * 33_000_000, cloud)
        assert joints is None or np.all(np.isfinite(joints))
    assert stage.dropped_points == 5 and joints is not None

    class NanOnce:
        """The real model, whose output is NaN for one cloud (a model gone wrong)."""

        def __init__(self, inner):
            self.inner, self.calls = inner, 0
            self.metadata, self.height_adaptation, self.spec = inner.metadata, inner.height_adaptation, inner.spec

        def predict(self, cloud):
            self.calls += 1
            out = self.inner.predict(cloud)
            return out * np.nan if self.calls == 5 else out

    stage = PoseStage(NanOnce(model), PipelineParams())
    outputs = [stage.push(k * 33_000_000, clouds[1000 + k])[0] for k in range(12)]
    assert outputs[4] is None and stage.nonfinite_outputs == 1
    assert all(j is not None and np.all(np.isfinite(j)) for k, j in enumerate(outputs) if k != 4)
    stamps, kept = stage.keep_finite([1, 2, 3], np.stack([outputs[-1], outputs[-1] * np.nan, outputs[-1]]))
    assert stamps == [1, 3] and len(kept) == 2 and stage.nonfinite_outputs == 2


def test_cloud_builder_drops_detections_with_nonfinite_values():
    from radarpose_ros.core.dsp.pipeline import RawChain
    from radarpose_ros.core.radar.adc import raw_to_cube
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)
    scene = SimulatedScene(config, SceneSpec(duration_s=0.4, seed=2))
    chain = RawChain()
    for k in range(scene.frames):
        found = chain.detections(raw_to_cube(scene.frame(k)[0], config), config, k)
    assert len(found) > 3
    found.snapshots[0, 0, 0] = np.nan
    found.range_m[1] = np.inf
    found.velocity_m_s[2] = np.nan
    cloud = chain.clouds.push(found)
    assert chain.clouds.dropped_detections == 3
    for name in cloud.dtype.names:
        assert np.all(np.isfinite(cloud[name]))


def test_a_failing_callback_is_counted_and_the_node_goes_on(ros_context):
    """A node whose callback raises on some messages (through ros.guard, as every project node's): the
    others are still processed, /diagnostics says WARN with failed_callbacks; a failure outside a guarded
    callback ends the process with exit 1 and one line."""
    script = textwrap.dedent("""
        import sys
        from rclpy.node import Node
        from std_msgs.msg import String
        from radarpose_ros.ros import diagnostics
        from radarpose_ros.ros.guard import subscribe
        from radarpose_ros.ros.spin import run_nodes

        class Echo(Node):
            def __init__(self):
                super().__init__("echo")
                self.pub = self.create_publisher(String, "/echo_out", 10)
                subscribe(self, String, "/echo_in", self.on_message, 10)
                self.diag = diagnostics.DiagnosticsPublisher(self, "echo", lambda: (diagnostics.OK, "ok", {}), 0.2)
                if sys.argv[1] == "unguarded":
                    self.create_timer(0.2, self.explode)

            def on_message(self, msg):
                if msg.data == "boom":
                    raise ZeroDivisionError("a bug in the callback")
                self.pub.publish(msg)

            def explode(self):
                raise RuntimeError("an unguarded timer failed")

        raise SystemExit(run_nodes([Echo]))
    """)
    node = rclpy.create_node("echo_tester", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    echoes = []
    node.create_subscription(String, "/echo_out", echoes.append, 10)
    diagnostics = _diagnostics_listener(node)
    publisher = node.create_publisher(String, "/echo_in", 10)
    process = subprocess.Popen([sys.executable, "-c", script, "guarded"], stderr=subprocess.PIPE, text=True,
                               cwd=REPO)
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/echo_in") > 0, 30.0)
        # The graph can list the echo's subscription before DDS has matched it, and a message published then
        # is lost: an echo back shows the way there and back is open.
        assert spin_until(executor, lambda: (publisher.publish(String(data="hello")), bool(echoes))[1], 30.0)
        for data in ("boom", "ok", "boom", "ok"):
            publisher.publish(String(data=data))
        assert spin_until(executor, lambda: sum(echo.data == "ok" for echo in echoes) >= 2, 10.0)
        assert spin_until(executor, lambda: diagnostics.get("echo: echo", {}).get("failed_callbacks") == "2", 10.0), \
            (diagnostics, [echo.data for echo in echoes])
    finally:
        process.send_signal(2)
        # Longer than run_nodes's cleanup limit (ros.spin.CLEANUP_LIMIT_S): a cleanup that hangs ends the
        # process with its threads' stacks in stderr, which the failure then shows.
        _, stderr = process.communicate(timeout=45)
        node.destroy_node()
    assert process.returncode == 0 and "ZeroDivisionError: a bug in the callback" in stderr, stderr
    assert "Traceback" not in stderr
    result = subprocess.run([sys.executable, "-c", script, "unguarded"], capture_output=True, text=True,
                            timeout=60, cwd=REPO)
    assert result.returncode == 1, result.stderr
    assert "[FATAL] the executor stopped: RuntimeError: an unguarded timer failed" in result.stderr


def test_evaluate_leaves_out_nonfinite_rows_and_says_so(tmp_path):
    from radarpose_ros.offline.bags import BagWriter, pointcloud2_message, read_messages, skeleton_message, stamp_ns
    from radarpose_ros.offline.dataset import cloud_from_message

    source = REPO / "bags" / "mars_subject4_validate"
    bag = tmp_path / "with_nan"
    with BagWriter(bag) as writer:
        writer.add_topic("/radar/points", "sensor_msgs/msg/PointCloud2", SENSOR_QOS_BAGS)
        writer.add_topic("/ground_truth/skeleton", "radarpose_msgs/msg/Skeleton", RELIABLE_QOS_BAGS)
        for index, (topic, log_ns, msg) in enumerate(read_messages(source)):
            if index >= 400:
                break
            stamp = stamp_ns(msg.header)
            if topic == "/radar/points":
                cloud = cloud_from_message(msg)
                if index % 7 == 0 and len(cloud):
                    cloud["intensity"][0] = np.nan
                writer.write(topic, log_ns, pointcloud2_message(cloud, stamp, "radar_link"))
            else:
                joints = np.array([[p.x, p.y, p.z] for p in msg.joints])
                if index == 11:
                    joints[3, 1] = np.nan
                writer.write(topic, log_ns, skeleton_message(joints, stamp, "radar_link"))
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "evaluate", str(bag), "--model",
                             str(REPO / "config" / "models" / "pose_mars.onnx"), "--no-progress",
                             "--json", str(tmp_path / "r.json")], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert "left out as not finite" in result.stdout and "nan" not in result.stdout.split("MPJPE")[1][:12].lower()
    import json

    report = json.loads((tmp_path / "r.json").read_text())
    assert report["dropped"]["points"] > 0 and report["dropped"]["nonfinite_truths"] == 1
    assert np.isfinite(report["mpjpe_m"])


def test_import_mars_refuses_nonfinite_rows(tmp_path, shared_data):
    radar = (shared_data / "mars" / "subject4_radar_validate.csv").read_text().splitlines()
    kinect = (shared_data / "mars" / "subject4_kinect_validate.csv").read_text().splitlines()
    fields = radar[5].split(",")
    fields[3] = "nan"
    radar[5] = ",".join(fields)
    (tmp_path / "r.csv").write_text("\n".join(radar) + "\n")
    (tmp_path / "k.csv").write_text("\n".join(kinect) + "\n")
    (tmp_path / "empty.csv").write_text(radar[0] + "\n")
    run = [sys.executable, "-m", "radarpose_ros.cli", "import-mars"]
    for radar_csv, match in (("r.csv", "line 6"), ("empty.csv", "no rows")):
        result = subprocess.run(run + ["--radar", str(tmp_path / radar_csv), "--kinect", str(tmp_path / "k.csv"),
                                       "--out", str(tmp_path / f"out_{radar_csv}")],
                                capture_output=True, text=True, cwd=REPO)
        assert result.returncode == 2 and match in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr

