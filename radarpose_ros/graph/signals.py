"""Stop signals, in one place: how every radarpose process hears Ctrl-C, SIGTERM and SIGHUP. No ROS import.

- ``catch_stop_signals`` (a node process, from the moment ``radarpose_ros.nodes`` is imported): a node
  process spends up to a second importing rclpy, NumPy and SciPy before ``ros.spin.run_nodes`` listens;
  a launcher that stops the graph in that second would otherwise end it with Python's default, a
  KeyboardInterrupt traceback and exit code -2. Until then a stop only sets ``STOP_REQUESTED``;
  ``run_nodes`` sees it and ends cleanly (exit 0) without starting the node.
- ``on_signals``: a handler for some signals while a block runs, the previous ones put back after it
  (``run_nodes``, the launcher, the fake card). Installed whatever was there before: a process started
  in the background inherits SIGINT ignored, and must still stop on Ctrl-C or its launcher's SIGINT.
- ``interrupt_once``: a handler that turns the first stop into KeyboardInterrupt and ignores any further
  one, so that a second Ctrl-C cannot interrupt the clean-up.
- ``ignores_sigint``: whether another process listens yet (a launcher's children start with SIGINT
  ignored until their handler is in: graph.launcher).

Handlers are only installed from the main thread (Python's rule); elsewhere ``on_signals`` leaves the
caller's in place.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Callable, Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
STOP_REQUESTED = threading.Event()
Handler = Callable[[int, object], None]


def _request_stop(signum, frame) -> None:
    STOP_REQUESTED.set()


def catch_stop_signals() -> None:
    """From now on SIGINT and SIGTERM only set STOP_REQUESTED (where they have Python's defaults or are ignored)."""
    if threading.current_thread() is not threading.main_thread():
        return
    # Ignored ones too: run_nodes installs its handlers whatever it inherits, so a stop that arrives while
    # importing must count.
    defaults = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
    for sig, default in defaults.items():
        if signal.getsignal(sig) in (default, signal.SIG_IGN):
            signal.signal(sig, _request_stop)


@contextlib.contextmanager
def on_signals(handler: Handler, signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """``handler`` for ``signals`` while the block runs (main thread only), the previous handlers after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, handler) for sig in signals}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def interrupt_once(signum, frame) -> None:
    """Raise KeyboardInterrupt for the first stop; from then on SIGINT and SIGTERM are ignored."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    raise KeyboardInterrupt


def ignores_sigint(pid: int) -> bool:
    """Whether process ``pid`` ignores SIGINT now (Linux: its SigIgn mask; elsewhere: assumed not)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("SigIgn:"):
                    return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    except (OSError, ValueError):
        pass
    return False
