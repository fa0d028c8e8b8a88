"""Stop signals that arrive while a node process is still starting. No ROS import.

A node process spends up to a second importing rclpy, NumPy and SciPy before
``ros.spin.run_nodes`` installs its SIGINT/SIGTERM handler. A launcher that stops
the graph in that second (because another node failed at once) would otherwise
end the process with Python's default: a KeyboardInterrupt traceback and exit
code -2. ``radarpose_ros.nodes`` calls ``catch_stop_signals`` when its package is
imported, before any node module's own imports; ``run_nodes`` then sees
``STOP_REQUESTED`` and ends cleanly (exit code 0) without starting the node.
"""
from __future__ import annotations

import signal
import threading

STOP_REQUESTED = threading.Event()


def _request_stop(signum, frame) -> None:
    STOP_REQUESTED.set()


def catch_stop_signals() -> None:
    """From now on SIGINT and SIGTERM only set STOP_REQUESTED (where they have Python's defaults or are ignored)."""
    if threading.current_thread() is not threading.main_thread():
        return
    # Ignored ones too: run_nodes installs its handlers whatever it inherits (a process started in the
    # background inherits some signals ignored), so a stop that arrives while importing must count.
    defaults = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
    for sig, default in defaults.items():
        if signal.getsignal(sig) in (default, signal.SIG_IGN):
            signal.signal(sig, _request_stop)
