"""A node that cannot start says why in one line and exits non-zero; the launcher names it."""
from __future__ import annotations

import signal
import subprocess
import time

import pytest
from conftest import REPO, node_command

from radarpose_ros.graph.launcher import Launcher, NodeFailure, NodeSpec


def run_node(*ros_args: str) -> subprocess.CompletedProcess:
    return subprocess.run(node_command("radarpose_ros.nodes.adc_test_pattern", *ros_args),
                          capture_output=True, text=True, timeout=60)


def test_missing_cfg_file(tmp_path):
    result = run_node("-p", f"radar_cfg:={tmp_path}/missing.cfg")
    assert result.returncode == 1
    assert "[FATAL]" in result.stderr and "missing.cfg: file not found" in result.stderr
    assert "Traceback" not in result.stderr


def test_broken_cfg_file(tmp_path):
    bad = tmp_path / "bad.cfg"
    bad.write_text("channelCfg 15 7 0\nadcCfg 2 1\nprofileCfg 0 77 7 6 56.3 0 0 63.2 1 142 3000 0 0 30\n"
                   "chirpCfg 0 0 0 0 0 0 0 8\nframeCfg 0 0 37 0 33.33 1 0\n")
    result = run_node("-p", f"radar_cfg:={bad}")
    assert result.returncode == 1
    assert "bad.cfg:4" in result.stderr and "txEnableMask 8" in result.stderr
    assert "Traceback" not in result.stderr


def test_parameter_out_of_range():
    result = run_node("-p", "target_range_m:=-5.0")
    assert result.returncode == 1
    assert "target_range_m" in result.stderr
    assert "Traceback" not in result.stderr


def test_launcher_names_the_node_that_failed(tmp_path):
    launcher = Launcher([
        NodeSpec("adc_monitor", "radarpose_ros.nodes.adc_monitor"),
        NodeSpec("adc_test_pattern", "radarpose_ros.nodes.adc_test_pattern", {"radar_cfg": str(tmp_path / "no.cfg")}),
    ], log=lambda _: None)
    with pytest.raises(NodeFailure, match="node adc_test_pattern exited with code 1"):
        launcher.run(duration_s=60.0)
    # The other node was stopped, cleanly.
    assert launcher.processes["adc_monitor"].returncode == 0


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_a_node_stopped_while_it_is_still_starting_exits_cleanly(stop):
    """A launcher may stop the graph while a node is still importing (another node failed at once):
    exit code 0, no KeyboardInterrupt traceback, even though the node never got to spin."""
    process = subprocess.Popen(node_command("radarpose_ros.nodes.range_doppler"), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        # Signal it while it imports: once NumPy's library is mapped (the import of rclpy, SciPy and the
        # node's modules still takes a few hundred ms), long before run_nodes installs its handlers.
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and process.poll() is None:
            with open(f"/proc/{process.pid}/maps") as maps:
                if "_multiarray_umath" in maps.read():
                    break
            time.sleep(0.002)
        process.send_signal(stop)
        _, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr, stderr


@pytest.mark.parametrize("params, cause", [(["poses:=star,moonwalk"], "moonwalk"),
                                           (["subjects:=2", "stand_y_m:=0.5"], "'stand_y_m' places one person"),
                                           (["motion_turn_deg:=30.0"], "motion_turn_deg change the motions' clips"),
                                           (["motions:=['procedural:turn']", "motion_arms:=['/nonexistent/a.npz']"],
                                            "parameter 'motion_arms'"),
                                           (["motions:=['procedural:turn']", "motion_rate:=9.0"], "motion_rate")])
def test_unknown_simulated_pose_is_one_clear_error(params, cause):
    args = [a for p in params for a in ("-p", p)]
    result = subprocess.run(node_command("radarpose_ros.nodes.sim_ground_truth", *args),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "[FATAL]" in result.stderr and cause in result.stderr
    assert "Traceback" not in result.stderr


def test_simulate_command_errors_are_one_line(tmp_path):
    import sys

    for args, cause in ((["--poses", "star,moonwalk"], "moonwalk"), (["--subjects", "-1"], "--subjects"),
                        ([], "--out BAG, --dataset NPZ"), (["--cfg", str(tmp_path / "no.cfg")], "no.cfg")):
        out = [] if not args or args[0] != "--cfg" and args[0] != "--subjects" else ["--out", str(tmp_path / "b")]
        result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", *out, *args],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result.stderr
        assert cause in result.stderr and "Traceback" not in result.stderr, result.stderr


def test_launcher_pins_processes_to_their_cpus(tmp_path):
    """Each process starts on the CPUs the launcher was given for it (its threads inherit them)."""
    import os
    import sys

    from radarpose_ros.graph.demo import PIPELINE, affinity_map, demo_specs
    from radarpose_ros.graph.launcher import ProcessSpec, parse_cpus

    cpus = sorted(os.sched_getaffinity(0))
    probe = "import os, sys, threading; t = threading.Thread(target=lambda: None); t.start(); " \
            "open(sys.argv[1], 'w').write(','.join(map(str, sorted(os.sched_getaffinity(0)))))"
    specs = [ProcessSpec(f"p{k}", [sys.executable, "-c", probe, str(tmp_path / f"p{k}")]) for k in range(2)]
    launcher = Launcher(specs, log=lambda _: None, affinity={"p0": frozenset(cpus[-1:])})
    launcher.start()
    for process in launcher.processes.values():
        process.wait(timeout=30)
    assert (tmp_path / "p0").read_text() == str(cpus[-1])
    assert (tmp_path / "p1").read_text() == ",".join(map(str, cpus))  # not pinned: where the launcher may run
    with pytest.raises(ValueError, match="which the graph does not run"):
        Launcher(specs, affinity={"nobody": frozenset(cpus[:1])})
    with pytest.raises(ValueError, match="not available here"):
        parse_cpus(str(max(cpus) + 1))
    with pytest.raises(ValueError, match="not a CPU list"):
        parse_cpus("one")
    assert parse_cpus(f"{cpus[0]}-{cpus[-1]}") == frozenset(cpus)
    demo = demo_specs()
    pinned = affinity_map(demo, frozenset(cpus[-1:]), frozenset(cpus[:1]))
    assert {name for name, c in pinned.items() if c == frozenset(cpus[-1:])} >= set(PIPELINE)
    assert pinned["fake_dca1000"] == frozenset(cpus[:1])


def test_a_mistyped_parameter_is_warned_about():
    """`-p cfar_pfaa:=...` (a typo of cfar_pfa) used to be ignored without a word."""
    process = subprocess.Popen(node_command("radarpose_ros.nodes.range_doppler", "-p", "cfar_pfaa:=0.001"),
                               stderr=subprocess.PIPE, text=True)
    time.sleep(6)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=20)
    assert process.returncode == 0, stderr
    assert "cfar_pfaa given but not this node's (a typo?)" in stderr


def test_inspect_says_what_a_cfg_typo_means_and_a_dataset_folder_is_refused(tmp_path):
    """A .cfg with `lvdsStreamCgf` (a typo: a real radar would stream nothing) passed `inspect` in silence;
    `simulate --dataset DIR` reported a path it did not write (NumPy wrote DIR.npz)."""
    import sys

    from conftest import REPO

    typo = tmp_path / "typo.cfg"
    typo.write_text((REPO / "config" / "awr1843_pose.cfg").read_text().replace("lvdsStreamCfg", "lvdsStreamCgf"))
    cli = [sys.executable, "-m", "radarpose_ros.cli"]
    result = subprocess.run(cli + ["inspect", str(typo)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    assert "unknown command 'lvdsStreamCgf' ignored" in result.stderr
    assert "does not stream ADC data" in result.stderr
    folder = tmp_path / "out"
    folder.mkdir()
    result = subprocess.run(cli + ["simulate", "--dataset", str(folder), "--duration", "0.5", "--no-progress"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "is a folder" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out.npz").exists()
    result = subprocess.run(cli + ["simulate", "--dataset", str(tmp_path / "named"), "--duration", "0.5",
                                   "--no-progress"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and f"to {tmp_path / 'named.npz'}" in result.stdout
    assert (tmp_path / "named.npz").exists()


def _cli(*args: str) -> subprocess.CompletedProcess:
    import sys

    return subprocess.run([sys.executable, "-m", "radarpose_ros.cli", *args], capture_output=True, text=True,
                          timeout=60)


def test_plain_mistakes_are_one_line_naming_the_cause(tmp_path):
    """Each is exit 2, one line on stderr, no traceback, and the line names what is wrong."""
    import numpy as np

    np.savez(tmp_path / "keys.npz", a=np.zeros(3))
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "noise.npz").write_bytes(np.random.default_rng(0).bytes(2000))
    np.savez(tmp_path / "short.npz", features=np.zeros((3, 3, 32, 32), np.float32), joints=np.zeros((2, 13, 3)),
             valid=np.ones((3, 13), bool), groups=np.zeros(3, int), stamps_ns=np.zeros(3, int),
             labels=np.array(["a"] * 3), channels=np.array(["count", "intensity", "velocity"]))
    (tmp_path / "a_file").write_text("")
    out = str(tmp_path / "m.onnx")
    cases = [
        (["train", "--dataset", str(tmp_path / "keys.npz"), "--out", out], "not a radarpose dataset: no features"),
        (["train", "--dataset", str(tmp_path / "empty.npz"), "--out", out], "not a readable .npz"),
        (["train", "--dataset", str(tmp_path / "noise.npz"), "--out", out], "neither a zip archive nor NumPy data"),
        (["train", "--dataset", str(tmp_path / "short.npz"), "--out", out], "do not fit together"),
        (["train", "--dataset", str(tmp_path / "short.npz"), "--out", str(tmp_path / "a_file" / "m.onnx")],
         "--out"),
        (["simulate", "--out", str(tmp_path / "b"), "--motion", str(tmp_path / "noise.npz")],
         "neither a zip archive nor NumPy data"),
        (["simulate", "--out", str(tmp_path / "b"), "--crossing"], "--crossing needs --motion"),
        (["import-hdf5", "--h5", str(tmp_path / "x.h5"), "--tx-order", "a,b", "--out", str(tmp_path / "h")],
         "--tx-order"),
        (["fake-dca", "--reorder", "-5"], "--reorder must be 0 or more"),
        (["fake-dca", "--data-port", "70000"], "--data-port must be a UDP port"),
        (["fake-dca", "--loss", "nan"], "--loss is a probability"),
        (["evaluate", str(tmp_path / "b"), "--people", "maybe"], "--people"),
        # Outputs under a file (as root, a read-only folder cannot be shown: root writes anyway).
        (["simulate", "--out", str(tmp_path / "a_file" / "x"), "--duration", "0.2"], "--out"),
        (["record", "/radar/points", "--out", str(tmp_path / "a_file" / "x"), "--duration", "1"], "--out"),
        (["import-mars", "--radar", "r.csv", "--kinect", "k.csv", "--out", str(tmp_path / "a_file" / "x")], "--out"),
        (["evaluate", str(REPO / "bags" / "mars_subject4_validate"), "--json", str(tmp_path / "a_file" / "x.json")],
         "--json"),
        (["repair", str(REPO / "bags" / "mars_subject4_validate"), "--out", str(tmp_path / "a_file" / "r")], "--out"),
    ]
    for args, cause in cases:
        result = _cli(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert cause in result.stderr and "Traceback" not in result.stderr, (args, result.stderr)
        assert "allow_pickle" not in result.stderr  # NumPy's advice to load a stranger's file as a pickle


@pytest.mark.parametrize("address", ["abc", "::1", "192.168.33"])
def test_the_ingest_node_refuses_an_address_that_is_not_ipv4(address):
    result = subprocess.run(node_command("radarpose_ros.nodes.dca1000_ingest", "-p", f"dca_ip:={address}",
                                         "-p", "host_ip:=127.0.0.1"), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"parameter 'dca_ip': '{address}' is not an IPv4 address" in result.stderr, result.stderr


STUCK_CLEANUP = """
import sys, time
from rclpy.node import Node
from radarpose_ros.ros import spin

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_cleanup")
        self.create_timer(0.05, lambda: None)

    def close(self):
        print("closed", flush=True)  # what a node holds goes out before the cleanup that may hang

    def destroy_node(self):
        while True:  # as the middleware's cleanup was seen to spin in an orphaned node
            pass

spin.CLEANUP_LIMIT_S = 1
started = time.monotonic()
sys.exit(spin.run_nodes([Stuck], stop_when=lambda: time.monotonic() - started > 0.5))
"""


def test_a_node_whose_cleanup_hangs_still_ends():
    """A node process whose shutdown never finishes (rclpy's destroy spinning with the GIL held, seen in a
    node orphaned by a killed launcher) is ended by the kernel after spin.CLEANUP_LIMIT_S, instead of
    running on at a full core; its close() has run before, and before the end every thread's stack is
    printed, so that the log says where the cleanup hung."""
    import sys

    started = time.monotonic()
    result = subprocess.run([sys.executable, "-c", STUCK_CLEANUP], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert result.returncode == -signal.SIGALRM, result.stderr[-2000:]
    assert "closed" in result.stdout
    assert "most recent call first" in result.stderr and "in destroy_node" in result.stderr, result.stderr[-2000:]
    assert time.monotonic() - started < 30
