"""The DCA1000 protocol, checked against real captures of the card's traffic."""
from __future__ import annotations

import struct

import pytest
from pcap import PcapError, read_udp

from radarpose_ros.core.dca1000.protocol import (
    AsyncStatus,
    Command,
    DcaProtocolError,
    decode_command,
    decode_data_packet,
    decode_response,
    encode_command,
    encode_data_packet,
    encode_response,
    fpga_config_payload,
    fpga_version,
    packet_config_payload,
    packetize,
)


def test_command_responses_of_a_real_card(shared_data):
    """test_cmd.pcap (mmwave-capture-std, BSD-3-Clause-Clear)."""
    datagrams = list(read_udp(shared_data / "dca1000" / "test_cmd.pcap"))
    assert all(d.src_ip == "192.168.33.180" and d.src_port == 1024 and d.dst_port == 4096 for d in datagrams)
    assert all(len(d.payload) == 8 for d in datagrams)  # Ethernet padding removed
    responses = [decode_response(d.payload) for d in datagrams]
    assert [r.code for r in responses] == [0x01, 0x02, 0x05, 0x06, 0x0B, 0x03, 0x04, 0x09, 0x0A, 0x0E]
    assert all(r.ok for r in responses[:-1])
    version = responses[-1]
    assert version.code == Command.READ_FPGA_VERSION and version.status == 0x0402
    assert fpga_version(version.status) == (2, 8, False)


def test_one_frame_capture(shared_data):
    datagrams = list(read_udp(shared_data / "dca1000" / "test_one_frame.pcap"))
    config = [decode_response(d.payload) for d in datagrams if d.dst_port == 4096]
    assert [r.code for r in config] == [0x09, 0x01, 0x03, 0x0B, 0x05, 0x0A]
    assert all(r.ok for r in config[:-1])
    assert config[-1].is_async_status and config[-1].async_status == AsyncStatus.RECORD_COMPLETED
    data = [decode_data_packet(d.payload) for d in datagrams if d.dst_port == 4098]
    assert [p.sequence for p in data] == list(range(1, 13))
    assert [p.byte_count for p in data] == [0, 1456, 2912, 4368, 5824, 7280, 8736, 10192, 11648, 13104, 14560, 16016]
    assert sum(len(p.payload) for p in data) == 16384
    # The first payload bytes as tcpdump shows them.
    assert bytes(data[0].payload[:6]).hex() == "a8009cfe01ff"
    # Re-encoding gives the card's bytes back.
    for d, p in zip([d for d in datagrams if d.dst_port == 4098], data):
        assert encode_data_packet(p.sequence, p.byte_count, p.payload) == d.payload


def test_commands_round_trip():
    packet = encode_command(Command.CONFIG_FPGA_GEN, fpga_config_payload())
    assert packet[:2] == b"\x5a\xa5" and packet[-2:] == b"\xaa\xee"
    code, payload = decode_command(packet)
    assert code == Command.CONFIG_FPGA_GEN and payload == bytes([1, 2, 1, 2, 3, 30])
    assert decode_command(encode_command(Command.SYSTEM_CONNECT)) == (0x09, b"")
    size, ticks, _ = struct.unpack("<HHH", packet_config_payload(1472, 25))
    assert (size, ticks) == (1472, 3125)
    response = decode_response(encode_response(Command.RECORD_START, 0x5))
    assert response.code == Command.RECORD_START and response.status == 5 and not response.ok


@pytest.mark.parametrize("data, words", [
    (b"\x5a\xa5\x09\x00", "shorter"),
    (b"\x00\x00\x09\x00\x00\x00\xaa\xee", "header"),
    (b"\x5a\xa5\x09\x00\x10\x00\xaa\xee", "does not fit"),
    (b"\x5a\xa5\x09\x00\x00\x00\x00\x00", "footer"),
])
def test_malformed_commands(data, words):
    with pytest.raises(DcaProtocolError, match=words):
        decode_command(data)


def test_malformed_responses_and_data_packets():
    with pytest.raises(DcaProtocolError, match="shorter"):
        decode_response(b"\x5a\xa5")
    with pytest.raises(DcaProtocolError, match="framing"):
        decode_response(b"\x00" * 8)
    with pytest.raises(DcaProtocolError, match="no payload"):
        decode_data_packet(b"\x01\x00\x00\x00\x00\x00\x00\x00\x00\x00")
    with pytest.raises(DcaProtocolError, match="exceeds"):
        decode_data_packet(bytes(1467))


def test_packetize_matches_the_card():
    packets = packetize(bytes(range(256)) * 64)  # 16,384 bytes as in the capture
    assert len(packets) == 12 and len(packets[-1]) == 10 + 368
    assert decode_data_packet(packets[3]).byte_count == 3 * 1456


def test_bad_pcap_files(tmp_path):
    bad = tmp_path / "x.pcap"
    bad.write_bytes(b"\x0a\x0d\x0d\x0a" + bytes(40))
    with pytest.raises(PcapError, match="not a classic pcap"):
        list(read_udp(bad))


def test_batched_header_parsing_matches_the_packet_decoder(shared_data):
    import numpy as np

    from radarpose_ros.core.dca1000.protocol import data_packet_headers

    payloads = [d.payload for d in read_udp(shared_data / "dca1000" / "test_one_frame.pcap") if d.dst_port == 4098]
    rows = np.zeros((len(payloads), 2048), dtype=np.uint8)
    for i, payload in enumerate(payloads):
        rows[i, :len(payload)] = np.frombuffer(payload, dtype=np.uint8)
    sequences, counts = data_packet_headers(rows)
    decoded = [decode_data_packet(p) for p in payloads]
    assert sequences.tolist() == [p.sequence for p in decoded]
    assert counts.tolist() == [p.byte_count for p in decoded]
