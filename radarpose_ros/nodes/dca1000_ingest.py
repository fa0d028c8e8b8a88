"""dca1000_ingest: the DCA1000EVM's UDP stream -> radarpose_msgs/RadarFrame on /radar/adc.

Wiring only: the protocol, frame assembly and radar configuration live in
radarpose_ros.core. UDP is received on a thread of its own (many datagrams per
system call, gathered while a frame is arriving: core.dca1000.receiver), so the
executor is never blocked; frames are published from that thread (rclpy
publishers are thread-safe). Packets from any address other than ``dca_ip``
are counted and ignored, as are malformed ones.
"""
from __future__ import annotations

import threading
import time
import traceback

from radarpose_msgs.msg import RadarFrame
from rclpy.node import Node

from radarpose_ros.core.dca1000.assembler import AssembledFrame, FrameAssembler
from radarpose_ros.core.dca1000.client import Dca1000Client
from radarpose_ros.core.dca1000.protocol import CONFIG_PORT, DATA_PORT, MAX_PAYLOAD_BYTES, DcaError
from radarpose_ros.core.dca1000.receiver import StreamReceiver, is_ipv4, kernel_udp_drops, open_data_socket
from radarpose_ros.core.dca1000.udp_batch import ipv4_word, name_this_thread
from radarpose_ros.core.radar.config import IqOrder, load_cfg
from radarpose_ros.paths import DEFAULT_RADAR_CFG, config_path
from radarpose_ros.ros import diagnostics
from radarpose_ros.ros.conversions import RadarFrameBuilder
from radarpose_ros.ros.params import ParameterError, ParameterSet
from radarpose_ros.ros.qos import SENSOR_QOS
from radarpose_ros.ros.spin import NodeStartError, run_nodes
from radarpose_ros.topics import Topic


class Dca1000IngestNode(Node):
    def __init__(self, **kwargs):
        super().__init__("dca1000_ingest", **kwargs)
        p = ParameterSet(self)
        cfg_path = p.declare("radar_cfg", "", "mmWave SDK .cfg the radar runs (empty: the package's "
                                              "config/awr1843_pose.cfg)") or str(config_path(DEFAULT_RADAR_CFG))
        self._host_ip = p.declare("host_ip", "192.168.33.30", "local address to receive on (the host's DCA1000 NIC)")
        self._dca_ip = p.declare("dca_ip", "192.168.33.180", "the DCA1000's address; data from others is ignored")
        for name, value in (("host_ip", self._host_ip), ("dca_ip", self._dca_ip)):
            if not is_ipv4(value):
                raise ParameterError(f"parameter '{name}': {value!r} is not an IPv4 address such as 192.168.33.30 "
                                     "(the DCA1000 speaks IPv4 only)")
        data_port = p.declare("data_port", DATA_PORT, "UDP port of the ADC data stream", range=(1, 65535))
        config_port = p.declare("config_port", CONFIG_PORT, "UDP port of the DCA1000 command protocol",
                                range=(1, 65535))
        configure_dca = p.declare("configure_dca", True, "configure the DCA1000 and start recording at start; "
                                                         "false = only listen")
        uart_port = p.declare("uart_port", "", "AWR1843 CLI serial port ('' = do not configure the radar)")
        uart_baud = p.declare("uart_baud", 115200, "CLI serial baud rate", range=(1200, 3_000_000))
        self._policy = p.declare("incomplete_policy", "publish",
                                 "frames with lost packets: 'publish' them flagged or 'drop' them",
                                 choices=("publish", "drop"))
        self._frame_id = p.declare("frame_id", "radar_link", "frame_id of the published frames")
        iq_order = p.declare("iq_order", "auto", "LVDS I/Q order: 'auto' (from adcbufCfg), 'I_FIRST' or 'Q_FIRST'",
                             choices=("auto", "I_FIRST", "Q_FIRST"))
        receive_buffer = p.declare("receive_buffer_bytes", 8 << 20, "UDP receive buffer to ask the kernel for",
                                   range=(65536, 1 << 30))
        max_open = p.declare("max_open_frames", 4, "frames assembled at once (memory bound)", range=(2, 64))
        reorder_packets = p.declare("reorder_window_packets", 64,
                                    "packets a frame waits for reordered data before it is released incomplete",
                                    range=(0, 100000))
        stale_s = p.declare("stale_timeout_s", 0.5, "release open frames when the stream is quiet this long",
                            range=(0.01, 60.0))
        dca_timeout = p.declare("dca_timeout_s", 1.0, "seconds to wait for each DCA1000 command response",
                                range=(0.01, 30.0))
        connect_wait = p.declare("dca_connect_wait_s", 5.0, "seconds to keep trying to reach a DCA1000 that does "
                                                            "not answer yet (booting, or started after this node)",
                                 range=(0.0, 600.0))
        gather = p.declare("gather_packets", True, "while most of a frame is still missing, sleep part of the time "
                                                   "the rest needs (fewer wake-ups; no added latency)")
        packet_delay = p.declare("packet_delay_us", 25.0, "DCA1000 inter-packet delay", range=(0.0, 500.0))
        max_jump = p.declare("max_jump_frames", 64, "a byte count more than this many frames ahead of the stream "
                                                    "is held until packets that continue it confirm a jump",
                             range=(1, 1_000_000))
        confirm = p.declare("confirm_packets", 8, "packets that continue one another to confirm a jump or a restart "
                                                  "(else they are garbage: implausible_packets)", range=(1, 1000))

        self._config = load_cfg(cfg_path, iq_order=None if iq_order == "auto" else IqOrder[iq_order],
                                log=self.get_logger().info)
        self._assembler = FrameAssembler(self._config.bytes_per_frame, max_open_frames=max_open,
                                         reorder_window_bytes=reorder_packets * MAX_PAYLOAD_BYTES,
                                         max_jump_frames=max_jump, confirm_packets=confirm)
        self._implausible_reported = 0
        self._publisher = self.create_publisher(RadarFrame, Topic.ADC, SENSOR_QOS)
        self._builder = RadarFrameBuilder(self._config, self._frame_id)
        # Frames go out serialised, their bytes copied once on the way; as messages only should the
        # middleware serialise differently (not expected of a CDR one).
        self._make_frame = self._builder.serialize
        if self._builder.serialisation_problem:
            self._make_frame = self._builder.build
            self.get_logger().warning(f"publishing RadarFrames as messages: {self._builder.serialisation_problem}")

        self.kernel_drops: int | None = None  # read on the receive thread: no file I/O on the executor
        self.receive_failure: str | None = None  # why the receive thread stopped, if it did
        self.published_frames = 0
        self.dropped_frames = 0
        self._rate_window: list[tuple[float, int, int]] = [(time.monotonic(), 0, 0)]

        try:
            self._socket, granted = open_data_socket(self._host_ip, data_port, receive_buffer)
        except OSError as error:
            raise NodeStartError(f"cannot receive on {self._host_ip}:{data_port}: {error.strerror} "
                                 "(set host_ip to an address of this machine, or free the port)") from None
        self.receive_buffer_bytes = granted
        if granted < receive_buffer:
            self.get_logger().warning(
                f"the kernel capped the UDP receive buffer at {granted} bytes (asked {receive_buffer}); "
                f"raise net.core.rmem_max (sysctl -w net.core.rmem_max={receive_buffer}) to avoid drops")
        self._receiver = StreamReceiver(self._socket, ipv4_word(self._dca_ip), self._assembler, gather=gather,
                                        stale_timeout_s=stale_s)

        self._dca: Dca1000Client | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, name="dca1000-receive", daemon=True)
        self._thread.start()
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, "dca1000 stream", self._status,
                                                             hardware_id=f"DCA1000 {self._dca_ip}")
        if configure_dca:
            self._start_dca(config_port, dca_timeout, packet_delay, connect_wait)
        if uart_port:
            self._configure_radar(uart_port, uart_baud, cfg_path)
        self.get_logger().info(
            f"receiving {self._config.bytes_per_frame} bytes/frame on {self._host_ip}:{data_port} from "
            f"{self._dca_ip} ({cfg_path}); incomplete frames: {self._policy}")

    # -- start and stop -------------------------------------------------

    def _start_dca(self, config_port: int, timeout_s: float, packet_delay_us: float, connect_wait_s: float) -> None:
        try:
            self._dca = Dca1000Client(self._host_ip, self._dca_ip, config_port, timeout_s)
            major, minor = self._dca.start_raw_capture(packet_delay_us, connect_wait_s, self.get_logger().warning)
        except DcaError as error:
            self.close()
            raise NodeStartError(f"DCA1000 configuration failed: {error}") from None
        self.get_logger().info(f"DCA1000 FPGA {major}.{minor} configured (2-lane 16-bit raw) and recording")

    def _configure_radar(self, port: str, baud: int, cfg_path: str) -> None:
        from radarpose_ros.core.radar.mmwave_cli import MmwaveCliError, configure_radar

        try:
            configure_radar(port, cfg_path, baud=baud, log=self.get_logger().info)
        except MmwaveCliError as error:
            self.close()
            raise NodeStartError(f"AWR1843 configuration failed: {error}") from None

    def close(self) -> None:
        """Stop receiving, stop the DCA1000 recording, release what is still assembling."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(2.0)
        if self._dca is not None:
            try:
                self._dca.stop_capture()
            except DcaError as error:
                self.get_logger().warning(f"RECORD_STOP failed: {error}")
            self._dca.close()
        for frame in self._assembler.flush():
            self._publish(frame)
        self._socket.close()

    # -- receive thread -------------------------------------------------

    def _receive(self) -> None:
        name_this_thread("dca1000-recv")
        try:
            self._receive_until_stopped()
        except Exception as error:  # noqa: BLE001 (said once, loudly, instead of falling silent)
            if self._stop.is_set():
                return  # the socket was closed under the receive call at shutdown
            self.receive_failure = f"{type(error).__name__}: {error}"
            self.get_logger().error(f"the receive thread stopped, nothing more will be published: "
                                    f"{self.receive_failure}\n{traceback.format_exc()}")

    def _receive_until_stopped(self) -> None:
        receiver = self._receiver
        next_drops_read = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_drops_read:
                self.kernel_drops = kernel_udp_drops(self._socket)
                next_drops_read = time.monotonic() + 1.0
            for frame in receiver.receive(timeout_s=0.1):
                self._publish(frame)

    def _publish(self, frame: AssembledFrame) -> None:
        if not frame.complete and self._policy == "drop":
            self.dropped_frames += 1
            return
        self._publisher.publish(self._make_frame(frame.data, frame.frame_number, frame.lost_bytes,
                                                 int(frame.first_arrival_s * 1e9), int(frame.last_arrival_s * 1e9)))
        self.published_frames += 1

    # -- diagnostics ----------------------------------------------------

    def _status(self):
        s = self._assembler.stats
        now = time.monotonic()
        self._rate_window.append((now, s.packets, s.complete_frames + s.incomplete_frames))
        self._rate_window = self._rate_window[-6:]
        t0, p0, f0 = self._rate_window[0]
        elapsed = max(now - t0, 1e-9)
        values = {
            "packets_per_s": (s.packets - p0) / elapsed,
            "frames_per_s": (s.complete_frames + s.incomplete_frames - f0) / elapsed,
            "packets": s.packets,
            "published_frames": self.published_frames,
            "complete_frames": s.complete_frames,
            "incomplete_frames": s.incomplete_frames,
            "dropped_incomplete_frames": self.dropped_frames,
            "missing_frames": s.missing_frames,
            "lost_bytes": s.lost_bytes,
            "out_of_order_packets": s.out_of_order_packets,
            "duplicate_packets": s.duplicate_packets,
            "late_packets": s.late_packets,
            "stream_restarts": s.restarts,
            "stream_jumps": s.stream_jumps,
            "implausible_packets": s.implausible_packets,
            "foreign_packets": self._receiver.foreign_packets,
            "invalid_packets": self._receiver.invalid_packets,
            "receive_wakeups": self._receiver.wakeups,
            "kernel_drops": self.kernel_drops,
            "receive_buffer_bytes": self.receive_buffer_bytes,
        }
        if self.receive_failure:
            return diagnostics.ERROR, f"receive thread stopped: {self.receive_failure}", values
        fresh_garbage = s.implausible_packets - self._implausible_reported
        self._implausible_reported = s.implausible_packets
        if fresh_garbage:
            return diagnostics.WARN, (f"{fresh_garbage} packets from the card's address with byte counts far from "
                                      "the stream were dropped"), values
        if s.packets == 0:
            return diagnostics.WARN, f"no data from {self._dca_ip} yet", values
        if now - t0 > 0 and values["packets_per_s"] == 0:
            return diagnostics.WARN, "stream stopped", values
        if s.incomplete_frames or s.missing_frames:
            return diagnostics.WARN, "receiving, with loss", values
        return diagnostics.OK, "receiving", values


def main(args=None) -> int:
    return run_nodes([Dca1000IngestNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
