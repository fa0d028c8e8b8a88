"""Frame assembly by byte count: loss, reordering, duplicates, late packets, restarts, bounds."""
from __future__ import annotations

import numpy as np
import pytest
from dca_stream import impaired_packets, stream_bytes
from pcap import read_udp

from radarpose_ros.core.dca1000.assembler import FrameAssembler
from radarpose_ros.core.dca1000.protocol import MAX_PAYLOAD_BYTES, decode_data_packet

STUDY_FRAME_BYTES = 252_192  # not a multiple of 1456: frames straddle packets


def assemble(packets, frame_bytes, **kwargs):
    assembler = FrameAssembler(frame_bytes, **kwargs)
    frames = []
    for i, (sequence, byte_count, payload) in enumerate(packets):
        frames += assembler.add(byte_count, payload, arrival_s=i * 1e-5, sequence=sequence)
        assert assembler.open_frames <= assembler.capacity
    frames += assembler.flush()
    return assembler, frames


def test_clean_stream_is_byte_exact():
    stream = stream_bytes(12, STUDY_FRAME_BYTES)
    packets, _ = impaired_packets(stream, 0, 0, 0)
    assembler, frames = assemble(packets, STUDY_FRAME_BYTES)
    assert [f.frame_number for f in frames] == list(range(12))
    for frame in frames:
        assert frame.complete
        expected = stream[frame.frame_number * STUDY_FRAME_BYTES:(frame.frame_number + 1) * STUDY_FRAME_BYTES]
        np.testing.assert_array_equal(frame.data, expected)
    assert assembler.stats.complete_frames == 12 and assembler.stats.lost_bytes == 0


@pytest.mark.parametrize("loss", [0.01, 0.05, 0.20])
def test_loss_reordering_and_duplicates_never_misalign(loss):
    frames_in = 30
    stream = stream_bytes(frames_in, STUDY_FRAME_BYTES, seed=int(loss * 100))
    packets, delivered = impaired_packets(stream, loss, duplicate=0.05, reorder=16, seed=int(loss * 1000))
    assembler, frames = assemble(packets, STUDY_FRAME_BYTES)
    numbers = [f.frame_number for f in frames]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    produced = set(numbers)
    for k in range(frames_in):
        lo, hi = k * STUDY_FRAME_BYTES, (k + 1) * STUDY_FRAME_BYTES
        if not delivered[lo:hi].any():
            assert k not in produced
            continue
        frame = frames[numbers.index(k)]
        expected = np.where(delivered[lo:hi], stream[lo:hi], 0)
        np.testing.assert_array_equal(frame.data, expected)
        assert frame.lost_bytes == int((~delivered[lo:hi]).sum())
    stats = assembler.stats
    assert stats.lost_bytes == int((~delivered).sum()) - STUDY_FRAME_BYTES * stats.missing_frames
    assert stats.duplicate_packets > 0 and stats.out_of_order_packets > 0
    assert stats.late_packets == 0  # displacement stays inside the reorder window


def test_frames_smaller_than_a_packet():
    frame_bytes = 1000  # several frames per packet
    stream = stream_bytes(40, frame_bytes)
    packets, delivered = impaired_packets(stream, 0.1, 0.1, 4, seed=3)
    _, frames = assemble(packets, frame_bytes, reorder_window_bytes=8 * MAX_PAYLOAD_BYTES)
    for frame in frames:
        lo = frame.frame_number * frame_bytes
        expected = np.where(delivered[lo:lo + frame_bytes], stream[lo:lo + frame_bytes], 0)
        np.testing.assert_array_equal(frame.data, expected)


def test_late_packet_is_dropped_not_misplaced():
    stream = stream_bytes(10, STUDY_FRAME_BYTES)
    packets, _ = impaired_packets(stream, 0, 0, 0)
    late = packets.pop(5)  # belongs to frame 0
    packets.insert(len(packets) // 2, late)  # arrives when frame 0 is long gone
    assembler, frames = assemble(packets, STUDY_FRAME_BYTES)
    assert assembler.stats.late_packets == 1
    assert frames[0].lost_bytes == MAX_PAYLOAD_BYTES and frames[0].frame_number == 0
    assert all(f.complete for f in frames[1:])


def test_stream_restart_releases_open_frames_and_starts_again():
    first = stream_bytes(20, STUDY_FRAME_BYTES, seed=1)
    second = stream_bytes(5, STUDY_FRAME_BYTES, seed=2)
    packets_a, _ = impaired_packets(first, 0, 0, 0)
    packets_b, _ = impaired_packets(second, 0, 0, 0)
    assembler, frames = assemble(packets_a[:-100] + packets_b, STUDY_FRAME_BYTES)
    assert assembler.stats.restarts == 1
    streams = [(f.stream, f.frame_number) for f in frames]
    assert streams[:20] == [(0, k) for k in range(20)]
    assert streams[20:] == [(1, k) for k in range(5)]
    assert all(f.complete for f in frames[:19])
    assert frames[19].lost_bytes == 20 * STUDY_FRAME_BYTES - packets_a[-100][1]  # its tail never came
    np.testing.assert_array_equal(frames[20].data, second[:STUDY_FRAME_BYTES])


def test_quiet_stream_expires_open_frames():
    stream = stream_bytes(2, STUDY_FRAME_BYTES)
    packets, _ = impaired_packets(stream, 0, 0, 0)
    assembler = FrameAssembler(STUDY_FRAME_BYTES)
    released = []
    for sequence, byte_count, payload in packets[:-3]:
        released += assembler.add(byte_count, payload, arrival_s=0.0, sequence=sequence)
    assert [f.frame_number for f in released] == [0]
    assert assembler.expire(now_s=0.1, stale_timeout_s=0.5) == []
    tail = assembler.expire(now_s=1.0, stale_timeout_s=0.5)
    assert [f.frame_number for f in tail] == [1] and not tail[0].complete


def test_a_jump_forward_is_confirmed_before_it_counts_missing_frames():
    """A byte count 1000 frames ahead is held; the stream jumps there only when packets that continue it
    follow (the card counted on while nothing reached us), and the frames skipped count as missing."""
    assembler = FrameAssembler(STUDY_FRAME_BYTES, max_open_frames=4, confirm_packets=4)
    assembler.add(0, b"\x01" * 100, 0.0)
    far = 1000 * STUDY_FRAME_BYTES
    assert assembler.add(far, b"\x02" * 1456, 0.1) == []  # held, not a frame yet
    out = []
    for k in range(1, 4):
        out += assembler.add(far + k * 1456, b"\x02" * 1456, 0.1 + k * 1e-4)
    assert [f.frame_number for f in out] == [0]
    assert assembler.open_frames <= assembler.capacity
    assert [f.frame_number for f in assembler.flush()] == [1000]
    assert assembler.stats.missing_frames == 999 and assembler.stats.stream_jumps == 1
    assert assembler.stats.implausible_packets == 0


def test_right_sized_garbage_from_the_card_never_becomes_frames():
    """Full-size packets with random byte counts (48 bits) among a clean stream: every frame of the stream
    is exact, no garbage frame is made, the garbage is counted, and the counters stay meaningful."""
    rng = np.random.default_rng(7)
    frame_bytes = 16 * 1456
    stream = rng.integers(0, 256, 6 * frame_bytes, dtype=np.uint8)
    assembler = FrameAssembler(frame_bytes)
    frames, garbage = [], 0
    for k in range(6 * 16):
        frames += assembler.add(k * 1456, stream[k * 1456:(k + 1) * 1456], k * 1e-4, k)
        for _ in range(3):
            garbage += 1
            frames += assembler.add(int(rng.integers(0, 2 ** 48)), rng.integers(0, 256, 1456, dtype=np.uint8),
                                    k * 1e-4, int(rng.integers(0, 2 ** 32)))
    frames += assembler.flush()
    assert [f.frame_number for f in frames] == list(range(6))
    for f in frames:
        assert f.complete and np.array_equal(f.data, stream[f.frame_number * frame_bytes:(f.frame_number + 1) * frame_bytes])
    s = assembler.stats
    assert s.missing_frames == 0 and s.restarts == 0 and s.stream_jumps == 0
    assert s.implausible_packets + s.late_packets >= garbage - 3


def test_real_capture_assembles_to_the_exact_payload_bytes(shared_data):
    """test_one_frame.pcap (mmwave-capture-std, BSD-3-Clause-Clear): 12 packets, 16,384 bytes."""
    datagrams = [d for d in read_udp(shared_data / "dca1000" / "test_one_frame.pcap") if d.dst_port == 4098]
    packets = [decode_data_packet(d.payload) for d in datagrams]
    assert [p.sequence for p in packets] == list(range(1, 13))
    assert [p.byte_count for p in packets] == [1456 * k for k in range(12)]
    assert [len(p.payload) for p in packets] == [1456] * 11 + [368]
    expected = b"".join(bytes(p.payload) for p in packets)
    assembler = FrameAssembler(16_384)
    frames = []
    for d, p in zip(datagrams, packets):
        frames += assembler.add(p.byte_count, p.payload, d.timestamp_s, p.sequence)
    assert len(frames) == 1 and frames[0].complete
    assert frames[0].data.tobytes() == expected
    assert frames[0].first_arrival_s == pytest.approx(datagrams[0].timestamp_s)
    assert frames[0].last_arrival_s == pytest.approx(datagrams[-1].timestamp_s)


@pytest.mark.parametrize("loss, duplicate, reorder", [(0, 0, 0), (0.02, 0.02, 6), (0.2, 0.1, 20)])
def test_batches_give_the_same_frames_as_packet_by_packet(loss, duplicate, reorder):
    """add_batch (runs written in one copy) and add (one packet at a time) agree exactly."""
    from radarpose_ros.core.dca1000.protocol import encode_data_packet

    stream = stream_bytes(12, STUDY_FRAME_BYTES, seed=5)
    packets, _ = impaired_packets(stream, loss, duplicate, reorder, seed=9)
    reference, expected = assemble(packets, STUDY_FRAME_BYTES)
    assembler = FrameAssembler(STUDY_FRAME_BYTES)
    frames = []
    rng = np.random.default_rng(0)
    i = 0
    while i < len(packets):
        batch = packets[i:i + int(rng.integers(1, 70))]
        i += len(batch)
        data = np.zeros((len(batch), 2048), dtype=np.uint8)
        for row, (seq, count, payload) in enumerate(batch):
            raw = encode_data_packet(seq, count, payload)
            data[row, :len(raw)] = np.frombuffer(raw, dtype=np.uint8)
        frames += assembler.add_batch(data, np.array([len(p) for _, _, p in batch]),
                                      np.array([c for _, c, _ in batch]), np.array([s for s, _, _ in batch]), 0.0)
    frames += assembler.flush()
    assert [f.frame_number for f in frames] == [f.frame_number for f in expected]
    for got, want in zip(frames, expected):
        np.testing.assert_array_equal(got.data, want.data)
        assert got.lost_bytes == want.lost_bytes
    assert assembler.stats == reference.stats


def test_100k_random_packets_never_break_the_assembler():
    """Garbage from the card's own address: random sequence numbers, byte counts and sizes."""
    rng = np.random.default_rng(11)
    assembler = FrameAssembler(STUDY_FRAME_BYTES)
    released = 0
    for _ in range(400):  # 400 batches of 250 = 100,000 packets
        n = 250
        data = rng.integers(0, 256, size=(n, 2048), dtype=np.uint8)
        sizes = rng.integers(1, MAX_PAYLOAD_BYTES + 1, size=n)
        sizes[rng.random(n) < 0.5] = MAX_PAYLOAD_BYTES
        # Mostly plausible byte counts near a moving position, sometimes anywhere in 48 bits.
        base = int(rng.integers(0, 50)) * STUDY_FRAME_BYTES
        counts = base + np.cumsum(sizes) - sizes
        wild = rng.random(n) < 0.05
        counts[wild] = rng.integers(0, 2 ** 48, size=int(wild.sum()))
        sequences = rng.integers(0, 2 ** 32, size=n)
        for frame in assembler.add_batch(data, sizes, counts.astype(np.int64), sequences.astype(np.int64), 0.0):
            assert frame.data.shape == (STUDY_FRAME_BYTES,) and 0 <= frame.lost_bytes <= STUDY_FRAME_BYTES
            released += 1
        assert assembler.open_frames <= assembler.capacity
    assert assembler.stats.packets <= 100_000 and released > 0


def test_received_spans_match_a_byte_mask():
    """The span bookkeeping (what arrived, what is new in a packet) against a plain boolean mask,
    on random overlapping, touching and nested pieces."""
    from radarpose_ros.core.dca1000.assembler import _cover, _uncovered

    rng = np.random.default_rng(7)
    for _ in range(200):
        size = int(rng.integers(1, 400))
        mask = np.zeros(size, dtype=bool)
        spans: list[tuple[int, int]] = []
        for _ in range(int(rng.integers(1, 30))):
            lo = int(rng.integers(0, size))
            hi = int(rng.integers(lo + 1, size + 1))
            new = _uncovered(spans, lo, hi)
            expected_new = np.flatnonzero(~mask[lo:hi]) + lo
            assert sorted(i for a, b in new for i in range(a, b)) == expected_new.tolist()
            _cover(spans, lo, hi)
            mask[lo:hi] = True
            assert all(a < b for a, b in spans) and all(b1 < a2 for (_, b1), (a2, _) in zip(spans, spans[1:]))
            covered = np.zeros(size, dtype=bool)
            for a, b in spans:
                covered[a:b] = True
            np.testing.assert_array_equal(covered, mask)
