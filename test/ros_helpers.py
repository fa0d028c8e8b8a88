"""Small helpers for tests that talk over real DDS."""
from __future__ import annotations

import time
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
