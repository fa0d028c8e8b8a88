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

import rclpy
from conftest import node_command
from radarpose_msgs.msg import RadarFrame, Skeleton
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until
from test_dca1000_ingest import FAKE_IP, HOST_IP, free_port, ingest_command

from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

NODES = {
    "range_doppler": "radarpose_ros.nodes.range_doppler",
    "mvdr_pointcloud": "radarpose_ros.nodes.mvdr_pointcloud",
    "pose_inference": "radarpose_ros.nodes.pose_inference",
}


def test_any_node_killed_and_restarted_the_graph_resumes(ros_context):
    node = rclpy.create_node("restart_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    arrivals: list[float] = []
    node.create_subscription(Skeleton, "/radar/skeleton", lambda _: arrivals.append(time.monotonic()), RELIABLE_QOS)
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    commands = {"dca1000_ingest": ingest_command(data_port, config_port, "-p", "configure_dca:=false")}
    commands.update({name: node_command(module) for name, module in NODES.items()})
    processes: dict[str, subprocess.Popen] = {}
    fake = subprocess.Popen([sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", HOST_IP,
                             "--bind-ip", FAKE_IP, "--data-port", str(data_port), "--config-port", str(config_port),
                             "--source", "simulate", "--scene-duration", "10", "--autostart"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    try:
        for name, command in commands.items():
            processes[name] = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert spin_until(executor, lambda: len(arrivals) >= 30, 60.0), "the graph never produced skeletons"
        resume_s = {}
        for victim in ("range_doppler", "mvdr_pointcloud", "pose_inference", "dca1000_ingest"):
            others = {name: p.pid for name, p in processes.items() if name != victim}
            processes[victim].send_signal(signal.SIGKILL)
            processes[victim].wait(10)
            spin_until(executor, lambda: False, 1.0)  # the graph without it
            restarted = time.monotonic()
            processes[victim] = subprocess.Popen(commands[victim], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                                 text=True)
            assert spin_until(executor, lambda: arrivals and arrivals[-1] > restarted, 60.0), \
                f"no skeleton after restarting {victim} (its process " + \
                ("is running" if processes[victim].poll() is None else f"exited: {processes[victim].stderr.read()}") + ")"
            resume_s[victim] = arrivals[-1] - restarted
            # Nobody else was restarted, and everybody is still running.
            for name, pid in others.items():
                assert processes[name].pid == pid and processes[name].poll() is None, \
                    f"{name} died while {victim} restarted: {processes[name].stderr.read()}"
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
