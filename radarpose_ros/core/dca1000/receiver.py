"""The DCA1000 data port: datagrams in, assembled frames out. No ROS import.

``StreamReceiver`` is the whole receive path of ``dca1000_ingest`` (and of the
ingest benchmark's ROS-free receiver): many datagrams per system call
(core.dca1000.udp_batch), packets from other addresses and malformed ones counted and
ignored, the rest placed by byte count (core.dca1000.assembler).

**Gathering.** While the radar chirps, the DCA1000 sends a frame's ~170
packets spread over the active frame time (7 ms at the study's configuration),
so a receiver that wakes whenever data is ready wakes a dozen times per frame,
and each wake costs the same fixed work however few packets it brings (on a
virtual machine whose CPU idles between wakes, several times the work's warm
cost). The receiver learns how long a frame's packets take and how far apart
frames begin (from the kernel's arrival stamps of complete frames) and, after
each wake, sleeps until shortly before the current (or next) frame's expected
end: ``lead`` (30 %) of the frame's duration early, then a third of that
(``next_wake_s``), and takes the last ``settle_bytes`` of a frame as they
come. So it wakes about three times per frame instead of 15, and is awake
before the frame's last packet arrives: latency from the last packet is the
same as without gathering (docs/benchmarks.md). Data never waits for a
prediction to be right: the kernel buffers what arrives during a sleep, and a
wrong estimate costs only wake-ups or a little time.
"""
from __future__ import annotations

import os
import platform
import socket
import sys
import time

import numpy as np

from radarpose_ros.core.dca1000.assembler import AssembledFrame, FrameAssembler, shifted
from radarpose_ros.core.dca1000.protocol import (
    DATA_HEADER_BYTES,
    MAX_PAYLOAD_BYTES,
    data_header_columns,
    data_packet_headers,
)
from radarpose_ros.core.dca1000.udp_batch import BatchReceiver


def open_data_socket(host_ip: str, port: int, receive_buffer_bytes: int) -> tuple[socket.socket, int]:
    """(A non-blocking UDP socket bound to host_ip:port, the receive buffer the kernel granted, bytes).
    Raises OSError (closed socket) when it cannot bind."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if not _force_receive_buffer(sock, receive_buffer_bytes):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
        granted = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) // 2  # Linux reports double
        sock.bind((host_ip, port))
    except OSError:
        sock.close()
        raise
    sock.setblocking(False)
    return sock, granted


# SO_RCVBUFFORCE (Linux's asm-generic/socket.h, which x86 and ARM use; Python's socket module does not name it)
_SO_RCVBUFFORCE = 33 if sys.platform.startswith("linux") and platform.machine() in (
    "x86_64", "aarch64", "arm64", "armv7l", "armv8l", "i686") else None


def _force_receive_buffer(sock: socket.socket, size: int) -> bool:
    """Ask for ``size`` bytes past net.core.rmem_max (SO_RCVBUFFORCE), which only a process with
    CAP_NET_ADMIN (root, outside most containers) may do; False where it may not, or the option is unknown."""
    if _SO_RCVBUFFORCE is None:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_RCVBUFFORCE, size)
    except OSError:  # EPERM without the capability
        return False
    return True


def kernel_udp_drops(sock: socket.socket) -> int | None:
    """Datagrams the kernel dropped for this socket (receive buffer full), from /proc/net/udp; None where
    that table is not readable (not Linux) or does not list the socket."""
    try:
        inode = os.fstat(sock.fileno()).st_ino
        with open("/proc/net/udp") as table:
            next(table)
            for line in table:
                fields = line.split()
                if len(fields) >= 13 and int(fields[9]) == inode:
                    return int(fields[12])
    except (OSError, ValueError, StopIteration):
        return None
    return None


def is_ipv4(text: str) -> bool:
    """A dotted-quad IPv4 address (no host names: the ingest binds and filters by address)."""
    try:
        return socket.inet_aton(text) is not None and text.count(".") == 3
    except OSError:
        return False


def next_wake_s(now_s: float, newest: tuple[int, float] | None, last_frame_start_s: float | None,
                duration_s: float | None, period_s: float | None, settle_bytes: int, lead: float) -> float | None:
    """When to look at the socket next, or None for: as soon as data is ready.

    ``newest``: (bytes missing, first arrival) of the frame being received;
    ``last_frame_start_s``: first arrival of the last frame released complete;
    ``duration_s``, ``period_s``: how long a frame's packets take and how far
    apart frames start (None while unknown). While a frame lacks more than
    ``settle_bytes``, the answer is before its expected end: ``lead`` of its
    duration early or, when that has passed, a third of that early; with no
    frame open, the same before the end of the next frame.
    Never later than one frame period from now.
    """
    if duration_s is None or period_s is None:
        return None
    early = lead * duration_s
    if newest is not None:
        missing, started = newest
        if missing <= settle_bytes:
            return None
        end = started + duration_s
    elif last_frame_start_s is not None:
        end = last_frame_start_s + period_s + duration_s
    else:
        return None
    for wake in (end - early, end - early / 3):  # past the first point of wake-up: one closer to the end
        if wake - now_s >= 1e-4:
            return min(wake, now_s + period_s)
    return None


_STEP = np.uint64(1 + (MAX_PAYLOAD_BYTES << 32))  # from one full packet's key to the next's


class StreamReceiver:
    """Receives a DCA1000 data stream from ``source`` (``udp_batch.ipv4_word``) into ``assembler``.

    ``receive(timeout_s)`` waits for data, takes what is queued, and returns the
    frames it completed (or released incomplete), in order; when the stream has
    been quiet for ``stale_timeout_s``, the frames still open. Frames are stamped
    with the kernel's arrival times of their first and last packets.
    """

    def __init__(self, sock: socket.socket, source: int, assembler: FrameAssembler, gather: bool = True,
                 lead: float = 0.3, settle_bytes: int = 8 * MAX_PAYLOAD_BYTES, batch: int = 256,
                 use_recvmmsg: bool = True, stale_timeout_s: float = 0.5):
        if not 0.0 <= lead < 1.0:
            raise ValueError("lead must be in [0, 1)")
        self.batch = BatchReceiver(sock, batch=batch, header_bytes=DATA_HEADER_BYTES, payload_bytes=MAX_PAYLOAD_BYTES,
                                   use_recvmmsg=use_recvmmsg)
        self.source = source
        self.assembler = assembler
        self.gather = gather
        self.lead = lead
        self.settle_bytes = settle_bytes
        self.stale_timeout_s = stale_timeout_s
        self.frame_duration_s: float | None = None  # first to last packet of the last complete frame
        self.frame_period_s: float | None = None  # between the starts of the last two complete frames
        self._last_frame_start_s: float | None = None
        self._wake_at_s: float | None = None  # when the next receive should look at the socket
        self.foreign_packets = 0
        self.invalid_packets = 0
        self.wakeups = 0  # receive calls that brought data
        self.clean_batches = 0  # of those, batches that took the fast path
        self.gathered_s = 0.0  # total time slept to gather
        self._sequences, self._counts_low, self._counts_high = data_header_columns(self.batch.headers)
        self._keys = self.batch.headers[:, 0:8].view("<u8")[:, 0]  # sequence | byte count's low word << 32

    def receive(self, timeout_s: float) -> list[AssembledFrame]:
        """Wait up to ``timeout_s`` for data; without data, what ``FrameAssembler.expire`` releases.
        Raises OSError if the socket fails.

        With gathering, the wait begins with the sleep planned at the end of the
        previous call (never longer than ``timeout_s``); frames go back to the
        caller as soon as they are complete, never after a sleep.
        """
        slept = False
        if self._wake_at_s is not None:
            pause = min(self._wake_at_s - time.time(), timeout_s)
            self._wake_at_s = None
            if pause > 0:
                time.sleep(pause)
                self.gathered_s += pause
                timeout_s -= pause
                slept = True
        n = self.batch.receive(max(timeout_s, 0.0), expect_data=slept)
        if n == 0:
            self._last_frame_start_s = None  # the stream paused: wake on its next packet
            return self.assembler.expire(time.time(), self.stale_timeout_s)
        self.wakeups += 1
        frames = self._assemble_clean(n)
        if frames is None:
            frames = self._assemble(n)
        else:
            self.clean_batches += 1
        for frame in frames:
            if frame.complete:
                if self._last_frame_start_s is not None:
                    self.frame_period_s = frame.first_arrival_s - self._last_frame_start_s
                self.frame_duration_s = frame.last_arrival_s - frame.first_arrival_s
                self._last_frame_start_s = frame.first_arrival_s
        if self.gather and n < self.batch.batch:  # a full batch: more is queued already, take it now
            self._wake_at_s = next_wake_s(time.time(), self.assembler.newest_open_frame(), self._last_frame_start_s,
                                          self.frame_duration_s, self.frame_period_s, self.settle_bytes, self.lead)
        return frames

    def _assemble_clean(self, n: int) -> list[AssembledFrame] | None:
        """The fast path, for a batch of back-to-back packets from the card: None if the batch is not one.

        Back to back: consecutive sequence numbers and byte counts, every
        payload full but the last of a run (the card's last packet before a
        pause may be short): a batch is one or a few such runs. The test is a
        handful of whole-batch operations on one 64-bit word per packet, its
        sequence number and the low word of its byte count, which step by
        ``_STEP`` from a full packet to the next (modulo 2**64, so a byte count
        passing 4 GiB, which carries into its high word, still steps evenly).
        """
        batch = self.batch
        if (batch.sources[:n] != self.source).any():
            return None
        lengths = batch.lengths[:n]
        keys = self._keys[:n]
        breaks = np.flatnonzero(keys[1:] - keys[:-1] != _STEP).tolist()
        # Every packet full but those just before a break and the last; a break only a short packet explains.
        if np.count_nonzero(lengths[:-1] != DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES) != len(breaks):
            return None
        last_size = int(lengths[-1])
        if not DATA_HEADER_BYTES < last_size <= DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES:
            return None
        for b in breaks:
            short = int(lengths[b]) - DATA_HEADER_BYTES
            if short <= 0 or int(keys[b + 1] - keys[b]) != 1 + (short << 32):
                return None  # a gap, a duplicate, a swap: the careful path
        frames = []
        first = 0
        for last in [b + 1 for b in breaks] + [n]:
            byte_count = int(self._counts_low[first]) | int(self._counts_high[first]) << 32
            frames += self.assembler.add_run(batch.payloads[first:last], byte_count, int(self._sequences[first]),
                                             shifted(batch.arrival_s, first),
                                             int(lengths[last - 1]) - DATA_HEADER_BYTES)
            first = last
        return frames

    def _assemble(self, n: int) -> list[AssembledFrame]:
        """Any batch: foreign and malformed datagrams counted and left out, the rest placed."""
        batch = self.batch
        sizes = batch.lengths[:n].astype(np.int64)
        accepted = batch.sources[:n] == self.source
        valid = accepted & (sizes > DATA_HEADER_BYTES) & (sizes <= DATA_HEADER_BYTES + MAX_PAYLOAD_BYTES)
        n_accepted, n_valid = int(accepted.sum()), int(valid.sum())
        self.foreign_packets += n - n_accepted
        self.invalid_packets += n_accepted - n_valid
        if n_valid == 0:
            return []
        index = np.flatnonzero(valid)
        data = batch.rows(index)
        sequences, byte_counts = data_packet_headers(data)
        arrivals = batch.arrivals_s(n)[index]
        return self.assembler.add_batch(data, sizes[index] - DATA_HEADER_BYTES, byte_counts, sequences,
                                        lambda i: float(arrivals[i]))
