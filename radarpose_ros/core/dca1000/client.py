"""Talking to a DCA1000EVM's config port: connect, check, configure, record. No ROS import."""
from __future__ import annotations

import socket
import time
from typing import Callable

from radarpose_ros.core.dca1000.protocol import (
    CONFIG_PORT,
    Command,
    DcaCommandFailed,
    DcaError,
    DcaProtocolError,
    DcaTimeout,
    Response,
    decode_response,
    encode_command,
    fpga_config_payload,
    fpga_version,
    packet_config_payload,
)

MIN_FPGA_VERSION = (2, 0)
CONNECT_RETRY_S = 0.25  # between connection attempts while waiting for a card to answer


class Dca1000Client:
    """Commands over UDP from ``host_ip:config_port`` to ``dca_ip:config_port``.

    Each command waits up to ``timeout_s`` for the matching response; async
    status packets that arrive meanwhile are kept in ``async_status``.
    """

    def __init__(self, host_ip: str, dca_ip: str, config_port: int = CONFIG_PORT, timeout_s: float = 1.0):
        self.dca_address = (dca_ip, config_port)
        self.timeout_s = timeout_s
        self.async_status: list[Response] = []
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._socket.bind((host_ip, config_port))
        except OSError as error:
            self._socket.close()
            raise DcaError(f"cannot bind the DCA1000 config port {host_ip}:{config_port}: {error.strerror} "
                           "(is the host address configured on an interface, or the port in use?)") from None

    def close(self) -> None:
        self._socket.close()

    def __enter__(self) -> "Dca1000Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def command(self, code: Command, payload: bytes = b"") -> Response:
        """Send one command and return its response; DcaTimeout or DcaCommandFailed otherwise."""
        self._socket.sendto(encode_command(code, payload), self.dca_address)
        deadline = time.monotonic() + self.timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise DcaTimeout(f"DCA1000 at {self.dca_address[0]}:{self.dca_address[1]} did not answer "
                                 f"{code.name} within {self.timeout_s:g} s (unreachable, wrong address, or off)")
            self._socket.settimeout(remaining)
            try:
                data, sender = self._socket.recvfrom(2048)
            except socket.timeout:
                continue
            except ConnectionRefusedError:
                raise DcaTimeout(f"DCA1000 at {self.dca_address[0]}:{self.dca_address[1]} refused {code.name} "
                                 "(nothing listens there)") from None
            if sender[0] != self.dca_address[0]:
                continue
            try:
                response = decode_response(data)
            except DcaProtocolError:
                continue
            if response.is_async_status and code != Command.SYSTEM_ERROR_STATUS:
                self.async_status.append(response)
                continue
            if response.code != code:
                continue
            if code != Command.READ_FPGA_VERSION and not response.ok:
                raise DcaCommandFailed(code, response.status)
            return response

    def connect(self, wait_s: float = 0.0, on_wait: Callable[[str], None] | None = None) -> None:
        """SYSTEM_CONNECT, sent again until the card answers or ``wait_s`` seconds have passed (a card that
        is still booting, or started after the host, does not answer yet: its port refuses or stays silent).
        ``on_wait`` is told once, with the reason, when the first attempt fails; the last failure is raised."""
        deadline = time.monotonic() + wait_s
        told = False
        while True:
            try:
                self.command(Command.SYSTEM_CONNECT)
                return
            except DcaTimeout as error:
                if time.monotonic() + CONNECT_RETRY_S > deadline:
                    raise
                if on_wait is not None and not told:
                    on_wait(f"{error}; trying again for up to {wait_s:g} s")
                    told = True
                time.sleep(CONNECT_RETRY_S)

    def start_raw_capture(self, packet_delay_us: float = 25.0, connect_wait_s: float = 0.0,
                          on_wait: Callable[[str], None] | None = None) -> tuple[int, int]:
        """Connect (waiting up to ``connect_wait_s`` for the card to answer: ``connect``), check the FPGA,
        configure the AWR1843's 2-lane 16-bit raw mode, start recording.

        Returns the FPGA version (major, minor).
        """
        self.connect(connect_wait_s, on_wait)
        major, minor, playback = fpga_version(self.command(Command.READ_FPGA_VERSION).status)
        if (major, minor) < MIN_FPGA_VERSION:
            raise DcaError(f"DCA1000 FPGA version {major}.{minor} is older than "
                           f"{MIN_FPGA_VERSION[0]}.{MIN_FPGA_VERSION[1]}; update it with mmWave Studio")
        if playback:
            raise DcaError("DCA1000 FPGA is in playback mode; flash the capture image")
        self.command(Command.CONFIG_FPGA_GEN, fpga_config_payload())
        self.command(Command.CONFIG_PACKET_DATA, packet_config_payload(delay_us=packet_delay_us))
        self.command(Command.RECORD_START)
        return major, minor

    def stop_capture(self) -> None:
        self.command(Command.RECORD_STOP)
