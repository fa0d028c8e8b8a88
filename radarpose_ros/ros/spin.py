"""The one way a radarpose node process starts and stops (ros2/examples style)."""
from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from radarpose_ros.core.radar_config import ConfigError
from radarpose_ros.ros.params import ParameterError


class NodeStartError(RuntimeError):
    """A node that cannot start (bad parameter, unreadable file, ...); its message is the whole report."""


def run_nodes(factories: list[Callable[[], Node]], args: list[str] | None = None, threads: int = 1) -> int:
    """Create the nodes, spin them in one executor until Ctrl-C or shutdown, clean up.

    Returns a process exit code: 0 on a clean stop, 1 when a node could not start
    (its error is printed as one line, no traceback).
    """
    # Our own SIGINT/SIGTERM handling instead of rclpy's: rclpy's handler shuts the
    # context down at once, and a node could then no longer publish what it still
    # holds (a DCA1000 frame being assembled) when it closes.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # Installed explicitly: a process started in the background inherits SIGINT ignored.
    previous = {sig: signal.signal(sig, _raise_keyboard_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        executor = MultiThreadedExecutor(threads) if threads > 1 else SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        # Short waits so that a signal (handled between waits) stops the node promptly.
        while executor.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (NodeStartError, ParameterError, ConfigError) as error:
        print(f"[FATAL] {error}", file=sys.stderr, flush=True)
        code = 1
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def _raise_keyboard_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt
