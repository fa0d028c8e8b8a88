"""Reading UDP datagrams out of classic pcap captures (tcpdump), no ROS import.

Supports the classic format in both byte orders with microsecond or
nanosecond timestamps, link types Ethernet (1, with 802.1Q VLAN tags) and
raw IPv4 (101, 228), IPv4 without fragmentation. Ethernet padding after
short datagrams is removed using the UDP length field.
"""
from __future__ import annotations

import dataclasses
import ipaddress
import struct
from pathlib import Path
from typing import Iterator

LINKTYPE_ETHERNET = 1
LINKTYPE_RAW = 101
LINKTYPE_IPV4 = 228
_MAGIC = {
    b"\xd4\xc3\xb2\xa1": ("<", 1e-6), b"\xa1\xb2\xc3\xd4": (">", 1e-6),
    b"\x4d\x3c\xb2\xa1": ("<", 1e-9), b"\xa1\xb2\x3c\x4d": (">", 1e-9),
}


class PcapError(ValueError):
    """A file that is not a readable classic pcap capture."""


@dataclasses.dataclass(frozen=True)
class UdpDatagram:
    timestamp_s: float
    src_ip: str
    src_port: int
    dst_ip: str
    dst_port: int
    payload: bytes


def read_udp(path: str | Path) -> Iterator[UdpDatagram]:
    """Every IPv4/UDP datagram of a capture, in file order; other packets are skipped."""
    data = Path(path).read_bytes()
    if len(data) < 24 or data[:4] not in _MAGIC:
        raise PcapError(f"{path}: not a classic pcap file (pcapng is not supported)")
    order, tick = _MAGIC[data[:4]]
    link_type = struct.unpack_from(order + "I", data, 20)[0] & 0x0FFFFFFF
    if link_type not in (LINKTYPE_ETHERNET, LINKTYPE_RAW, LINKTYPE_IPV4):
        raise PcapError(f"{path}: link type {link_type} is not Ethernet or raw IPv4")
    record = struct.Struct(order + "IIII")
    offset = 24
    while offset + 16 <= len(data):
        seconds, fraction, captured, _original = record.unpack_from(data, offset)
        offset += 16
        if offset + captured > len(data):
            raise PcapError(f"{path}: truncated packet record at byte {offset - 16}")
        frame = data[offset:offset + captured]
        offset += captured
        datagram = _udp(frame, link_type, seconds + fraction * tick)
        if datagram is not None:
            yield datagram


def _udp(frame: bytes, link_type: int, timestamp_s: float) -> UdpDatagram | None:
    ip_start = 0
    if link_type == LINKTYPE_ETHERNET:
        if len(frame) < 14:
            return None
        ether_type = struct.unpack_from(">H", frame, 12)[0]
        ip_start = 14
        while ether_type in (0x8100, 0x88A8) and len(frame) >= ip_start + 4:
            ether_type = struct.unpack_from(">H", frame, ip_start + 2)[0]
            ip_start += 4
        if ether_type != 0x0800:
            return None
    if len(frame) < ip_start + 20 or frame[ip_start] >> 4 != 4:
        return None
    header_len = (frame[ip_start] & 0x0F) * 4
    total_len = struct.unpack_from(">H", frame, ip_start + 2)[0]
    flags_fragment = struct.unpack_from(">H", frame, ip_start + 6)[0]
    if frame[ip_start + 9] != 17 or flags_fragment & 0x3FFF:  # not UDP, or a fragment
        return None
    udp_start = ip_start + header_len
    if len(frame) < udp_start + 8:
        return None
    src_port, dst_port, udp_len = struct.unpack_from(">HHH", frame, udp_start)
    end = min(udp_start + udp_len, ip_start + total_len, len(frame))
    return UdpDatagram(
        timestamp_s=timestamp_s,
        src_ip=str(ipaddress.IPv4Address(frame[ip_start + 12:ip_start + 16])),
        src_port=src_port,
        dst_ip=str(ipaddress.IPv4Address(frame[ip_start + 16:ip_start + 20])),
        dst_port=dst_port,
        payload=frame[udp_start + 8:end],
    )
