"""Small helpers for tests that talk over real DDS."""
from __future__ import annotations

import subprocess
import time
from pathlib import Path
from typing import Callable

import rclpy
from radarpose_msgs.msg import Skeleton
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import PointCloud2

from radarpose_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool], timeout_s: float) -> bool:
    """Spin until ``done()`` or the timeout; returns done()."""
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return done()


def skeleton_listener(context, name: str):
    """A node of the test's process that feeds pose_inference and hears it: (node, its executor, the
    Skeletons received on /radar/skeleton, a publisher of PointCloud2 on /radar/points)."""
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    skeletons: list[Skeleton] = []
    node.create_subscription(Skeleton, "/radar/skeleton", skeletons.append, RELIABLE_QOS)
    return node, executor, skeletons, node.create_publisher(PointCloud2, "/radar/points", SENSOR_QOS)


def start_logged(command: list[str], log: Path, **popen) -> subprocess.Popen:
    """A process whose stdout and stderr go to the file ``log`` (``log_of`` reads it). Not a pipe: a pipe
    that nobody reads while the process runs fills at 64 kB, and the process then blocks at its next log
    line, whichever thread writes it (a node stalls mid-stream, or its shutdown hangs until the pipe is read)."""
    with open(log, "w") as handle:  # the child holds its own copy of the file
        process = subprocess.Popen(command, stdout=handle, stderr=subprocess.STDOUT, text=True, **popen)
    process.log_path = log  # type: ignore[attr-defined]
    return process


def log_of(process: subprocess.Popen) -> str:
    """All that a ``start_logged`` process wrote so far."""
    return Path(process.log_path).read_text(errors="replace")  # type: ignore[attr-defined]
