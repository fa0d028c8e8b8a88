"""dca1000_ingest over real UDP on loopback, fed by the fake DCA1000 in its own process.

The fake card binds 127.0.0.2 (the node's dca_ip); the node receives on
127.0.0.1. Every received RadarFrame is compared byte for byte with what the
fake card's ledger says it sent.
"""
from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from conftest import REPO, node_command
from diagnostic_msgs.msg import DiagnosticArray
from radarpose_msgs.msg import RadarFrame
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until

from radarpose_ros.core.dca1000.fake_card import delivered_mask
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.radar.test_pattern import pattern_frame_source
from radarpose_ros.core.timesync import stamp_ns, time_ns
from radarpose_ros.ros.conversions import array_from_radar_frame
from radarpose_ros.ros.qos import RECORDER_QOS

FAKE_IP, HOST_IP = "127.0.0.2", "127.0.0.1"


def free_port(ip: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((ip, 0))
        return probe.getsockname()[1]


class Graph:
    """A listener node in the test process plus the processes under test."""

    def __init__(self, context):
        self.node = rclpy.create_node("ingest_listener", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.frames: list[RadarFrame] = []
        self.diagnostics: dict[str, str] = {}
        # Best effort as the publisher, but a deep queue: the test counts what the node sends, and a
        # busy test process must not drop frames of its own (SENSOR_QOS keeps 5).
        self._frames = self.node.create_subscription(RadarFrame, "/radar/adc", self.frames.append, RECORDER_QOS)
        self._diagnostics = self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.processes: list[subprocess.Popen] = []

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("dca1000_ingest"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}
                self.diagnostics["_message"] = status.message

    def start(self, command: list[str]) -> subprocess.Popen:
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.processes.append(process)
        return process

    def wait_for_node(self, timeout_s: float = 20.0) -> None:
        """Wait until our subscriptions are matched with the node's /radar/adc and /diagnostics publishers.

        Discovery can take a few seconds (a missed initial announcement waits for
        the next periodic one); frames published before the match are not ours to
        see. Matched, not only discovered: the graph can list a publisher a moment
        before its data reaches us.
        """
        assert self.spin_until(lambda: self._frames.get_publisher_count() > 0
                               and self._diagnostics.get_publisher_count() > 0, timeout_s), \
            "the node's /radar/adc publisher was not discovered"

    def spin_until(self, done, timeout_s: float) -> bool:
        return spin_until(self.executor, done, timeout_s)

    def close(self) -> None:
        for process in self.processes:
            if process.poll() is None:
                process.send_signal(2)
        for process in self.processes:
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
        self.node.destroy_node()


@pytest.fixture
def graph(ros_context):
    g = Graph(ros_context)
    yield g
    g.close()


def ingest_command(data_port: int, config_port: int, *extra: str) -> list[str]:
    return node_command("radarpose_ros.nodes.dca1000_ingest", "-p", f"host_ip:={HOST_IP}", "-p",
                        f"dca_ip:={FAKE_IP}", "-p", f"data_port:={data_port}", "-p", f"config_port:={config_port}",
                        *extra)


def fake_command(data_port: int, config_port: int, frames: int, ledger, *extra: str) -> list[str]:
    return [sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", HOST_IP, "--bind-ip", FAKE_IP,
            "--data-port", str(data_port), "--config-port", str(config_port), "--frames", str(frames),
            "--ledger", str(ledger), *extra]


@pytest.mark.parametrize("loss", [0.01, 0.05, 0.20])
def test_lossy_stream_frames_are_exact(graph, tmp_path, study_cfg_path, loss):
    frames_sent = 45
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    ledger = tmp_path / "ledger.json"
    node = graph.start(ingest_command(data_port, config_port, "-p", "configure_dca:=false"))
    graph.wait_for_node()
    fake = graph.start(fake_command(data_port, config_port, frames_sent, ledger, "--autostart", "--loss", str(loss),
                                    "--reorder", "12", "--duplicate", "0.03", "--seed", str(int(loss * 100))))
    assert graph.spin_until(lambda: fake.poll() is not None, 60.0), "fake DCA1000 did not finish"
    assert fake.returncode == 0, fake.stderr.read()
    assert node.poll() is None, node.stderr.read()
    # The node releases the last frame when the stream has been quiet for stale_timeout_s.
    graph.spin_until(lambda: graph.frames and graph.frames[-1].frame_number >= frames_sent - 1, 5.0)

    config = load_cfg(study_cfg_path)
    frame_bytes = config.bytes_per_frame
    sent = json.loads(ledger.read_text())
    delivered = delivered_mask(sent["packets"], frames_sent * frame_bytes)
    source = pattern_frame_source(config, 2.0)
    assert len(graph.frames) >= 0.75 * frames_sent, \
        f"only {len(graph.frames)} of {frames_sent} frames arrived; node diagnostics: {graph.diagnostics}"
    for msg in graph.frames:
        k = msg.frame_number
        mask = delivered[k * frame_bytes:(k + 1) * frame_bytes]
        expected = np.where(mask, np.frombuffer(source(k), dtype=np.uint8), 0)
        got = array_from_radar_frame(msg).view(np.uint8)
        np.testing.assert_array_equal(got, expected, err_msg=f"frame {k} misaligned")
        assert msg.lost_bytes == int((~mask).sum()), f"frame {k} lost-byte count"
        assert msg.complete == (msg.lost_bytes == 0)
        # The fake card spreads a frame over the active frame time: its last packet came after its first.
        first, last = stamp_ns(msg.header), time_ns(msg.last_packet_stamp)
        assert first <= last < first + 10**9, f"frame {k}: last packet {last}, first {first}"
    assert any(not m.complete for m in graph.frames)
    graph.spin_until(lambda: int(graph.diagnostics.get("duplicate_packets", 0)) > 0, 3.0)
    assert int(graph.diagnostics["lost_bytes"]) > 0
    assert int(graph.diagnostics["out_of_order_packets"]) > 0


def test_node_configures_the_card_and_stops_it(graph, tmp_path):
    """configure_dca:=true: connect, version, FPGA and packet config, record start; record stop at shutdown.
    The node starts before the card listens (a card that boots after the host): it says so once and keeps
    trying to connect (dca_connect_wait_s) until the card answers."""
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    node = graph.start(ingest_command(data_port, config_port, "-p", "dca_connect_wait_s:=30.0"))
    time.sleep(2.0)  # the node is trying to reach a card that is not there yet
    assert node.poll() is None
    fake = graph.start(fake_command(data_port, config_port, 300, tmp_path / "l.json", "--print-commands"))
    assert graph.spin_until(lambda: len(graph.frames) >= 5, 30.0), node.stderr.read() if node.poll() else ""
    node.send_signal(2)
    assert node.wait(15) == 0
    fake.send_signal(2)
    out, _ = fake.communicate(timeout=15)
    # SYSTEM_CONNECT (0x09) once or more (attempts queued while the card started), then the rest once.
    assert re.search(r"commands: (0x09 )+0x0E 0x03 0x0B 0x05 0x06$", out.strip()), out
    log = node.stderr.read()
    assert log.count("trying again for up to 30 s") == 1 and "SYSTEM_CONNECT" in log, log

def test_drop_policy_publishes_only_complete_frames(graph, tmp_path):
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    graph.start(ingest_command(data_port, config_port, "-p", "configure_dca:=false", "-p", "incomplete_policy:=drop"))
    graph.wait_for_node()
    fake = graph.start(fake_command(data_port, config_port, 30, tmp_path / "l.json", "--autostart", "--loss", "0.01",
                                    "--seed", "3"))
    assert graph.spin_until(lambda: fake.poll() is not None, 60.0)
    graph.spin_until(lambda: int(graph.diagnostics.get("dropped_incomplete_frames", 0)) > 0, 5.0)
    assert graph.frames and all(m.complete for m in graph.frames)
    assert int(graph.diagnostics["dropped_incomplete_frames"]) > 0


def test_foreign_truncated_and_garbage_packets_are_counted_and_ignored(graph, tmp_path):
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    graph.start(ingest_command(data_port, config_port, "-p", "configure_dca:=false"))
    graph.wait_for_node()
    fake = graph.start(fake_command(data_port, config_port, 40, tmp_path / "l.json", "--autostart"))
    assert graph.spin_until(lambda: len(graph.frames) >= 3, 30.0)
    rng = np.random.default_rng(0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as spoof:
        stranger.bind(("127.0.0.3", 0))
        spoof.bind((FAKE_IP, 0))  # the right address, broken packets
        for _ in range(500):
            stranger.sendto(rng.bytes(int(rng.integers(1, 1466))), (HOST_IP, data_port))
        for size in (1, 4, 10, 1467, 1500):
            spoof.sendto(rng.bytes(size), (HOST_IP, data_port))
    assert graph.spin_until(lambda: fake.poll() is not None, 60.0)
    graph.spin_until(lambda: int(graph.diagnostics.get("foreign_packets", 0)) >= 500, 5.0)
    assert int(graph.diagnostics["foreign_packets"]) == 500
    assert int(graph.diagnostics["invalid_packets"]) == 5
    # Nothing reached a frame: every frame is complete and exact.
    config = load_cfg(REPO / "config" / "awr1843_pose.cfg")
    source = pattern_frame_source(config, 2.0)
    for msg in graph.frames:
        assert msg.complete
        assert array_from_radar_frame(msg).tobytes() == source(msg.frame_number)
    assert graph.processes[0].poll() is None, "the node died"


def test_unreachable_dca_is_one_clear_error(tmp_path):
    result = subprocess.run(
        node_command("radarpose_ros.nodes.dca1000_ingest", "-p", f"host_ip:={HOST_IP}", "-p", "dca_ip:=127.0.0.9",
                     "-p", f"data_port:={free_port(HOST_IP)}", "-p", f"config_port:={free_port(HOST_IP)}",
                     "-p", "dca_timeout_s:=0.3", "-p", "dca_connect_wait_s:=1.0"),
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "[FATAL] DCA1000 configuration failed: DCA1000 at 127.0.0.9" in result.stderr
    assert result.stderr.count("trying again for up to 1 s") == 1
    assert "SYSTEM_CONNECT" in result.stderr and "Traceback" not in result.stderr


def test_unbindable_host_address_is_one_clear_error():
    result = subprocess.run(node_command("radarpose_ros.nodes.dca1000_ingest", "-p", "host_ip:=192.0.2.55",
                                         "-p", "configure_dca:=false"),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "cannot receive on 192.0.2.55:4098" in result.stderr and "Traceback" not in result.stderr


def test_bursts_a_silent_card_and_a_stream_restart(graph, tmp_path):
    """Bursts of 25 lost packets, the card silent for 2 s at frame 15 (diagnostics say so), a restart of its
    byte count at frame 30: every frame still exact, loss counted, the node running throughout."""
    frames_sent, restart_at = 50, 30
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    ledger = tmp_path / "ledger.json"
    node = graph.start(ingest_command(data_port, config_port, "-p", "configure_dca:=false"))
    graph.wait_for_node()
    fake = graph.start(fake_command(data_port, config_port, frames_sent, ledger, "--autostart", "--burst-probability",
                                    "0.004", "--burst-packets", "25", "--pause-at", "15", "--pause-s", "2.0",
                                    "--restart-at", str(restart_at), "--seed", "9"))
    assert graph.spin_until(lambda: graph.diagnostics.get("_message") == "stream stopped", 30.0), graph.diagnostics
    assert graph.spin_until(lambda: fake.poll() is not None, 60.0), "fake DCA1000 did not finish"
    assert fake.returncode == 0, fake.stderr.read()
    graph.spin_until(lambda: int(graph.diagnostics.get("stream_restarts", 0)) >= 1 and graph.frames
                     and graph.frames[-1].frame_number >= frames_sent - restart_at - 1, 5.0)
    assert node.poll() is None, node.stderr.read()
    assert int(graph.diagnostics["stream_restarts"]) == 1

    config = load_cfg(REPO / "config" / "awr1843_pose.cfg")
    frame_bytes = config.bytes_per_frame
    sent = json.loads(ledger.read_text())["packets"]
    source = pattern_frame_source(config, 2.0)
    drop = next(i for i in range(1, len(graph.frames)) if graph.frames[i].frame_number < graph.frames[i - 1].frame_number)
    streams = ((graph.frames[:drop], 0, 0), (graph.frames[drop:], 1, restart_at))
    for messages, stream, first_source_frame in streams:
        delivered = delivered_mask(sent, frames_sent * frame_bytes, stream=stream)
        for msg in messages:
            k = msg.frame_number
            mask = delivered[k * frame_bytes:(k + 1) * frame_bytes]
            expected = np.where(mask, np.frombuffer(source(first_source_frame + k), dtype=np.uint8), 0)
            np.testing.assert_array_equal(array_from_radar_frame(msg).view(np.uint8), expected,
                                          err_msg=f"stream {stream} frame {k} misaligned")
            assert msg.lost_bytes == int((~mask).sum())
    assert any(not m.complete for m in graph.frames), "no burst hit a frame"
    assert len(graph.frames) >= 0.8 * frames_sent


def test_the_downstream_chain_keeps_producing_under_loss(graph, tmp_path):
    """5 % loss with reordering: range_doppler and mvdr_pointcloud process every (zero-filled) frame."""
    from sensor_msgs.msg import PointCloud2

    clouds: list = []
    points = graph.node.create_subscription(PointCloud2, "/radar/points", clouds.append, RECORDER_QOS)
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    graph.start(ingest_command(data_port, config_port, "-p", "configure_dca:=false"))
    graph.start(node_command("radarpose_ros.nodes.range_doppler"))
    graph.start(node_command("radarpose_ros.nodes.mvdr_pointcloud"))
    graph.wait_for_node()
    assert graph.spin_until(lambda: points.get_publisher_count() > 0, 20.0)
    time.sleep(1.0)
    fake = graph.start(fake_command(data_port, config_port, 90, tmp_path / "l.json", "--autostart", "--loss", "0.05",
                                    "--reorder", "8", "--seed", "4"))
    assert graph.spin_until(lambda: fake.poll() is not None, 60.0)
    graph.spin_until(lambda: len(clouds) >= len(graph.frames) - 1 and graph.frames
                     and graph.frames[-1].frame_number >= 89, 10.0)
    incomplete = sum(not m.complete for m in graph.frames)
    assert incomplete > 10, "the loss should have hit many frames"
    # Best effort between processes: a loaded machine may drop a sample here and there, nothing more.
    assert len(clouds) >= 0.85 * len(graph.frames) and len(graph.frames) >= 80
    # Clouds of the damaged frames, too (a cloud carries its frame's stamp).
    damaged = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in graph.frames if not m.complete}
    assert sum((c.header.stamp.sec, c.header.stamp.nanosec) in damaged for c in clouds) >= 0.8 * len(damaged)
    assert all(p.poll() is None for p in graph.processes[:3]), "a node died"


def test_a_failing_receive_thread_is_one_clear_error(ros_context):
    """Should the receive path ever raise (a bug, not bad input: bad datagrams are counted), the node
    says so in its log and in /diagnostics as an ERROR naming the cause, instead of falling silent."""
    from rclpy.parameter import Parameter

    from radarpose_ros.nodes.dca1000_ingest import Dca1000IngestNode
    from radarpose_ros.ros import diagnostics

    node = Dca1000IngestNode(context=ros_context, parameter_overrides=[
        Parameter("host_ip", value=HOST_IP), Parameter("dca_ip", value=FAKE_IP),
        Parameter("data_port", value=free_port(HOST_IP)), Parameter("configure_dca", value=False)])
    try:
        level, message, _ = node._status()
        assert level == diagnostics.WARN and "no data" in message

        def broken(timeout_s):
            raise RuntimeError("frame assembly went wrong")

        node._receiver.receive = broken
        deadline = time.monotonic() + 5.0
        while node.receive_failure is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert node.receive_failure == "RuntimeError: frame assembly went wrong"
        level, message, _ = node._status()
        assert level == diagnostics.ERROR and message == "receive thread stopped: " + node.receive_failure
    finally:
        node.close()
        node.destroy_node()


def test_a_fake_card_counts_the_packets_its_network_stack_refuses(study_cfg_path):
    """Packets the fake card's sendto is refused (here: a broadcast address without SO_BROADCAST) are lost to
    the host; they are counted with the error, so that a loss in a test run says which side it was on."""
    from radarpose_ros.core.dca1000.fake_card import FakeDca1000

    config = load_cfg(study_cfg_path)
    fake = FakeDca1000(pattern_frame_source(config, 2.0, cycle=1), 0.05, host_ip="255.255.255.255", bind_ip="127.0.0.1",
                       config_port=0, max_frames=2, autostart=True, keep_ledger=False).start()
    try:
        assert fake.wait_finished(30)
    finally:
        fake.close()
    assert fake.packets_sent > 0 and fake.send_failures == fake.packets_sent, (fake.packets_sent, fake.send_failures)
    assert "denied" in fake.last_send_error.lower(), fake.last_send_error
