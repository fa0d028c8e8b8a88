"""A ROS user's path with the real ROS 2 tools (ros2 launch, topic, node, param, built by `make setup` from
../shared/vendor/ros2-jazzy): the demo through `ros2 launch`, every topic the README lists through
`ros2 topic echo --once`, the parameters a user looks at through `ros2 param get`, and a node that dies
ending the launch."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from conftest import REPO
from ros_helpers import log_of, start_logged

VENV = Path(sys.prefix)  # the venv running the tests (make setup's .venv)
ROS2 = VENV / "bin" / "ros2"

pytestmark = pytest.mark.skipif(not ROS2.exists(), reason="the ROS 2 command-line tools are not installed "
                                                            "(make setup installs them from ../shared/vendor)")

# Every topic of the README's table that the demo graph publishes, with its type.
TOPICS = {
    "/radar/adc": "radarpose_msgs/msg/RadarFrame",
    "/radar/detections": "radarpose_msgs/msg/RadarDetections",
    "/radar/range_doppler": "sensor_msgs/msg/Image",
    "/radar/points": "sensor_msgs/msg/PointCloud2",
    "/radar/skeleton": "radarpose_msgs/msg/Skeleton",
    "/radar/skeleton/markers": "visualization_msgs/msg/MarkerArray",
    "/ground_truth/skeleton": "radarpose_msgs/msg/Skeleton",
    "/ground_truth/skeleton/markers": "visualization_msgs/msg/MarkerArray",
    # Built while listened to (ros2 topic echo listens): the tracked people.
    "/radar/skeletons": "radarpose_msgs/msg/SkeletonArray",
    "/radar/people": "geometry_msgs/msg/PoseArray",
    "/radar/skeletons/markers": "visualization_msgs/msg/MarkerArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
NODES = {"/dca1000_ingest", "/range_doppler", "/mvdr_pointcloud", "/pose_inference", "/sim_ground_truth",
         "/adc_monitor"}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return env


def _ros2(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROS2), *args], capture_output=True, text=True, timeout=timeout, env=_env())


def _launch(name: str, *arguments: str) -> subprocess.Popen:
    if name == "demo.launch.py":  # free ports for its fake card: the suite runs beside a live graph
        from radarpose_ros.graph.demo import free_udp_port

        arguments += (f"data_port:={free_udp_port('127.0.0.1')}", f"config_port:={free_udp_port('127.0.0.2')}")
    return start_logged([str(ROS2), "launch", "radarpose_ros", name, *arguments], _log_file(name), env=_env(),
                        start_new_session=True)


def _log_file(name: str) -> Path:
    """A fresh file for a process's output (start_logged: never an unread pipe)."""
    handle, path = tempfile.mkstemp(prefix=f"{name}_", suffix=".log")
    os.close(handle)
    return Path(path)


def _wait_for_skeletons(timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            result = _ros2("topic", "echo", "--once", "--no-arr", "/radar/skeleton", TOPICS["/radar/skeleton"],
                           timeout=20)
            if result.returncode == 0 and "track_id" in result.stdout:
                return
        except subprocess.TimeoutExpired:
            pass
    raise AssertionError("no skeleton from the launched demo graph")


@pytest.fixture(autouse=True, scope="module")
def _no_daemon_left():
    """`ros2` starts a daemon that outlives the command: stop it after these tests."""
    yield
    subprocess.run([str(ROS2), "daemon", "stop"], capture_output=True, env=_env(), timeout=30)
    # `daemon stop` does not always find it, and it outlives SIGTERM: end ours (this run's domain) by name.
    subprocess.run(["pkill", "-9", "-f", f"ros2-daemon --ros-domain-id {os.environ['ROS_DOMAIN_ID']} "],
                   capture_output=True, timeout=30)


def _stop(process: subprocess.Popen) -> str:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    output = log_of(process)
    Path(process.log_path).unlink(missing_ok=True)
    return output


def test_the_demo_through_ros2_launch_topic_node_and_param():
    # providers as a launch argument: CUDA is not on this machine, so pose_inference says so and runs on the CPU.
    process = _launch("demo.launch.py", "providers:=[cuda, cpu]")
    try:
        _wait_for_skeletons()
        # Discovery of every node by a new process takes its time on a busy machine: ask until all are there.
        deadline, nodes = time.monotonic() + 30, set()
        while time.monotonic() < deadline and not NODES <= nodes:
            nodes = set(_ros2("node", "list", "--no-daemon", "--spin-time", "2").stdout.split())
        assert NODES <= nodes, nodes
        listed = dict(line.split(" [", 1) for line in _ros2("topic", "list", "-t").stdout.splitlines()
                      if " [" in line)
        for topic, type_name in TOPICS.items():
            assert listed.get(topic) == type_name + "]", (topic, listed.get(topic))
            result = _ros2("topic", "echo", "--once", "--no-arr", topic, type_name, timeout=30)
            assert result.returncode == 0 and result.stdout.rstrip().endswith("---"), (topic, result.stderr)
        model = _ros2("param", "get", "/pose_inference", "model").stdout
        assert "pose_sim.onnx" in model and str(REPO) in model, model
        providers = _ros2("param", "get", "/pose_inference", "providers").stdout
        assert "cuda" in providers and "cpu" in providers, providers
        pfa = _ros2("param", "get", "/range_doppler", "cfar_pfa").stdout
        assert "0.0001" in pfa, pfa
        described = _ros2("param", "describe", "/mvdr_pointcloud", "mounting_height_m").stdout
        assert "height of the radar above the floor" in described and "0.1" in described, described
        # Parameters are read at start: a change while running is refused, with the reason, not accepted and
        # silently ignored.
        changed = _ros2("param", "set", "/range_doppler", "cfar_pfa", "0.001")
        said = changed.stdout + changed.stderr
        assert "Setting parameter failed" in said and "restart it" in said, said
        assert "0.0001" in _ros2("param", "get", "/range_doppler", "cfar_pfa").stdout
    finally:
        output = _stop(process)
    assert process.returncode == 0, output[-3000:]
    assert "Traceback" not in output, output[output.find("Traceback") - 500:][:3000]
    assert "CUDAExecutionProvider" in output and "CPUExecutionProvider" in output, output[-3000:]


@pytest.mark.parametrize("name, arguments, cause", [
    ("pipeline.launch.py", (), "[FATAL] cannot receive on 192.168.33.30:4098"),
    ("dca1000_ingest.launch.py", (), "[FATAL] cannot receive on 192.168.33.30:4098"),
    ("labelling.launch.py", ("model:=/nonexistent/yolov8n-pose.onnx",), "/nonexistent/yolov8n-pose.onnx"),
])
def test_the_live_launch_files_stop_at_their_clear_hardware_error(name, arguments, cause):
    """No radar card or camera model here: the launch ends by itself with the node's one-line reason."""
    process = _launch(name, *arguments)
    try:
        process.wait(timeout=90)
    finally:
        output = _stop(process)
    assert cause in output, output[-3000:]
    assert "[FATAL]" in output and "Traceback" not in output, output[-3000:]
    assert "shutting down launched system" in output or "process has died" in output, output[-3000:]


RUNNING_NODES = ("adc_test_pattern", "adc_monitor", "range_doppler", "mvdr_pointcloud", "pose_inference",
                 "sim_ground_truth")


def test_ros2_run_starts_every_node():
    """`ros2 run radarpose_ros <node>` for every node: those that need no hardware come up (ros2 node list)
    and stop cleanly on Ctrl-C; the card's and the camera's say in one line what they miss."""
    processes = {name: start_logged([str(ROS2), "run", "radarpose_ros", name], _log_file(name), env=_env(),
                                    start_new_session=True)
                 for name in RUNNING_NODES}
    try:
        deadline, nodes = time.monotonic() + 60, set()
        while time.monotonic() < deadline and not {f"/{n}" for n in RUNNING_NODES} <= nodes:
            nodes = set(_ros2("node", "list", "--no-daemon", "--spin-time", "2").stdout.split())
        assert {f"/{n}" for n in RUNNING_NODES} <= nodes, nodes
    finally:
        outputs = {name: _stop(process) for name, process in processes.items()}
    for name, process in processes.items():
        assert process.returncode == 0 and "Traceback" not in outputs[name], (name, outputs[name][-2000:])
    hardware = {"dca1000_ingest": "cannot receive on 192.168.33.30:4098",
                "gt_labeller": "model"}
    for name, cause in hardware.items():
        result = _ros2("run", "radarpose_ros", name, timeout=60)
        said = result.stdout + result.stderr
        assert result.returncode == 1 and "[FATAL]" in said and cause in said, (name, said[-2000:])
        assert "Traceback" not in said


def test_a_node_that_dies_ends_the_launch():
    process = _launch("demo.launch.py")
    try:
        _wait_for_skeletons()
        pids = subprocess.run(["pgrep", "-f", "radarpose_ros/pose_inference|lib/radarpose_ros/pose_inference"],
                              capture_output=True, text=True).stdout.split()
        assert pids, "pose_inference not found"
        for pid in pids:
            os.kill(int(pid), signal.SIGKILL)
        process.wait(60)  # the launch ends by itself
    finally:
        output = _stop(process)
    assert "process[pose_inference-4] was required: shutting down launched system" in output, output[-3000:]
    for name in ("range_doppler", "mvdr_pointcloud", "dca1000_ingest", "adc_monitor"):
        assert f"process[{name}" in output and "finished cleanly" in output


def test_colcon_build_of_a_workspace_and_nodes_from_its_install_space(tmp_path):
    """The README's "Real ROS installs": a workspace holding the project, `colcon build` with the two base
    paths (no link needed), then from the install space `ros2 pkg prefix`, `ros2 run` of a node and
    `ros2 launch` of a launch file, with the installed config."""
    import shutil

    colcon = VENV / "bin" / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed (make setup installs it)")
    source = tmp_path / "ws" / "src" / "radarpose_ros"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(".venv", ".venv-*", ".git", "build", "install", "log",
                                                                "bench_out", "demo_output", "__pycache__",
                                                                "*.egg-info"))
    env = dict(_env(), CMAKE_PREFIX_PATH=str(VENV))
    build = subprocess.run([str(colcon), "build", "--base-paths", "src/radarpose_ros", "src/radarpose_ros/msg_defs",
                            "--cmake-args", "-DBUILD_TESTING=OFF"], cwd=tmp_path / "ws", capture_output=True,
                           text=True, env=env, timeout=900)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    assert "2 packages finished" in build.stdout
    setup = tmp_path / "ws" / "install" / "setup.bash"

    def in_workspace(command: str, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run(["bash", "-c", f"source {setup} && {command}"], capture_output=True, text=True,
                              env=env, timeout=timeout)

    prefix = in_workspace("ros2 pkg prefix radarpose_ros").stdout.strip()
    assert prefix == str(tmp_path / "ws" / "install" / "radarpose_ros")
    run = in_workspace("timeout -s INT 10 ros2 run radarpose_ros adc_test_pattern")
    assert "publishing 30.00 frames/s" in run.stdout + run.stderr, run.stdout + run.stderr
    assert str(tmp_path / "ws" / "install") in run.stdout + run.stderr  # the installed config
    launch = in_workspace("timeout -s INT 15 ros2 launch radarpose_ros smoke.launch.py")
    assert "frames/s" in launch.stdout + launch.stderr and "Traceback" not in launch.stdout + launch.stderr, \
        launch.stdout[-3000:]
