"""The ingest receive path without ROS (core.dca1000.receiver): real UDP datagrams on loopback,
from the address of a DCA1000, into frames; the fast path and the careful path agree."""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO
from dca_stream import impaired_packets, stream_bytes
from pcap import read_udp

from radarpose_ros.core.dca1000.assembler import FrameAssembler
from radarpose_ros.core.dca1000.protocol import MAX_PAYLOAD_BYTES, decode_data_packet, encode_data_packet, packetize
from radarpose_ros.core.dca1000.receiver import StreamReceiver, next_wake_s, open_data_socket
from radarpose_ros.core.dca1000.udp_batch import BatchReceiver, ipv4_word

STUDY_FRAME_BYTES = 252_192
CARD = "127.0.0.2"  # the sender's address: loopback has all of 127/8


@pytest.fixture(scope="module")
def timestamping():
    """Keeps one socket with kernel receive timestamps open for the module: Linux turns receive
    timestamping on for the whole stack in deferred work when the first socket asks for it, and
    datagrams of the first moments are stamped when read. Returns once stamps are early."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    probe.setblocking(False)
    receiver = BatchReceiver(probe)
    for _ in range(100):
        probe.sendto(b"probe", probe.getsockname())
        time.sleep(0.02)
        if receiver.receive(1.0) and time.time() - receiver.arrival_s(0) > 0.01:
            break
    else:
        pytest.fail("the kernel never stamped a datagram on arrival")
    yield
    probe.close()


@pytest.fixture
def link(timestamping):
    """(receiving socket, sending socket bound to CARD)."""
    receiving = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiving.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    receiving.bind(("127.0.0.1", 0))
    receiving.setblocking(False)
    sending = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sending.bind((CARD, 0))
    yield receiving, sending
    receiving.close()
    sending.close()


def send_all(sending, receiving, datagrams):
    for datagram in datagrams:
        sending.sendto(datagram, receiving.getsockname())


def receive_frames(receiver: StreamReceiver, expected: int | None, timeout_s: float = 5.0):
    """Frames until ``expected`` came (None: until the socket has been quiet for 0.2 s)."""
    frames, deadline = [], time.monotonic() + timeout_s
    while (expected is None or len(frames) < expected) and time.monotonic() < deadline:
        wakeups = receiver.wakeups
        frames += receiver.receive(0.2)
        if expected is None and receiver.wakeups == wakeups:
            break
    return frames


def per_frame_packets(stream: np.ndarray, frame_bytes: int) -> list[bytes]:
    """As the card and our fake send them: each frame's data ends with a short packet."""
    datagrams, sequence = [], 1
    for start in range(0, stream.size, frame_bytes):
        part = packetize(stream[start:start + frame_bytes].tobytes(), start_byte=start, first_sequence=sequence)
        datagrams += part
        sequence += len(part)
    return datagrams


@pytest.mark.parametrize("packing", ["per_frame", "straddling"])
@pytest.mark.parametrize("use_recvmmsg", [True, False])
def test_clean_stream_byte_exact_with_kernel_arrival_times(link, packing, use_recvmmsg):
    receiving, sending = link
    stream = stream_bytes(5, STUDY_FRAME_BYTES, seed=3)
    datagrams = per_frame_packets(stream, STUDY_FRAME_BYTES) if packing == "per_frame" else packetize(stream.tobytes())
    receiver = StreamReceiver(receiving, ipv4_word(CARD), FrameAssembler(STUDY_FRAME_BYTES), use_recvmmsg=use_recvmmsg)
    before = time.time()
    send_all(sending, receiving, datagrams)
    frames = receive_frames(receiver, 5)
    after = time.time()
    assert [f.frame_number for f in frames] == list(range(5))
    for frame in frames:
        assert frame.complete
        k = frame.frame_number
        np.testing.assert_array_equal(frame.data, stream[k * STUDY_FRAME_BYTES:(k + 1) * STUDY_FRAME_BYTES])
        assert before <= frame.first_arrival_s <= frame.last_arrival_s <= after
    assert [f.first_arrival_s for f in frames] == sorted(f.first_arrival_s for f in frames)
    assert receiver.foreign_packets == receiver.invalid_packets == 0
    if use_recvmmsg:
        assert receiver.batch.timestamped
        assert receiver.clean_batches == receiver.wakeups  # every batch took the fast path


def test_arrival_is_the_kernels_not_the_receive_call(link):
    receiving, sending = link
    receiver = StreamReceiver(receiving, ipv4_word(CARD), FrameAssembler(MAX_PAYLOAD_BYTES), gather=False)
    sent = time.time()
    send_all(sending, receiving, packetize(bytes(range(256)) * 5 + b"\x01" * 176))
    time.sleep(0.3)  # the datagram waits in the socket's buffer
    (frame,) = receive_frames(receiver, 1)
    assert sent <= frame.first_arrival_s < sent + 0.2  # stamped when it arrived, not 0.3 s later when read


def test_real_capture_replayed_over_udp(link, shared_data):
    """The DCA1000 capture's 12 data packets (a real short last one), sent again: one 16,384-byte frame."""
    receiving, sending = link
    datagrams = [d.payload for d in read_udp(shared_data / "dca1000" / "test_one_frame.pcap") if d.dst_port == 4098]
    expected = b"".join(bytes(decode_data_packet(d).payload) for d in datagrams)
    receiver = StreamReceiver(receiving, ipv4_word(CARD), FrameAssembler(16_384))
    send_all(sending, receiving, datagrams)
    (frame,) = receive_frames(receiver, 1)
    assert frame.complete and frame.data.tobytes() == expected
    assert receiver.clean_batches == receiver.wakeups


@pytest.mark.parametrize("use_recvmmsg", [True, False])
def test_impaired_stream_with_strangers_matches_packet_by_packet_assembly(link, use_recvmmsg):
    """Loss, duplicates, reordering, garbage and another sender's packets: the receiver's frames are
    exactly those of FrameAssembler.add fed the card's packets one by one."""
    receiving, sending = link
    stream = stream_bytes(6, STUDY_FRAME_BYTES, seed=5)
    packets, _ = impaired_packets(stream, loss=0.05, duplicate=0.05, reorder=8, seed=9)
    reference = FrameAssembler(STUDY_FRAME_BYTES)
    expected = []
    for sequence, byte_count, payload in packets:
        expected += reference.add(byte_count, payload, 0.0, sequence)
    expected += reference.flush()

    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.3", 0))
    rng = np.random.default_rng(4)
    receiver = StreamReceiver(receiving, ipv4_word(CARD), FrameAssembler(STUDY_FRAME_BYTES), use_recvmmsg=use_recvmmsg)
    garbage = oversized = 0
    for i, (sequence, byte_count, payload) in enumerate(packets):
        sending.sendto(encode_data_packet(sequence, byte_count, payload), receiving.getsockname())
        if i % 50 == 7:
            stranger.sendto(encode_data_packet(sequence, byte_count, payload), receiving.getsockname())
            sending.sendto(rng.bytes(int(rng.integers(0, 11))), receiving.getsockname())  # no payload: invalid
            garbage += 1
        if i % 50 == 23:  # longer than any data packet (the receiver keeps only a packet's worth): invalid
            sending.sendto(rng.bytes(int(rng.integers(1467, 5000))), receiving.getsockname())
            oversized += 1
    stranger.close()
    frames = receive_frames(receiver, None)
    frames += receiver.assembler.flush()  # what the stream's end left open, as the node does
    assert [f.frame_number for f in frames] == [f.frame_number for f in expected]
    for got, want in zip(frames, expected):
        assert got.lost_bytes == want.lost_bytes
        np.testing.assert_array_equal(got.data, want.data)
    assert receiver.foreign_packets == garbage and receiver.invalid_packets == garbage + oversized
    for name in ("packets", "duplicate_packets", "out_of_order_packets", "lost_bytes", "missing_frames"):
        assert getattr(receiver.assembler.stats, name) == getattr(reference.stats, name), name


def test_next_wake_is_before_the_expected_end_of_the_frame():
    period, duration, settle, lead = 1 / 30, 0.009, 8 * MAX_PAYLOAD_BYTES, 0.3
    # nothing learned yet: take data as it comes
    assert next_wake_s(10.0, (100_000, 10.0), None, None, None, settle, lead) is None
    # a frame began at t = 10.0 and lacks much: wake 30 % of its duration before its end ...
    assert next_wake_s(10.001, (200_000, 10.0), 9.9, duration, period, settle, lead) == pytest.approx(10.0063)
    # ... or, past that, 10 %
    assert next_wake_s(10.0065, (50_000, 10.0), 9.9, duration, period, settle, lead) == pytest.approx(10.0081)
    # then (or when the frame is late) no more sleeping
    assert next_wake_s(10.0081, (50_000, 10.0), 9.9, duration, period, settle, lead) is None
    assert next_wake_s(10.0095, (200_000, 10.0), 9.9, duration, period, settle, lead) is None
    # a frame nearly complete: its last packets are taken as they come
    assert next_wake_s(10.001, (settle, 10.0), 9.9, duration, period, settle, lead) is None
    # no frame open: before the end of the next one, one period after the last one began
    assert next_wake_s(10.009, None, 10.0, duration, period, settle, lead) == pytest.approx(10.0 + period + 0.0063)
    # never longer than one period from now, whatever the estimates say
    assert next_wake_s(10.0, None, 10.0, 5.0, period, settle, lead) == pytest.approx(10.0 + period)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0 or not Path("/proc/sys/net/core/rmem_max").exists()
                    or not shutil.which("setpriv"),
                    reason="needs root on Linux (CAP_NET_ADMIN) to ask past net.core.rmem_max, and setpriv")
def test_the_receive_buffer_asked_for_is_granted_past_the_kernel_limit_where_permitted():
    """With CAP_NET_ADMIN the data socket gets the buffer asked for even above net.core.rmem_max (SO_RCVBUFFORCE);
    without it (the same call as an unprivileged user) the kernel's limit, with no error: the node then says so."""
    limit = int(Path("/proc/sys/net/core/rmem_max").read_text())
    sock, granted = open_data_socket("127.0.0.1", 0, 2 * limit)
    sock.close()
    assert granted == 2 * limit
    script = ("from radarpose_ros.core.dca1000.receiver import open_data_socket\n"
              f"sock, granted = open_data_socket('127.0.0.1', 0, {2 * limit})\nprint(granted)")
    unprivileged = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "--inh-caps=-all",
                                   sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                                  env={**os.environ, "PYTHONPATH": str(REPO)}, cwd="/")
    assert unprivileged.returncode == 0, unprivileged.stderr
    assert int(unprivileged.stdout) == limit
