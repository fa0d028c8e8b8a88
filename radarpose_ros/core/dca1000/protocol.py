"""The DCA1000EVM's UDP protocol: commands, responses, async status, data packets. No ROS import.

All integers are little-endian. Byte layouts (TI DCA1000EVM CLI software
developer guide; checked against real captures in ../shared/data/dca1000):

Command, host -> card config port 4096::

    u16 0xA55A | u16 command code | u16 payload size | payload | u16 0xEEAA

Response, card -> host config port 4096 (8 bytes)::

    u16 0xA55A | u16 command code | u16 status (0 = success) | u16 0xEEAA

READ_FPGA_VERSION answers its version in the status field: bits 0-6 major,
bits 7-13 minor, bit 14 set when the FPGA is in playback mode. The card also
sends unsolicited responses with code 0x0A (async status) whose status is a
bit mask of AsyncStatus.

Data packet, card -> host data port 4098::

    u32 sequence number (1 for the first packet after RECORD_START)
    u48 byte count: bytes of ADC data sent before this packet
    payload: ADC data, at most 1456 bytes
"""
from __future__ import annotations

import dataclasses
import enum
import struct

import numpy as np

from radarpose_ros.core.errors import RadarposeError

HEADER = 0xA55A
FOOTER = 0xEEAA
CONFIG_PORT = 4096
DATA_PORT = 4098
MAX_PAYLOAD_BYTES = 1456
DATA_HEADER_BYTES = 10  # u32 sequence + u48 byte count
RESPONSE_BYTES = 8
MAX_COMMAND_PAYLOAD = 504  # the CLI's largest command payload (EEPROM config); guards against garbage sizes

_COMMAND_HEAD = struct.Struct("<HHH")
_RESPONSE = struct.Struct("<HHHH")
_SEQUENCE = struct.Struct("<I")


class Command(enum.IntEnum):
    RESET_FPGA = 0x01
    RESET_AR_DEV = 0x02
    CONFIG_FPGA_GEN = 0x03
    CONFIG_EEPROM = 0x04
    RECORD_START = 0x05
    RECORD_STOP = 0x06
    PLAYBACK_START = 0x07
    PLAYBACK_STOP = 0x08
    SYSTEM_CONNECT = 0x09
    SYSTEM_ERROR_STATUS = 0x0A  # async status, sent by the card
    CONFIG_PACKET_DATA = 0x0B
    CONFIG_DATA_MODE_AR_DEV = 0x0C
    INIT_FPGA_PLAYBACK = 0x0D
    READ_FPGA_VERSION = 0x0E


class AsyncStatus(enum.IntFlag):
    """Bits of the async status (command 0x0A) status field."""

    NO_LVDS_DATA = 0x0001
    NO_HEADER = 0x0002
    EEPROM_FAILURE = 0x0004
    SD_CARD_DETECTED = 0x0008
    SD_CARD_REMOVED = 0x0010
    SD_CARD_FULL = 0x0020
    MODE_CONFIG_FAILURE = 0x0040
    DDR_FULL = 0x0080
    RECORD_COMPLETED = 0x0100
    LVDS_BUFFER_FULL = 0x0200
    PLAYBACK_COMPLETED = 0x0400
    PLAYBACK_OUT_OF_SEQUENCE = 0x0800


class DcaError(RadarposeError):
    """Base of every DCA1000 error."""


class DcaProtocolError(DcaError):
    """Bytes that are not a valid command, response or data packet."""


class DcaTimeout(DcaError):
    """The card did not answer in time (unreachable, wrong address, or not powered)."""


class DcaCommandFailed(DcaError):
    """The card answered a command with a non-zero status."""

    def __init__(self, command: Command | int, status: int):
        self.command = command
        self.status = status
        name = Command(command).name if command in Command._value2member_map_ else f"0x{command:02X}"
        super().__init__(f"DCA1000 rejected {name} with status 0x{status:04X}")


# ---------------------------------------------------------------------------
# Commands and responses
# ---------------------------------------------------------------------------

def encode_command(code: Command | int, payload: bytes = b"") -> bytes:
    """A configuration-port command datagram: header, code, payload length, payload, footer (little endian)."""
    if len(payload) > 0xFFFF:
        raise ValueError("command payload too long")
    return _COMMAND_HEAD.pack(HEADER, int(code), len(payload)) + payload + struct.pack("<H", FOOTER)


def decode_command(data: bytes) -> tuple[int, bytes]:
    """(code, payload) of a command packet; DcaProtocolError when malformed."""
    if len(data) < 8:
        raise DcaProtocolError(f"command of {len(data)} bytes is shorter than the 8-byte minimum")
    header, code, size = _COMMAND_HEAD.unpack_from(data)
    if header != HEADER:
        raise DcaProtocolError(f"command header 0x{header:04X} is not 0x{HEADER:04X}")
    if size > MAX_COMMAND_PAYLOAD or len(data) < 8 + size:
        raise DcaProtocolError(f"command payload size {size} does not fit the {len(data)}-byte packet")
    (footer,) = struct.unpack_from("<H", data, 6 + size)
    if footer != FOOTER:
        raise DcaProtocolError(f"command footer 0x{footer:04X} is not 0x{FOOTER:04X}")
    return code, bytes(data[6:6 + size])


def encode_response(code: Command | int, status: int = 0) -> bytes:
    """The card's answer to a command (``status`` 0 = success), as the fake card sends it."""
    return _RESPONSE.pack(HEADER, int(code), status & 0xFFFF, FOOTER)


@dataclasses.dataclass(frozen=True)
class Response:
    code: int
    status: int

    @property
    def ok(self) -> bool:
        return self.status == 0

    @property
    def is_async_status(self) -> bool:
        return self.code == Command.SYSTEM_ERROR_STATUS

    @property
    def async_status(self) -> AsyncStatus:
        return AsyncStatus(self.status)


def decode_response(data: bytes) -> Response:
    """A response packet (Ethernet padding after the footer is allowed)."""
    if len(data) < RESPONSE_BYTES:
        raise DcaProtocolError(f"response of {len(data)} bytes is shorter than {RESPONSE_BYTES}")
    header, code, status, footer = _RESPONSE.unpack_from(data)
    if header != HEADER or footer != FOOTER:
        raise DcaProtocolError(f"response framing 0x{header:04X}...0x{footer:04X} is not 0xA55A...0xEEAA")
    return Response(code, status)


def fpga_version(status: int) -> tuple[int, int, bool]:
    """(major, minor, playback mode) from READ_FPGA_VERSION's status field."""
    return status & 0x7F, (status >> 7) & 0x7F, bool(status & 0x4000)


# Payloads of the configuration commands (DCA1000 CLI JSON fields -> bytes).
LOGGING_MODE_RAW = 1
LVDS_MODE_4_LANE = 1
LVDS_MODE_2_LANE = 2  # xWR16xx/xWR18xx/xWR68xx
DATA_TRANSFER_LVDS_CAPTURE = 1
DATA_CAPTURE_ETHERNET = 2
DATA_FORMAT_12_BIT, DATA_FORMAT_14_BIT, DATA_FORMAT_16_BIT = 1, 2, 3


def fpga_config_payload(lvds_mode: int = LVDS_MODE_2_LANE, data_format: int = DATA_FORMAT_16_BIT,
                        timer_s: int = 30) -> bytes:
    """CONFIG_FPGA_GEN: raw logging, LVDS capture streamed over Ethernet (the AWR1843's 2-lane 16-bit raw mode)."""
    return bytes([LOGGING_MODE_RAW, lvds_mode, DATA_TRANSFER_LVDS_CAPTURE, DATA_CAPTURE_ETHERNET, data_format,
                  timer_s])


FPGA_CLOCK_PERIOD_NS = 8  # CONFIG_PACKET_DATA's delay counts FPGA clock ticks


def packet_config_payload(packet_bytes: int = 1472, delay_us: float = 25.0) -> bytes:
    """CONFIG_PACKET_DATA: maximum UDP payload (bytes) and inter-packet delay.

    The card fills each packet with at most 1456 bytes of ADC data; 1472 is the
    DCA1000 CLI's default packet size (an Ethernet MTU of 1500). The delay is
    sent in FPGA clock ticks of 8 ns.
    """
    if not 48 <= packet_bytes <= 1472:
        raise ValueError("packet size must be 48..1472 bytes")
    ticks = int(round(delay_us * 1000 / FPGA_CLOCK_PERIOD_NS))
    if not 0 <= ticks <= 0xFFFF:
        raise ValueError("packet delay must be 0..524 us")
    return struct.pack("<HHH", packet_bytes, ticks, 0)


# ---------------------------------------------------------------------------
# Data packets
# ---------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class DataPacket:
    sequence: int
    byte_count: int
    payload: memoryview | bytes

    @property
    def end(self) -> int:
        return self.byte_count + len(self.payload)


def decode_data_packet(data: bytes | bytearray | memoryview) -> DataPacket:
    """A data packet; DcaProtocolError when too short or its payload is too long."""
    if len(data) <= DATA_HEADER_BYTES:
        raise DcaProtocolError(f"data packet of {len(data)} bytes has no payload after its 10-byte header")
    if len(data) > DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES:
        raise DcaProtocolError(f"data packet of {len(data)} bytes exceeds {DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES}")
    (sequence,) = _SEQUENCE.unpack_from(data)
    byte_count = int.from_bytes(bytes(data[4:10]), "little")
    return DataPacket(sequence, byte_count, memoryview(data)[DATA_HEADER_BYTES:])


def data_header_columns(packets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views (no copies) of the header fields of packets stacked as rows of a uint8 array: the u32
    sequence numbers and the byte counts' low u32 and high u16 words (the u48 is little-endian)."""
    return (packets[:, 0:4].view("<u4")[:, 0], packets[:, 4:8].view("<u4")[:, 0],
            packets[:, 8:10].view("<u2")[:, 0])


def data_packet_headers(packets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sequence numbers, byte counts) as int64 columns of packets stacked as rows of a uint8 array."""
    sequences, low, high = data_header_columns(packets)
    return sequences.astype(np.int64), low.astype(np.int64) | high.astype(np.int64) << 32


def encode_data_packet(sequence: int, byte_count: int, payload: bytes | memoryview) -> bytes:
    """A data-port datagram: 4-byte sequence number, 6-byte count of the stream's bytes before this
    payload, the payload."""
    return _SEQUENCE.pack(sequence) + byte_count.to_bytes(6, "little") + bytes(payload)


def packetize(stream: bytes | memoryview, start_byte: int = 0, first_sequence: int = 1,
              payload_bytes: int = MAX_PAYLOAD_BYTES) -> list[bytes]:
    """Cut a byte stream into data packets as the card does (full payloads, a short last one)."""
    packets = []
    view = memoryview(stream)
    for index, offset in enumerate(range(0, len(view), payload_bytes)):
        packets.append(encode_data_packet(first_sequence + index, start_byte + offset,
                                          view[offset:offset + payload_bytes]))
    return packets
