"""Killing any one node mid-stream and starting it again: the graph resumes, the others never restart.

The graph streams a simulated person: fake DCA1000 -> dca1000_ingest -> range_doppler -> mvdr_pointcloud ->
pose_inference, each its own process. The test process listens on /radar/skeleton. The resume times it
prints go into docs/reliability.md; they are not asserted (shared machines are noisy).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from conftest import node_command
from radarpose_msgs.msg import RadarDetections, RadarFrame, Skeleton
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import log_of, spin_until, start_logged
from sensor_msgs.msg import PointCloud2
from test_dca1000_ingest import FAKE_IP, HOST_IP, free_port, ingest_command

from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

NODES = {
    "range_doppler": "radarpose_ros.nodes.range_doppler",
    "mvdr_pointcloud": "radarpose_ros.nodes.mvdr_pointcloud",
    "pose_inference": "radarpose_ros.nodes.pose_inference",
}


def _stalled(process: subprocess.Popen, heard: dict[str, float], restarted: float) -> str:
    """What a failed resume says: which of the chain's topics still flowed after the restart, and the
    restarted process's log (stopped with SIGINT first when it still runs)."""
    flowing = {topic: (f"{at - restarted:+.1f} s" if at > restarted else "not since the restart")
               for topic, at in heard.items()}
    state = "it was running" if process.poll() is None else f"it exited {process.returncode}"
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
    return f"{state}; last message after the restart: {flowing}; its log:\n{log_of(process)[-3000:]}"


def test_any_node_killed_and_restarted_the_graph_resumes(ros_context, tmp_path):
    node = rclpy.create_node("restart_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    arrivals: list[float] = []
    node.create_subscription(Skeleton, "/radar/skeleton", lambda _: arrivals.append(time.monotonic()), RELIABLE_QOS)
    heard: dict[str, float] = {}  # the chain's topics: the last arrival of each, to say where a stall is
    for topic, kind in (("/radar/adc", RadarFrame), ("/radar/detections", RadarDetections),
                        ("/radar/points", PointCloud2)):
        node.create_subscription(kind, topic, lambda _, t=topic: heard.__setitem__(t, time.monotonic()), SENSOR_QOS)
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    commands = {"dca1000_ingest": ingest_command(data_port, config_port, "-p", "configure_dca:=false")}
    commands.update({name: node_command(module) for name, module in NODES.items()})
    processes: dict[str, subprocess.Popen] = {}
    fake = start_logged([sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", HOST_IP,
                         "--bind-ip", FAKE_IP, "--data-port", str(data_port), "--config-port", str(config_port),
                         "--source", "simulate", "--scene-duration", "10", "--autostart"], tmp_path / "fake.log",
                        env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    try:
        for name, command in commands.items():
            processes[name] = start_logged(command, tmp_path / f"{name}.log")
        assert spin_until(executor, lambda: len(arrivals) >= 30, 60.0), "the graph never produced skeletons"
        resume_s = {}
        for victim in ("range_doppler", "mvdr_pointcloud", "pose_inference", "dca1000_ingest"):
            others = {name: p.pid for name, p in processes.items() if name != victim}
            processes[victim].send_signal(signal.SIGKILL)
            processes[victim].wait(10)
            spin_until(executor, lambda: False, 1.0)  # the graph without it
            restarted = time.monotonic()
            processes[victim] = start_logged(commands[victim], tmp_path / f"{victim}_restarted.log")
            if not spin_until(executor, lambda: arrivals and arrivals[-1] > restarted, 60.0):
                pytest.fail(f"no skeleton after restarting {victim}: {_stalled(processes[victim], heard, restarted)}")
            resume_s[victim] = arrivals[-1] - restarted
            # Nobody else was restarted, and everybody is still running.
            for name, pid in others.items():
                assert processes[name].pid == pid and processes[name].poll() is None, \
                    f"{name} died while {victim} restarted: {log_of(processes[name])[-3000:]}"
        print("resume after restart, s:", {k: round(v, 2) for k, v in resume_s.items()})

        # A subscriber that joins late still gets frames.
        late: list[int] = []
        node.create_subscription(RadarFrame, "/radar/adc", lambda msg: late.append(msg.frame_number), SENSOR_QOS)
        assert spin_until(executor, lambda: len(late) >= 5, 20.0), "a late subscriber got no frames"
    finally:
        for process in [*processes.values(), fake]:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process in [*processes.values(), fake]:
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
        executor.shutdown()
        node.destroy_node()
