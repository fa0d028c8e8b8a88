"""The one way a radarpose node process starts and stops (ros2/examples style)."""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.radar.config import ConfigError
from radarpose_ros.graph.signals import STOP_REQUESTED, on_signals
from radarpose_ros.ros.dds import use_graph_dds_profile
from radarpose_ros.ros.params import ParameterError


class NodeStartError(RadarposeError, RuntimeError):
    """A node that cannot start (bad parameter, unreadable file, ...); its message is the whole report."""


def run_nodes(factories: list[Callable[[], Node]], args: list[str] | None = None, threads: int = 1,
              stop_when: Callable[[], bool] | None = None) -> int:
    """Create the nodes, spin them in one executor until Ctrl-C, SIGTERM or shutdown, clean up.

    Returns a process exit code: 0 on a clean stop, 1 when a node could not start
    (its error is printed as one line, no traceback) or the executor failed (said
    in one line: a supervisor sees the failure). Callbacks made through
    ros.guard do not end the process: their failures are counted per message. ``stop_when`` (polled five
    times a second) ends the run too, for tools that finish on their own.

    The executor spins on a thread of its own while the main thread waits for a
    signal. On a signal each node's ``close()`` (when it has one) runs first, with
    the context still valid, so that a node can still publish what it holds
    (a DCA1000 frame being assembled); then the executor and the context stop.
    rclpy's own signal handler would shut the context down first.
    """
    stop = threading.Event()
    failure: list[str] = []
    # The handler only notes the signal. Event.set() there would take the Event's lock, which the main thread
    # holds while it waits on the Event: a signal arriving then deadlocked the process for good (seen in CI:
    # a node that never ended at Ctrl-C). The main loop below turns the note into stop.set().
    signalled: list[int] = []
    with on_signals(lambda signum, frame: signalled.append(signum)):
        if STOP_REQUESTED.is_set():  # stopped while still importing (radarpose_ros.graph.signals): nothing to stop
            return 0
        try:
            use_graph_dds_profile()
        except ValueError as error:
            print(f"[FATAL] {error}", file=sys.stderr, flush=True)
            return 1
        code = _spin_nodes(factories, args, threads, stop_when, stop, failure, signalled)
    if failure:
        print(f"[FATAL] the executor stopped: {failure[0]}", file=sys.stderr, flush=True)
        code = 1
    return code


def _spin_nodes(factories, args, threads: int, stop_when, stop: threading.Event, failure: list[str],
                signalled: list[int]) -> int:
    """run_nodes's part between rclpy.init and rclpy.try_shutdown; returns its exit code so far."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    code = 0
    executor = None
    spinner = None
    try:
        for factory in factories:
            nodes.append(factory())
        for node in nodes:
            parameters = getattr(node, "_radarpose_parameters", None)
            if parameters is not None:
                unknown = parameters.freeze()
                if unknown:
                    node.get_logger().warning(
                        f"parameter(s) {', '.join(unknown)} given but not this node's (a typo?); they are "
                        f"ignored. Its parameters: `ros2 param list /{node.get_name()}`")
        executor = make_executor(threads)
        for node in nodes:
            executor.add_node(node)
        spinner = threading.Thread(target=_spin, args=(executor, stop, failure), name="executor", daemon=True)
        spinner.start()
        # No Event.wait (see run_nodes). A short poll: the nodes of a graph stopped together end about as
        # promptly as they did on the Event (a few microseconds of CPU 100 times a second).
        polls = 0
        while not stop.is_set():
            if signalled:
                stop.set()  # the executor stops before the nodes close, as a handler's stop.set() had it
                break
            time.sleep(0.01)
            polls += 1
            if stop_when is not None and polls % 20 == 0 and stop_when():
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (NodeStartError, ParameterError, ConfigError) as error:
        print(f"[FATAL] {error}", file=sys.stderr, flush=True)
        code = 1
    except Exception as error:  # noqa: BLE001 (a node that cannot be built: said once, exit 1)
        print(f"[FATAL] {type(error).__name__}: {error}", file=sys.stderr, flush=True)
        code = 1
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        # What the nodes hold is out (close() above); the middleware's own cleanup below has been seen to spin
        # for good, holding the GIL, in a node orphaned by a killed launcher under load. The kernel ends the
        # process (SIGALRM's default action, no Python needed) if it has not finished in time, after printing
        # where every thread is (faulthandler's own thread: it needs no GIL either), so that the log says what hung.
        _alarm(CLEANUP_LIMIT_S)
        faulthandler.dump_traceback_later(max(CLEANUP_LIMIT_S - 2, CLEANUP_LIMIT_S / 2), exit=False)
        stop.set()
        if spinner is not None:
            # The spinner ends its own loop; only then is the executor shut down,
            # since shutting it down under a running spin_once destroys handles
            # that spin_once is still using.
            spinner.join(5.0)
        if executor is not None:
            executor.shutdown(timeout_sec=2.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
        _alarm(0)
    return code


CLEANUP_LIMIT_S = 20  # seconds for the executor, the nodes and the context to shut down at the end


def _alarm(seconds: int) -> None:
    """Arm (or with 0 cancel) the process's SIGALRM, when nothing else handles it: left at its default
    action, it ends the process even while a thread holds the GIL."""
    if hasattr(signal, "alarm") and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None):
        signal.alarm(seconds)


EXECUTOR_ENV = "RADARPOSE_EXECUTOR"


def make_executor(threads: int = 1):
    """The executor of a node process: the SingleThreadedExecutor, or with ``RADARPOSE_EXECUTOR=events``
    rclpy's EventsExecutor (C++, experimental in Jazzy; measured side by side in the whole graph: the same
    latency, about 1 % of a core less per node, and a "terminate called" abort at some shutdowns, so it
    is not the default); ``threads`` > 1 a MultiThreadedExecutor."""
    if threads > 1:
        return MultiThreadedExecutor(threads)
    choice = os.environ.get(EXECUTOR_ENV, "single").strip().lower()
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy without it
            return SingleThreadedExecutor()
        return EventsExecutor()
    if choice != "single":
        raise NodeStartError(f"{EXECUTOR_ENV}={choice!r}: use 'events' or 'single'")
    return SingleThreadedExecutor()


def _spin(executor, stop: threading.Event, failure: list[str]) -> None:
    try:
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except Exception as error:  # noqa: BLE001 (an unguarded callback or rclpy itself: the process fails)
        failure.append(f"{type(error).__name__}: {error}")
    finally:
        stop.set()  # the context was shut down from elsewhere: stop the process too
