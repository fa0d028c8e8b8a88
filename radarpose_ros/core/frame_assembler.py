"""DCA1000 data packets -> radar frames, placed by byte count. No ROS import.

The DCA1000 numbers every data packet with the count of ADC bytes it sent
before it. Frame ``k`` of the stream is bytes ``[k * F, (k + 1) * F)`` for a
frame of ``F`` bytes, so every payload has exactly one place, whatever order
packets arrive in and however many are lost. This assembler writes each
payload at that place in a ring of ``max_open_frames`` frame buffers, counts
the bytes that really arrived (a byte mask, so duplicates and overlaps count
once), and releases frames in order:

- complete frames as soon as their last byte arrives (and every earlier frame
  has been released);
- incomplete frames once the stream has moved ``reorder_window_bytes`` past
  their end (a late packet can then no longer be waited for), when the ring is
  full, or when no packet has arrived for ``stale_timeout_s`` (``expire``).
  Missing bytes are zeros and ``lost_bytes`` counts them exactly.

A packet for a frame that has already been released is *late* and dropped.
A byte count that goes back by more than ``restart_gap_bytes`` is a stream
restart (RECORD_STOP/START, or a card reset): open frames are released and
numbering starts again from the new stream. Frames of which not one byte
arrived are not produced; they are counted in ``stats.missing_frames``.
Memory is bounded by ``max_open_frames`` frames (more for frames so small
that the reorder window spans several of them).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.dca1000 import DATA_HEADER_BYTES, MAX_PAYLOAD_BYTES


@dataclasses.dataclass
class AssembledFrame:
    """One frame of the stream: ``frame_bytes`` of ADC data, lost parts zero-filled."""

    frame_number: int
    data: np.ndarray  # uint8 [frame_bytes]
    lost_bytes: int
    first_arrival_s: float  # arrival time of the frame's first packet to arrive
    stream: int  # 0 for the first stream, +1 at every restart
    last_arrival_s: float = 0.0  # arrival time of the frame's last packet to arrive

    @property
    def complete(self) -> bool:
        return self.lost_bytes == 0


@dataclasses.dataclass
class AssemblerStats:
    packets: int = 0
    payload_bytes: int = 0
    duplicate_packets: int = 0
    out_of_order_packets: int = 0
    late_packets: int = 0
    restarts: int = 0
    complete_frames: int = 0
    incomplete_frames: int = 0
    missing_frames: int = 0
    lost_bytes: int = 0


@dataclasses.dataclass
class _OpenFrame:
    received: int
    first_arrival_s: float
    last_arrival_s: float


class FrameAssembler:
    def __init__(self, frame_bytes: int, max_open_frames: int = 4, reorder_window_bytes: int = 64 * 1456,
                 restart_gap_bytes: int | None = None):
        if frame_bytes <= 0:
            raise ValueError("frame_bytes must be positive")
        if max_open_frames < 2:
            raise ValueError("max_open_frames must be at least 2")
        self.frame_bytes = frame_bytes
        # The ring must hold the reorder window, or small frames would be released
        # (as incomplete) while their reordered packets are still on the way.
        window_frames = -(-(reorder_window_bytes + 2 * MAX_PAYLOAD_BYTES) // frame_bytes) + 1
        self.capacity = max(max_open_frames, window_frames)
        self.reorder_window_bytes = reorder_window_bytes
        self.restart_gap_bytes = restart_gap_bytes if restart_gap_bytes is not None else 2 * max_open_frames * frame_bytes
        self._ring = np.zeros(self.capacity * frame_bytes, dtype=np.uint8)
        self._mask = np.zeros(self.capacity * frame_bytes, dtype=bool)
        self.stats = AssemblerStats()
        self._reset_stream()
        self._stream = 0

    def _reset_stream(self) -> None:
        self._open: dict[int, _OpenFrame] = {}
        self._base = 0  # lowest frame number not yet released
        self._highest_end = 0  # highest byte end seen in this stream
        self._highest_sequence = -1

    # -- input -----------------------------------------------------------

    def add(self, byte_count: int, payload, arrival_s: float, sequence: int | None = None) -> list[AssembledFrame]:
        """Place one packet's payload; returns the frames this released, in order."""
        size = len(payload)
        if size == 0:
            return []
        stats = self.stats
        released: list[AssembledFrame] = []
        start, end = byte_count, byte_count + size
        base_byte = self._base * self.frame_bytes
        if end <= base_byte:
            if base_byte - end > self.restart_gap_bytes:
                released += self.flush()
                stats.restarts += 1
                self._stream += 1
                self._reset_stream()
                base_byte = 0
            else:
                stats.packets += 1
                stats.late_packets += 1
                return released
        stats.packets += 1
        stats.payload_bytes += size
        if sequence is not None:
            if sequence < self._highest_sequence:
                stats.out_of_order_packets += 1
            else:
                self._highest_sequence = sequence
        if start < base_byte:  # straddles an already released frame: keep only the part after it
            payload = memoryview(payload)[base_byte - start:]
            start = base_byte

        last_frame = (end - 1) // self.frame_bytes
        if last_frame >= self._base + self.capacity:
            released += self._release_until(last_frame - self.capacity + 1)
        new_bytes = self._write(start, end, payload, arrival_s)
        if new_bytes == 0:
            stats.duplicate_packets += 1
        self._highest_end = max(self._highest_end, end)
        released += self._release_ready()
        return released

    def add_batch(self, data: np.ndarray, payload_bytes: np.ndarray, byte_counts: np.ndarray,
                  sequences: np.ndarray, arrival_s: float) -> list[AssembledFrame]:
        """Place a batch of packets: ``data[i, DATA_HEADER_BYTES:DATA_HEADER_BYTES + payload_bytes[i]]``.

        Runs of full, back-to-back packets (the normal, loss-free stream) are
        written with one copy per run; anything else goes packet by packet
        through ``add``. The result is the same either way.
        """
        n = len(payload_bytes)
        if n == 0:
            return []
        released: list[AssembledFrame] = []
        full = payload_bytes == MAX_PAYLOAD_BYTES
        joined = full[:-1] & full[1:] & (byte_counts[1:] == byte_counts[:-1] + MAX_PAYLOAD_BYTES) & \
            (sequences[1:] == sequences[:-1] + 1)
        bounds = np.concatenate(([0], np.flatnonzero(~joined) + 1, [n]))
        for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
            if b - a > 1:
                run = self._add_run(data, a, b, int(byte_counts[a]), int(sequences[a]), int(sequences[b - 1]),
                                    arrival_s)
                if run is not None:
                    released += run
                    continue
            for i in range(a, b):
                payload = data[i, DATA_HEADER_BYTES:DATA_HEADER_BYTES + int(payload_bytes[i])]
                released += self.add(int(byte_counts[i]), payload, arrival_s, int(sequences[i]))
        return released

    def _add_run(self, data: np.ndarray, a: int, b: int, start: int, first_sequence: int, last_sequence: int,
                 arrival_s: float) -> list[AssembledFrame] | None:
        """Packets a..b-1, full and back to back; None when they need the packet-by-packet path."""
        size = (b - a) * MAX_PAYLOAD_BYTES
        end = start + size
        if start < self._base * self.frame_bytes or size > self._ring.size // 2:
            return None  # late, a restart, or straddling a released frame
        if (end - 1) // self.frame_bytes >= self._base + self.capacity or self._overlaps(start, end):
            return None  # frames to evict, or duplicates: the careful path counts them
        stats = self.stats
        stats.packets += b - a
        stats.payload_bytes += size
        stats.out_of_order_packets += max(0, min(b - a, self._highest_sequence - first_sequence))
        self._highest_sequence = max(self._highest_sequence, last_sequence)
        flat = np.ascontiguousarray(data[a:b, DATA_HEADER_BYTES:DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES]).reshape(-1)
        self._write(start, end, flat, arrival_s)
        self._highest_end = max(self._highest_end, end)
        return self._release_ready()

    def _overlaps(self, start: int, end: int) -> bool:
        """Whether any byte of [start, end) has arrived already (a duplicate inside the run)."""
        ring_len = self._ring.size
        lo, hi = start % ring_len, start % ring_len + (end - start)
        if hi <= ring_len:
            return bool(self._mask[lo:hi].any())
        return bool(self._mask[lo:].any() or self._mask[:hi - ring_len].any())

    def _write(self, start: int, end: int, payload, arrival_s: float) -> int:
        fb = self.frame_bytes
        ring_len = self._ring.size
        data = payload if isinstance(payload, np.ndarray) else np.frombuffer(payload, dtype=np.uint8)
        new_total = 0
        frame = start // fb
        position = start
        while position < end:
            frame_end = (frame + 1) * fb
            stop = min(end, frame_end)
            lo = position % ring_len
            hi = lo + (stop - position)
            chunk = data[position - start:stop - start]
            new = (stop - position) - int(np.count_nonzero(self._mask[lo:hi]))
            if new:
                self._ring[lo:hi] = chunk
                self._mask[lo:hi] = True
            state = self._open.get(frame)
            if state is None:
                self._open[frame] = _OpenFrame(new, arrival_s, arrival_s)
            else:
                state.received += new
                state.last_arrival_s = arrival_s
            new_total += new
            position = stop
            frame += 1
        return new_total

    # -- output ----------------------------------------------------------

    def _release_ready(self) -> list[AssembledFrame]:
        """Release, in order, complete frames and incomplete ones the stream has left behind."""
        released = []
        while True:
            state = self._open.get(self._base)
            frame_end = (self._base + 1) * self.frame_bytes
            if state is not None and state.received == self.frame_bytes:
                released.append(self._pop(self._base))
            elif self._highest_end >= frame_end + self.reorder_window_bytes and self._base < self._newest():
                released += self._release_until(self._base + 1)
                continue
            else:
                return released
            self._base += 1

    def _newest(self) -> int:
        return max(self._open) if self._open else self._base

    def _release_until(self, frame_number: int) -> list[AssembledFrame]:
        """Release every frame below ``frame_number``, complete or not; count frames never seen."""
        released = []
        for number in sorted(n for n in self._open if n < frame_number):
            released.append(self._pop(number))
        skipped = frame_number - self._base - len(released)
        if skipped > 0:
            self.stats.missing_frames += skipped
        self._base = max(self._base, frame_number)
        return released

    def _pop(self, number: int) -> AssembledFrame:
        state = self._open.pop(number)
        lo = (number * self.frame_bytes) % self._ring.size
        hi = lo + self.frame_bytes
        data = self._ring[lo:hi].copy()
        self._ring[lo:hi] = 0
        self._mask[lo:hi] = False
        lost = self.frame_bytes - state.received
        if lost:
            self.stats.incomplete_frames += 1
            self.stats.lost_bytes += lost
        else:
            self.stats.complete_frames += 1
        return AssembledFrame(number, data, lost, state.first_arrival_s, self._stream, state.last_arrival_s)

    def expire(self, now_s: float, stale_timeout_s: float) -> list[AssembledFrame]:
        """Release open frames when nothing has arrived for ``stale_timeout_s`` (the sender stopped)."""
        if not self._open:
            return []
        last = max(state.last_arrival_s for state in self._open.values())
        if now_s - last < stale_timeout_s:
            return []
        return self.flush()

    def flush(self) -> list[AssembledFrame]:
        """Release every open frame (at shutdown, or when the stream went quiet)."""
        return self._release_until(self._newest() + 1) if self._open else []

    @property
    def open_frames(self) -> int:
        return len(self._open)
