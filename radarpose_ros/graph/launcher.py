"""Runs a node graph as one process per node, without the ROS ``launch`` package.

(``launch`` is not on PyPI; real ROS installs also get ``launch/*.launch.py``.)
No ROS import: the children import rclpy, the launcher does not.

Shutdown is clean: SIGINT to every node (rclpy's own handler), then SIGTERM,
then SIGKILL for what is still alive after the grace period. A node that exits
while the graph runs is reported by name and exit code; the others are then
stopped (``on_failure='stop'``) or the node is started again (``'restart'``).

SIGTERM and SIGHUP to the launcher stop the graph as Ctrl-C does; signals that
come while it is stopping are noted, not obeyed twice. Every child asks the
kernel for SIGTERM when the launcher dies (Linux ``PR_SET_PDEATHSIG``), so a
launcher killed with SIGKILL leaves no orphaned node holding the ports.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from typing import Callable, Mapping, Sequence

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.graph.signals import ignores_sigint, on_signals


@dataclasses.dataclass
class NodeSpec:
    """One node process: ``python -m <module>`` with ROS arguments."""

    name: str
    module: str
    parameters: Mapping[str, object] = dataclasses.field(default_factory=dict)
    remappings: Mapping[str, str] = dataclasses.field(default_factory=dict)
    params_file: str | None = None
    on_failure: str = "stop"  # or "restart"
    delay_s: float = 0.0  # wait this long before starting it (after the specs before it)

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", self.module, "--ros-args", "-r", f"__node:={self.name}"]
        if self.params_file:
            cmd += ["--params-file", self.params_file]
        for key, value in self.parameters.items():
            cmd += ["-p", f"{key}:={_ros_arg(value)}"]
        for source, target in self.remappings.items():
            cmd += ["-r", f"{source}:={target}"]
        return cmd


def _ros_arg(value: object, in_list: bool = False) -> str:
    """A parameter value as rcl reads ``-p name:=VALUE`` (YAML): strings in a list quoted, since YAML's
    flow sequences end a plain string at ': ' or ',' and rcl refuses 'procedural:mixed' unquoted there."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_ros_arg(v, in_list=True) for v in value) + "]"
    if in_list and isinstance(value, str):
        return json.dumps(value)
    return str(value)


@dataclasses.dataclass
class ProcessSpec:
    """Any other process of the graph (the fake DCA1000, say): a plain argv."""

    name: str
    argv: Sequence[str]
    on_failure: str = "stop"
    delay_s: float = 0.0

    def command(self) -> list[str]:
        return list(self.argv)


# The environment variables that set the thread count of NumPy's BLAS (OpenBLAS, OpenMP, MKL).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class NodeFailure(RadarposeError, RuntimeError):
    """A node of the graph exited on its own; names it."""


class StopRequested(Exception):
    """SIGTERM or SIGHUP to the launcher: stop the graph as Ctrl-C does."""


_PR_SET_PDEATHSIG = 1


def _libc():
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return None


_LIBC = _libc() if sys.platform.startswith("linux") else None


SIGINT_POLL_S = 0.05  # while stopping: how often a child that still ignores SIGINT is looked at again


def _child_setup(cpus: frozenset[int] | None, parent: int) -> Callable[[], None]:
    """What a child runs between fork and exec: SIGTERM when the launcher dies, its CPUs, and SIGINT ignored
    until the child installs its own handler (run_nodes, signals.catch_stop_signals, the fake card and the
    recorder all do): a stop that reaches it while the interpreter itself starts (site, .pth files) would
    otherwise end it with a "Fatal Python error" traceback. ``_stop_all`` sends the SIGINT once it listens."""

    def setup() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if _LIBC is not None:
            _LIBC.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
            if os.getppid() != parent:  # the launcher died before the request was in place
                os._exit(1)
        if cpus:
            os.sched_setaffinity(0, cpus)

    return setup


def parse_cpus(text: str | None) -> frozenset[int] | None:
    """CPUs from '1', '0,2' or '2-3' (None or '' for no choice: None); ValueError for other text or CPUs
    this process may not use."""
    if not text:
        return None
    cpus: set[int] = set()
    try:
        for part in filter(None, (p.strip() for p in text.split(","))):
            first, _, last = part.partition("-")
            cpus.update(range(int(first), int(last or first) + 1))
    except ValueError:
        raise ValueError(f"'{text}' is not a CPU list (such as 1, 0,2 or 2-3)") from None
    available = os.sched_getaffinity(0)
    if not cpus or not cpus <= available:
        raise ValueError(f"CPUs {sorted(cpus - available) or text!r} are not available here "
                         f"(this process may use {sorted(available)})")
    return frozenset(cpus)


class Launcher:
    def __init__(self, specs: Sequence[NodeSpec | ProcessSpec], env: Mapping[str, str] | None = None,
                 grace_period_s: float = 5.0, log: Callable[[str], None] | None = None,
                 affinity: Mapping[str, frozenset[int]] | None = None):
        """``affinity``: CPUs per process name, set in the child before it starts (every thread it
        makes inherits them); the others run wherever the kernel puts them."""
        self.specs = list(specs)
        self.affinity = dict(affinity or {})
        unknown = sorted(set(self.affinity) - {spec.name for spec in self.specs})
        if unknown:
            raise ValueError(f"CPU affinity for {unknown}, which the graph does not run")
        self.env = dict(os.environ if env is None else env)
        # One BLAS thread per node: the graph is one process per node already, and OpenBLAS's worker
        # threads spin while they wait, taking a core from the other nodes (measured: mvdr_pointcloud at
        # 106 % of a core with the default threads, docs/benchmarks.md).
        for name in BLAS_THREAD_VARIABLES:
            self.env.setdefault(name, "1")
        self.grace_period_s = grace_period_s
        self.log = log or (lambda text: print(f"[launcher] {text}", flush=True))
        self.processes: dict[str, subprocess.Popen] = {}
        self.restarts: dict[str, int] = {}

    def start(self) -> None:
        for spec in self.specs:
            if spec.delay_s:
                time.sleep(spec.delay_s)
                self.poll()
            self._start(spec)

    def _start(self, spec: NodeSpec | ProcessSpec) -> None:
        setup = _child_setup(self.affinity.get(spec.name), os.getpid())
        self.processes[spec.name] = subprocess.Popen(spec.command(), env=self.env, preexec_fn=setup)
        self.log(f"started {spec.name} (pid {self.processes[spec.name].pid})")

    def poll(self) -> None:
        """Check the nodes once; restart or raise NodeFailure for one that exited."""
        for spec in self.specs:
            process = self.processes.get(spec.name)
            if process is None or process.poll() is None:
                continue
            code = process.returncode
            if spec.on_failure == "restart":
                self.restarts[spec.name] = self.restarts.get(spec.name, 0) + 1
                self.log(f"{spec.name} exited with code {code}; restarting it")
                self._start(spec)
            else:
                raise NodeFailure(f"node {spec.name} exited with code {code}")

    def run(self, duration_s: float | None = None, poll_s: float = 0.2,
            tick: Callable[[], None] | None = None) -> None:
        """Start, watch until ``duration_s`` passes (forever when None), stop. Ctrl-C, SIGTERM and SIGHUP
        stop too (from the main thread only: elsewhere the caller's handlers stay)."""
        deadline = None if duration_s is None else time.monotonic() + duration_s

        def stop_requested(signum, frame) -> None:
            raise StopRequested(signal.Signals(signum).name)

        def noted(signum, frame) -> None:  # while the graph stops: a further stop is said, and the stop goes on
            self.log(f"{signal.Signals(signum).name} while stopping: the nodes are being stopped already")

        with on_signals(stop_requested, (signal.SIGTERM, signal.SIGHUP)):  # Ctrl-C: Python's KeyboardInterrupt
            try:
                self.start()
                while deadline is None or time.monotonic() < deadline:
                    time.sleep(poll_s)
                    self.poll()
                    if tick is not None:
                        tick()
            except (KeyboardInterrupt, StopRequested) as reason:
                self.log("interrupted" if isinstance(reason, KeyboardInterrupt) else f"{reason}: stopping the graph")
            finally:
                with on_signals(noted, (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)):
                    self.stop()

    def stop(self) -> dict[str, int | None]:
        """Stop the nodes, then the other processes: a fake DCA1000 still answers the ingest node's
        RECORD_STOP, a recorder keeps the nodes' last messages. Returns every exit code."""
        nodes = {spec.name for spec in self.specs if isinstance(spec, NodeSpec)}
        for wave in (nodes, set(self.processes) - nodes):
            self._stop_all({name: p for name, p in self.processes.items() if name in wave and p.poll() is None})
        return {name: p.returncode for name, p in self.processes.items()}

    def _stop_all(self, alive: dict[str, subprocess.Popen]) -> None:
        """SIGINT to all of ``alive`` at once, then SIGTERM and SIGKILL for what outlives the grace period."""
        deadline = time.monotonic() + self.grace_period_s
        # A child still starting ignores SIGINT until its own handler is in (_child_setup): it gets the
        # signal once it listens. A child that has it is never sent a second (at exit Python puts the
        # default action back, which a second SIGINT would turn into death by signal).
        pending = dict(alive)
        while pending:
            for name, process in list(pending.items()):
                if process.poll() is not None:
                    del pending[name]
                elif not ignores_sigint(process.pid):
                    process.send_signal(signal.SIGINT)
                    del pending[name]
            if not pending or time.monotonic() >= deadline:
                break
            time.sleep(SIGINT_POLL_S)
        for name, process in alive.items():
            try:
                process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.log(f"{name} did not stop on SIGINT; terminating it")
                process.terminate()
                try:
                    process.wait(2.0)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
