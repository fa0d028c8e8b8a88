"""DCA1000 data packets -> radar frames, placed by byte count. No ROS import.

The DCA1000 numbers every data packet with the count of ADC bytes it sent
before it. Frame ``k`` of the stream is bytes ``[k * F, (k + 1) * F)`` for a
frame of ``F`` bytes, so every payload has exactly one place, whatever order
packets arrive in and however many are lost. Each open frame (at most
``max_open_frames``) has a buffer of its own, into which payloads are copied
straight from the receive batch, and a sorted list of the byte spans that
really arrived (so duplicates and overlaps count once; a loss-free stream keeps
one span per frame). Frames are released in order, and the buffer goes with the
frame (no copy):

- complete frames as soon as their last byte arrives (and every earlier frame
  has been released);
- incomplete frames once the stream has moved ``reorder_window_bytes`` past
  their end (a late packet can then no longer be waited for), when too many
  frames are open, or when no packet has arrived for ``stale_timeout_s``
  (``expire``). Missing bytes are zeros and ``lost_bytes`` counts them exactly.

A packet for a frame that has already been released is *late* and dropped.
A byte count that goes back by more than ``restart_gap_bytes`` is a stream
restart (RECORD_STOP/START, or a card reset): open frames are released and
numbering starts again from the new stream. Frames of which not one byte
arrived are not produced; they are counted in ``stats.missing_frames``.

A byte count implausibly far from the stream, more than ``max_jump_frames``
frames ahead of the newest byte or a restart's distance behind, is held, not
placed: only ``confirm_packets`` such packets that continue one another (a
real resynchronisation: the card counted on while nothing reached us, or a
restart) make the stream jump there, and they are then placed. Packets that
are never confirmed are counted in ``stats.implausible_packets`` and make no
frame, so garbage that happens to be the right size, from the card's own
address, neither becomes frames nor drives the counters to absurd values.
Memory is bounded by ``capacity`` open frames: ``max_open_frames``, more for
frames so small that the reorder window spans several of them.
"""
from __future__ import annotations

import bisect
import dataclasses
from typing import Callable, Union

import numpy as np

from radarpose_ros.core.dca1000.protocol import DATA_HEADER_BYTES, MAX_PAYLOAD_BYTES


def shifted(at: Callable[[int], float], first: int) -> Callable[[int], float]:
    """``at`` for the rows of a run that starts at row ``first``: row i of the run is row first + i."""
    return lambda row: at(first + row)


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
    implausible_packets: int = 0  # byte counts far from the stream, never confirmed: dropped
    stream_jumps: int = 0  # confirmed forward jumps (the frames skipped count as missing)


Arrival = Union[float, Callable[[int], float]]  # one time, or a function of the packet's index


def _arrival_function(arrival_s: Arrival) -> Callable[[int], float]:
    return arrival_s if callable(arrival_s) else (lambda _: arrival_s)


@dataclasses.dataclass
class _OpenFrame:
    buffer: np.ndarray  # uint8 [frame_bytes]; only the spans below have been written
    spans: list[tuple[int, int]]  # sorted, disjoint [start, end) of the bytes that arrived, frame-local
    first_arrival_s: float
    last_arrival_s: float

    @property
    def received(self) -> int:
        return sum(end - start for start, end in self.spans)


def _span_end(span: tuple[int, int]) -> int:
    return span[1]


def _uncovered(spans: list[tuple[int, int]], lo: int, hi: int) -> list[tuple[int, int]]:
    """The parts of [lo, hi) that no span covers, in order."""
    parts = []
    position = lo
    for start, end in spans[bisect.bisect_right(spans, lo, key=_span_end):]:
        if start >= hi:
            break
        if start > position:
            parts.append((position, start))
        position = max(position, end)
        if position >= hi:
            break
    if position < hi:
        parts.append((position, hi))
    return parts


def _cover(spans: list[tuple[int, int]], lo: int, hi: int) -> None:
    """Add [lo, hi) to the spans, merging it with every span it overlaps or touches."""
    first = bisect.bisect_left(spans, lo, key=_span_end)
    last = first
    while last < len(spans) and spans[last][0] <= hi:
        last += 1
    if first < last:
        lo, hi = min(lo, spans[first][0]), max(hi, spans[last - 1][1])
    spans[first:last] = [(lo, hi)]


def _copy_payloads(dest: np.ndarray, rows: np.ndarray, offset: int) -> None:
    """Copy ``len(dest)`` bytes of back-to-back payloads ``rows`` (one per row), from byte ``offset`` on.

    Rows that lie back to back in memory (the receiver's payload array) are
    one contiguous run of bytes: one plain copy. Otherwise whole payloads go in
    one strided copy, and a payload cut by the start or end of ``dest`` is
    copied in part.
    """
    wanted = len(dest)
    if rows.flags.c_contiguous:
        dest[:] = rows.reshape(-1)[offset:offset + wanted]
        return
    size = rows.shape[1]
    done = 0
    row, skip = divmod(offset, size)
    if skip:
        done = min(size - skip, wanted)
        dest[:done] = rows[row, skip:skip + done]
        row += 1
    whole = (wanted - done) // size
    if whole:
        dest[done:done + whole * size].reshape(whole, size)[...] = rows[row:row + whole]
        done += whole * size
        row += whole
    if done < wanted:
        dest[done:] = rows[row, :wanted - done]


class FrameAssembler:
    def __init__(self, frame_bytes: int, max_open_frames: int = 4, reorder_window_bytes: int = 64 * 1456,
                 restart_gap_bytes: int | None = None, max_jump_frames: int = 64, confirm_packets: int = 8):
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
        if max_jump_frames < 1 or confirm_packets < 1:
            raise ValueError("max_jump_frames and confirm_packets must be at least 1")
        self.max_jump_frames = max_jump_frames
        self.confirm_packets = confirm_packets
        self._held: list[tuple[int, np.ndarray, float, int | None]] = []  # far packets awaiting confirmation
        self.stats = AssemblerStats()
        self._reset_stream()
        self._stream = 0

    def _reset_stream(self) -> None:
        self._open: dict[int, _OpenFrame] = {}
        self._base = 0  # lowest frame number not yet released
        self._highest_end = 0  # highest byte end seen in this stream
        self._highest_sequence = -1

    # -- plausibility ----------------------------------------------------

    def _is_far(self, start: int, end: int) -> bool:
        """Whether [start, end) is implausibly far from the stream: ahead beyond ``max_jump_frames``
        frames past the newest byte (and the ring), or behind by more than a restart's gap."""
        fb = self.frame_bytes
        ahead_limit = max(self._highest_end, (self._base + self.capacity) * fb) + self.max_jump_frames * fb
        return start >= ahead_limit or self._base * fb - end > self.restart_gap_bytes

    def _hold(self, byte_count: int, payload, arrival_s: float, sequence: int | None) -> list[AssembledFrame]:
        """A far packet: held until ``confirm_packets`` that continue one another confirm a jump."""
        window = self.reorder_window_bytes + 2 * MAX_PAYLOAD_BYTES
        if self._held:
            lo = min(h[0] for h in self._held)
            hi = max(h[0] + len(h[1]) for h in self._held)
            if not lo - window <= byte_count <= hi + window:  # not the same run: the held ones were garbage
                self.stats.implausible_packets += len(self._held)
                self._held = []
        data = np.array(payload if isinstance(payload, np.ndarray) else np.frombuffer(payload, dtype=np.uint8),
                        dtype=np.uint8, copy=True)
        self._held.append((byte_count, data, arrival_s, sequence))
        if len(self._held) < self.confirm_packets:
            return []
        held, self._held = sorted(self._held, key=lambda h: h[0]), []
        first = held[0][0]
        released = []
        if self._base * self.frame_bytes - (first + len(held[0][1])) > self.restart_gap_bytes:
            released += self.flush()
            self.stats.restarts += 1
            self._stream += 1
            self._reset_stream()
        elif self._highest_end == 0 and not self._open:
            self._base = first // self.frame_bytes  # a stream first heard mid-way: nothing before it is missing
        else:
            self.stats.stream_jumps += 1
            released += self._release_until(first // self.frame_bytes)
        for byte_count, data, arrival_s, sequence in held:
            released += self._place_packet(byte_count, data, arrival_s, sequence)
        return released

    # -- input -----------------------------------------------------------

    def add(self, byte_count: int, payload, arrival_s: float, sequence: int | None = None) -> list[AssembledFrame]:
        """Place one packet's payload; returns the frames this released, in order."""
        if len(payload) == 0:
            return []
        if self._is_far(byte_count, byte_count + len(payload)):
            return self._hold(byte_count, payload, arrival_s, sequence)
        if self._held:  # the stream goes on where it was: what was held far from it was garbage
            self.stats.implausible_packets += len(self._held)
            self._held = []
        return self._place_packet(byte_count, payload, arrival_s, sequence)

    def _place_packet(self, byte_count: int, payload, arrival_s: float, sequence: int | None) -> list[AssembledFrame]:
        size = len(payload)
        stats = self.stats
        released: list[AssembledFrame] = []
        start, end = byte_count, byte_count + size
        base_byte = self._base * self.frame_bytes
        if end <= base_byte:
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
        data = payload if isinstance(payload, np.ndarray) else np.frombuffer(payload, dtype=np.uint8)
        new_bytes = self._place(start, end, data.reshape(1, -1), _arrival_function(arrival_s))
        if new_bytes == 0:
            stats.duplicate_packets += 1
        self._highest_end = max(self._highest_end, end)
        released += self._release_ready()
        return released

    def add_batch(self, data: np.ndarray, payload_bytes: np.ndarray, byte_counts: np.ndarray,
                  sequences: np.ndarray, arrival_s: Arrival) -> list[AssembledFrame]:
        """Place a batch of packets: ``data[i, DATA_HEADER_BYTES:DATA_HEADER_BYTES + payload_bytes[i]]``.

        ``arrival_s``: one time for the whole batch, or a function of the packet's index.
        Runs of full, back-to-back packets (the normal, loss-free stream) are
        written with one copy per frame they touch; anything else goes packet
        by packet through ``add``. The result is the same either way.
        """
        n = len(payload_bytes)
        if n == 0:
            return []
        at = _arrival_function(arrival_s)
        released: list[AssembledFrame] = []
        full = payload_bytes == MAX_PAYLOAD_BYTES
        joined = full[:-1] & full[1:] & (byte_counts[1:] == byte_counts[:-1] + MAX_PAYLOAD_BYTES) & \
            (sequences[1:] == sequences[:-1] + 1)
        bounds = np.concatenate(([0], np.flatnonzero(~joined) + 1, [n]))
        for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
            payloads = data[a:b, DATA_HEADER_BYTES:DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES]
            if b - a > 1:
                run = self._add_run(payloads, int(byte_counts[a]), int(sequences[a]), int(sequences[b - 1]),
                                    shifted(at, a))
                if run is not None:
                    released += run
                    continue
            for i in range(a, b):
                payload = data[i, DATA_HEADER_BYTES:DATA_HEADER_BYTES + int(payload_bytes[i])]
                released += self.add(int(byte_counts[i]), payload, at(i), int(sequences[i]))
        return released

    def add_run(self, payloads: np.ndarray, byte_count: int, first_sequence: int, arrival_s: Arrival,
                last_payload_bytes: int = MAX_PAYLOAD_BYTES) -> list[AssembledFrame]:
        """Place packets known to be back to back: ``payloads`` [packets, MAX_PAYLOAD_BYTES], the first
        at ``byte_count`` with ``first_sequence``, each next one right after it; all full but the last,
        which carries ``last_payload_bytes``.

        The receiver's fast path for a clean batch; the same result as ``add_batch``.
        """
        count = len(payloads)
        if count == 0:
            return []
        at = _arrival_function(arrival_s)
        released = self._add_run(payloads, byte_count, first_sequence, first_sequence + count - 1, at,
                                 last_payload_bytes)
        if released is not None:
            return released
        released = []
        for i in range(count):
            payload = payloads[i] if i < count - 1 else payloads[i, :last_payload_bytes]
            released += self.add(byte_count + i * MAX_PAYLOAD_BYTES, payload, at(i), first_sequence + i)
        return released

    def _add_run(self, payloads: np.ndarray, start: int, first_sequence: int, last_sequence: int,
                 arrival_of: Callable[[int], float],
                 last_payload_bytes: int = MAX_PAYLOAD_BYTES) -> list[AssembledFrame] | None:
        """Back-to-back payloads, all full but perhaps the last; None when they need the packet-by-packet path."""
        count = len(payloads)
        size = (count - 1) * MAX_PAYLOAD_BYTES + last_payload_bytes
        end = start + size
        if start < self._base * self.frame_bytes:
            return None  # late, a restart, or straddling a released frame
        if (end - 1) // self.frame_bytes >= self._base + self.capacity or self._overlaps(start, end):
            return None  # frames to evict, or duplicates: the careful path counts them
        stats = self.stats
        stats.packets += count
        stats.payload_bytes += size
        stats.out_of_order_packets += max(0, min(count, self._highest_sequence - first_sequence))
        self._highest_sequence = max(self._highest_sequence, last_sequence)
        self._place(start, end, payloads, arrival_of)
        self._highest_end = max(self._highest_end, end)
        return self._release_ready()

    def _overlaps(self, start: int, end: int) -> bool:
        """Whether any byte of [start, end) has arrived already (a duplicate inside the run)."""
        fb = self.frame_bytes
        for frame in range(start // fb, (end - 1) // fb + 1):
            state = self._open.get(frame)
            if state is not None:
                base = frame * fb
                lo, hi = max(start - base, 0), min(end - base, fb)
                if _uncovered(state.spans, lo, hi) != [(lo, hi)]:
                    return True
        return False

    def _place(self, start: int, end: int, rows: np.ndarray, arrival_of: Callable[[int], float]) -> int:
        """Copy stream bytes [start, end), the back-to-back payloads ``rows``, into their frames.

        Only bytes not received before are written; returns how many those were.
        ``arrival_of(i)``: when row ``i`` arrived.
        """
        size = rows.shape[1]
        fb = self.frame_bytes
        new_total = 0
        frame = start // fb
        position = start
        while position < end:
            base = frame * fb
            stop = min(end, base + fb)
            first_arrival, last_arrival = arrival_of((position - start) // size), arrival_of((stop - 1 - start) // size)
            state = self._open.get(frame)
            if state is None:
                state = self._open[frame] = _OpenFrame(np.empty(fb, dtype=np.uint8), [], first_arrival,
                                                       last_arrival)
            else:
                state.first_arrival_s = min(state.first_arrival_s, first_arrival)
                state.last_arrival_s = max(state.last_arrival_s, last_arrival)
            lo, hi = position - base, stop - base
            for a, b in _uncovered(state.spans, lo, hi):
                _copy_payloads(state.buffer[a:b], rows, base + a - start)
                new_total += b - a
            _cover(state.spans, lo, hi)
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
        lost = self.frame_bytes - state.received
        if lost:
            for a, b in _uncovered(state.spans, 0, self.frame_bytes):
                state.buffer[a:b] = 0
            self.stats.incomplete_frames += 1
            self.stats.lost_bytes += lost
        else:
            self.stats.complete_frames += 1
        return AssembledFrame(number, state.buffer, lost, state.first_arrival_s, self._stream, state.last_arrival_s)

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

    def newest_open_frame(self) -> tuple[int, float] | None:
        """(bytes still missing, first arrival) of the newest open frame; None when no frame is open."""
        if not self._open:
            return None
        state = self._open[self._newest()]
        return self.frame_bytes - state.received, state.first_arrival_s

    @property
    def open_frames(self) -> int:
        return len(self._open)
