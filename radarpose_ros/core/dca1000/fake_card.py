"""A fake DCA1000EVM on UDP, for tests and the demo. No ROS import.

It answers the command protocol on its config port as the real card does
(status 0, READ_FPGA_VERSION = 0x0402 i.e. 2.8, an async RECORD_COMPLETED
status after RECORD_STOP) and, while recording, streams frames from a source
as data packets (u32 sequence, u48 byte count, at most 1456 bytes of payload)
at the frame rate, with injectable loss (independent and in bursts),
duplication, reordering, pauses and stream restarts. Every packet it really
sends is written to a ledger, so a test can tell exactly which bytes were
delivered.
"""
from __future__ import annotations

import dataclasses
import json
import socket
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from radarpose_ros.core.dca1000.protocol import (
    CONFIG_PORT,
    DATA_PORT,
    MAX_PAYLOAD_BYTES,
    AsyncStatus,
    Command,
    DcaProtocolError,
    decode_command,
    encode_data_packet,
    encode_response,
)

FrameSource = Callable[[int], bytes]


@dataclasses.dataclass
class Impairments:
    loss: float = 0.0  # probability that a packet is lost
    burst_probability: float = 0.0  # probability that a burst of loss starts at a packet
    burst_packets: int = 20  # packets lost in a burst
    duplicate: float = 0.0  # probability that a packet is sent twice
    reorder: int = 0  # packets are displaced by up to this many positions
    pause_at_frame: int | None = None  # stop sending before this frame ...
    pause_s: float = 0.0  # ... for this long, then go on where it stopped
    restart_at_frame: int | None = None  # restart the stream (sequence 1, byte count 0) at this frame
    seed: int = 0

    def any(self) -> bool:
        return bool(self.loss or self.burst_probability or self.duplicate or self.reorder)


class FakeDca1000:
    """Config server + data streamer; call ``start()``, then ``close()``.

    ``autostart`` streams without waiting for RECORD_START (for a node that
    only listens, ``configure_dca:=false``).
    """

    def __init__(self, source: FrameSource, frame_period_s: float, host_ip: str = "127.0.0.1",
                 host_data_port: int = DATA_PORT, bind_ip: str = "127.0.0.2", config_port: int = CONFIG_PORT,
                 impairments: Impairments | None = None, max_frames: int | None = None,
                 autostart: bool = False, fpga_version_status: int = 0x0402, data_source_port: int = 0,
                 keep_ledger: bool = True, frame_spread_s: float = 0.0):
        self.source = source
        # 0: a frame's packets leave in one burst; > 0: spread over this time, as the real card streams
        # while the radar chirps (the .cfg's active frame time), at most 80 % of the frame period.
        self.frame_spread_s = min(max(frame_spread_s, 0.0), 0.8 * frame_period_s)
        self.keep_ledger = keep_ledger  # off for long runs: the ledger holds a tuple per packet sent
        self.frame_period_s = frame_period_s
        self.host_data_address = (host_ip, host_data_port)
        self.impairments = impairments or Impairments()
        self.max_frames = max_frames
        self.fpga_version_status = fpga_version_status
        self.ledger: list[tuple[int, int, int]] = []  # (stream, byte_count, length) of every packet sent
        self.commands: list[int] = []
        self.frames_sent = 0
        self.packets_sent = 0
        self.send_failures = 0  # packets the host's stack refused (nobody listening, no buffer space): lost
        self.last_send_error = ""
        self._rng = np.random.default_rng(self.impairments.seed)
        self._config = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._config.bind((bind_ip, config_port))
        self._config.settimeout(0.1)
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._data.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
        self._data.bind((bind_ip, data_source_port))
        self._recording = threading.Event()
        self._stop = threading.Event()
        self._finished = threading.Event()
        self._last_commander: tuple[str, int] | None = None
        self._threads = [threading.Thread(target=self._serve_commands, name="fake-dca-config", daemon=True),
                         threading.Thread(target=self._stream, name="fake-dca-data", daemon=True)]
        if autostart:
            self._recording.set()

    @property
    def config_address(self) -> tuple[str, int]:
        return self._config.getsockname()

    def start(self) -> "FakeDca1000":
        for thread in self._threads:
            thread.start()
        return self

    def wait_finished(self, timeout_s: float | None = None) -> bool:
        """Wait until ``max_frames`` frames were sent."""
        return self._finished.wait(timeout_s)

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(2.0)
        self._config.close()
        self._data.close()

    def write_ledger(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps({"frames_sent": self.frames_sent, "packets": self.ledger}))

    # -- config port -----------------------------------------------------

    def _serve_commands(self) -> None:
        while not self._stop.is_set():
            try:
                data, sender = self._config.recvfrom(2048)
            except socket.timeout:
                continue
            except OSError:
                return
            try:
                code, _payload = decode_command(data)
            except DcaProtocolError:
                continue  # the real card ignores what it cannot parse
            self.commands.append(code)
            self._last_commander = sender
            status = 0
            if code == Command.READ_FPGA_VERSION:
                status = self.fpga_version_status
            elif code == Command.RECORD_START:
                self._recording.set()
            elif code == Command.RECORD_STOP:
                self._recording.clear()
            elif code not in Command._value2member_map_:
                status = 1
            self._config.sendto(encode_response(code, status), sender)
            if code == Command.RECORD_STOP:
                self._config.sendto(encode_response(Command.SYSTEM_ERROR_STATUS, AsyncStatus.RECORD_COMPLETED),
                                    sender)

    # -- data port -------------------------------------------------------

    def _stream(self) -> None:
        sequence, byte_count, stream, frame = 1, 0, 0, 0
        burst_left = 0
        next_time = None
        imp = self.impairments
        while not self._stop.is_set():
            if not self._recording.wait(0.1):
                next_time = None
                continue
            if self.max_frames is not None and frame >= self.max_frames:
                self._finished.set()
                self._stop.wait(0.1)
                continue
            now = time.monotonic()
            next_time = now if next_time is None else next_time
            if next_time > now:
                time.sleep(next_time - now)
            if imp.pause_at_frame is not None and frame == imp.pause_at_frame and imp.pause_s:
                time.sleep(imp.pause_s)
                next_time = time.monotonic()
            if imp.restart_at_frame is not None and frame == imp.restart_at_frame and stream == 0:
                sequence, byte_count, stream = 1, 0, 1
            payload = memoryview(self.source(frame))
            packets = []
            for offset in range(0, len(payload), MAX_PAYLOAD_BYTES):
                chunk = payload[offset:offset + MAX_PAYLOAD_BYTES]
                packet = (sequence, byte_count, chunk)
                sequence += 1
                byte_count += len(chunk)
                if burst_left:
                    burst_left -= 1
                    continue
                if imp.burst_probability and self._rng.random() < imp.burst_probability:
                    burst_left = imp.burst_packets - 1
                    continue
                if imp.loss and self._rng.random() < imp.loss:
                    continue
                packets.append(packet)
                if imp.duplicate and self._rng.random() < imp.duplicate:
                    packets.append(packet)
            if imp.reorder and packets:
                keys = np.arange(len(packets)) + self._rng.uniform(0, imp.reorder, size=len(packets))
                packets = [packets[i] for i in np.argsort(keys, kind="stable")]
            groups = _SPREAD_GROUPS if self.frame_spread_s > 0 else 1
            started = time.monotonic()
            for group, part in enumerate(np.array_split(np.arange(len(packets)), groups)):
                if group:
                    wait = started + group * self.frame_spread_s / groups - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                for i in part:
                    seq, count, chunk = packets[i]
                    try:
                        self._data.sendto(encode_data_packet(seq, count, chunk), self.host_data_address)
                    except OSError as error:  # the card does not care either; counted, so that a loss is explained
                        self.send_failures += 1
                        self.last_send_error = error.strerror or str(error)
                    self.packets_sent += 1
                    if self.keep_ledger:
                        self.ledger.append((stream, count, len(chunk)))
            frame += 1
            self.frames_sent = frame
            next_time += self.frame_period_s


_SPREAD_GROUPS = 16  # a spread frame leaves in this many evenly spaced groups of packets


def delivered_mask(ledger: list, total_bytes: int, stream: int = 0) -> np.ndarray:
    """Which bytes of ``stream`` the fake card really sent, from its ledger."""
    mask = np.zeros(total_bytes, dtype=bool)
    for s, start, length in ledger:
        if s == stream:
            mask[start:start + length] = True
    return mask
