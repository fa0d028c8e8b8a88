"""Test-wide settings.

DDS isolation: every pytest run gets a ROS domain id of its own and localhost-only
discovery, set before rclpy is imported so that every node process the tests
start inherits them. The id is the first of 101-200 that no other run on this
machine holds (a lock file per id, held for the run), so two test runs never
share one, and a graph in the usual domains (0 by default) is never seen. The
tests that start a fake card pick free UDP ports, as `radarpose demo` does.
"""
from __future__ import annotations

import fcntl
import os
import sys
import tempfile
from pathlib import Path

import pytest

_DOMAIN_LOCK = None  # the open lock file of this run's domain, held until the process ends


def _free_domain() -> str:
    global _DOMAIN_LOCK
    for domain in range(101, 201):
        lock = open(Path(tempfile.gettempdir()) / f"radarpose_test_domain_{domain}.lock", "w")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _DOMAIN_LOCK = lock
        return str(domain)
    raise RuntimeError("every test domain 101-200 is held by another test run")


os.environ["ROS_DOMAIN_ID"] = os.environ.get("RADARPOSE_TEST_DOMAIN_ID") or _free_domain()
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = REPO.parent / "shared" / "data"
if not SHARED_DATA.is_dir():  # CI lays shared/ beside the clone
    SHARED_DATA = Path(os.environ.get("RADARPOSE_SHARED_DATA", "/work/shared/data"))


def load_tool(name: str):
    """tools/NAME.py as a module (the tools are scripts, not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, REPO / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data: real third-party recordings (see its README for sources and licenses)."""
    if not SHARED_DATA.is_dir():
        pytest.fail(f"third-party test data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def openradar_frame(shared_data):
    """OpenRadar's doppler_example_1.npy (one real AWR1843 frame, Apache-2.0) as a complex64 cube [128 chirps,
    8 channels, 128 samples] (I and Q stored as uint16: cast to int16), with the configuration its notebooks
    state (2 TX x 4 RX TDM, 128 samples at 2500 ksps, 60 MHz/us)."""
    import numpy as np

    from radarpose_ros.core.radar.config import parse_cfg_text

    raw = np.load(shared_data / "openradar" / "doppler_example_1.npy", allow_pickle=False)
    cube = (raw.real.astype(np.uint16).view(np.int16) + 1j * raw.imag.astype(np.uint16).view(np.int16))
    config = parse_cfg_text("\n".join([
        "channelCfg 15 5 0", "adcCfg 2 1", "adcbufCfg -1 0 0 1 1", "profileCfg 0 77.4201 30 6 62 0 0 60 1 128 2500 0 0 30",
        "chirpCfg 0 0 0 0 0 0 0 1", "chirpCfg 1 1 0 0 0 0 0 4", "frameCfg 0 1 128 0 100 1 0"]), log=lambda _: None)
    return cube.astype(np.complex64), config


@pytest.fixture(scope="session")
def study_cfg_path() -> Path:
    return REPO / "config" / "awr1843_pose.cfg"


@pytest.fixture(scope="session")
def ros_context():
    """The test process's rclpy context (real DDS, the run's domain).

    One context, hence one DDS participant, for the whole run, as a real
    program has: Fast DDS's shared-memory transport, which carries our large
    RadarFrame samples between processes, did not always come up for a
    second participant created in the same process after the first was
    destroyed.
    """
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def node_command(module: str, *ros_args: str) -> list[str]:
    """Command line that runs a node module as its own process."""
    return [sys.executable, "-m", module, "--ros-args", *ros_args]


# Tests that start node graphs over DDS, launch files or colcon builds: marked `graph` (`make test-fast`
# leaves them out; `make test` runs everything). A test is one when it talks DDS (the ros_context or graph
# fixture) or lives in one of these modules, whose every test starts node processes.
GRAPH_MODULES = {"test_demo", "test_ros_tools", "test_restarts", "test_end_to_end", "test_dds", "test_dds_profile",
                 "test_dsp_nodes"}
GRAPH_FIXTURES = {"ros_context", "graph"}


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if getattr(item, "module", None) else ""
        if module in GRAPH_MODULES or GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.graph)


class NodeProcesses:
    """The node processes of one test (the fixture ``node_processes``): ``start`` runs a node module as its
    own process; ``stop`` gives one Ctrl-C and its exit code; whatever the test did, every process still
    running at its end is stopped (Ctrl-C, then killed after 20 s), so none outlives its test."""

    def __init__(self):
        self.started: list = []

    def start(self, module: str, *ros_args: str, **popen):
        import subprocess

        process = subprocess.Popen(node_command(module, *ros_args), **popen)
        self.started.append(process)
        return process

    def stop(self, process, timeout_s: float = 20.0) -> int:
        """SIGINT, then the exit code (a process that does not stop is killed: its code is then negative)."""
        import signal
        import subprocess

        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        try:
            return process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            return process.wait()

    def stop_all(self) -> None:
        for process in self.started:
            self.stop(process)


@pytest.fixture
def node_processes():
    processes = NodeProcesses()
    yield processes
    processes.stop_all()
