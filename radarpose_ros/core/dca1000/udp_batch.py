"""Receiving many UDP datagrams per system call (Linux recvmmsg through ctypes). No ROS import.

At the study's configuration the DCA1000 sends 173 datagrams per frame, 5,200
per second. One ``recvfrom_into`` per datagram costs a system call and a
round of Python bytecode each; ``recvmmsg`` fills up to ``batch`` datagram
slots per call, and the caller then works on whole columns at once. The
columns (lengths, source addresses, arrival times) are NumPy views of the
very structures the kernel writes, so a call costs no Python work per
datagram.

Each datagram is scattered (one iovec each) into a row of ``headers`` (its
first ``header_bytes``) and a row of ``payloads`` (the next
``payload_bytes``); anything longer goes to a scratch buffer, so ``lengths``
still tells an oversized datagram. ``payloads`` is one contiguous array: the
payloads of back-to-back packets of a stream lie in it just as their bytes
lie in the stream, and the headers a caller tests lie close together.

Arrival times are the kernel's (``SO_TIMESTAMPNS``: when the datagram reached
the socket, on the CLOCK_REALTIME that ``time.time()`` reads), so a datagram
that waited in the receive buffer while the receiver slept is still stamped
with its true arrival. (Linux turns receive timestamping on for the whole stack
when the first socket asks for it, in deferred work: datagrams in the first
moments after that are stamped when they are read instead.)

Where recvmmsg is not available (not Linux, or a libc without it) the
receiver falls back to ``recvfrom_into`` one datagram at a time, with the
same result layout and the time of the call as arrival.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import errno
import select
import socket
import sys
import time

import numpy as np

MSG_DONTWAIT = 0x40
SO_TIMESTAMPNS = 35  # = SCM_TIMESTAMPNS; the same on every Linux architecture (asm-generic/socket.h)
SOCKADDR_IN_BYTES = 16
OVERFLOW_BYTES = 2048  # room past header and payload, so that an oversized datagram shows its length
CONTROL_BYTES = 32  # CMSG_SPACE(sizeof(struct timespec)) on 64-bit Linux: a 16-byte header, then the timespec


class _IoVec(ctypes.Structure):
    _fields_ = [("iov_base", ctypes.c_void_p), ("iov_len", ctypes.c_size_t)]


class _MsgHdr(ctypes.Structure):
    _fields_ = [("msg_name", ctypes.c_void_p), ("msg_namelen", ctypes.c_uint32),
                ("msg_iov", ctypes.POINTER(_IoVec)), ("msg_iovlen", ctypes.c_size_t),
                ("msg_control", ctypes.c_void_p), ("msg_controllen", ctypes.c_size_t),
                ("msg_flags", ctypes.c_int)]


class _MMsgHdr(ctypes.Structure):
    _fields_ = [("msg_hdr", _MsgHdr), ("msg_len", ctypes.c_uint)]


def _load_recvmmsg():
    if not sys.platform.startswith("linux") or ctypes.sizeof(ctypes.c_void_p) != 8:
        return None  # the control-message layout below is 64-bit Linux's
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        function = libc.recvmmsg
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.POINTER(_MMsgHdr), ctypes.c_uint, ctypes.c_int, ctypes.c_void_p]
    function.restype = ctypes.c_int
    return function


_RECVMMSG = _load_recvmmsg()


def name_this_thread(name: str) -> None:
    """Give the calling thread an OS-level name (Linux, at most 15 bytes): ``top -H`` and
    /proc/<pid>/task/*/comm then show which thread takes the CPU. Best effort."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def ipv4_word(address: str) -> int:
    """An IPv4 address as ``BatchReceiver.sources`` holds it: its four bytes read as a native uint32."""
    return int.from_bytes(socket.inet_aton(address), sys.byteorder)


def _column(raw: np.ndarray, offset: int, dtype) -> np.ndarray:
    """Column view of the field at byte ``offset`` of every row of ``raw`` (uint8 [rows, row_bytes])."""
    size = np.dtype(dtype).itemsize
    return raw[:, offset:offset + size].view(dtype)[:, 0]


class BatchReceiver:
    """Receives up to ``batch`` datagrams per call, each split into a header and a payload.

    ``receive(timeout_s)`` returns the number ``n`` of datagrams. Datagram ``i``
    has ``lengths[i]`` bytes: the first ``header_bytes`` of them in
    ``headers[i]``, the next ``payload_bytes`` in ``payloads[i]`` (``rows``
    joins the two), from the address ``sources[i]`` (see ``ipv4_word``),
    arrived at ``arrival_s(i)``. The arrays are reused by the next call.
    """

    def __init__(self, sock: socket.socket, batch: int = 256, header_bytes: int = 10, payload_bytes: int = 1456,
                 use_recvmmsg: bool = True):
        self.sock = sock
        self.batch = batch
        self.header_bytes = header_bytes
        self.headers = np.zeros((batch, -(-header_bytes // 8) * 8), dtype=np.uint8)  # rows 8-byte aligned
        self.payloads = np.zeros((batch, payload_bytes), dtype=np.uint8)
        self._overflow = np.zeros(OVERFLOW_BYTES, dtype=np.uint8)  # the rest of oversized datagrams, not kept
        self._names = np.zeros((batch, SOCKADDR_IN_BYTES), dtype=np.uint8)
        self._control = np.zeros((batch, CONTROL_BYTES), dtype=np.uint8)
        # sockaddr_in: family (2), port (2), address (4, network order): compared as raw words
        self.sources = _column(self._names, 4, np.uint32)
        self._stamp_sec = _column(self._control, 16, np.int64)
        self._stamp_nsec = _column(self._control, 24, np.int64)
        self._poll = select.poll()
        self._poll.register(sock.fileno(), select.POLLIN)
        self.vectorised = use_recvmmsg and _RECVMMSG is not None
        self.timestamped = False
        self._call_time_s = 0.0
        if self.vectorised:
            try:
                sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
                self.timestamped = True
            except OSError:
                pass
            self._iov = (_IoVec * (3 * batch))()
            self._msgs = (_MMsgHdr * batch)()
            name_base, control_base = self._names.ctypes.data, self._control.ctypes.data
            for i in range(batch):
                parts = ((self.headers[i].ctypes.data, header_bytes), (self.payloads[i].ctypes.data, payload_bytes),
                         (self._overflow.ctypes.data, OVERFLOW_BYTES))
                for j, (address, size) in enumerate(parts):
                    self._iov[3 * i + j].iov_base, self._iov[3 * i + j].iov_len = address, size
                header = self._msgs[i].msg_hdr
                header.msg_name = name_base + i * SOCKADDR_IN_BYTES
                header.msg_iov = ctypes.pointer(self._iov[3 * i])
                header.msg_iovlen = 3
                if self.timestamped:
                    header.msg_control = control_base + i * CONTROL_BYTES
            # NumPy views of the headers' fields that the kernel writes (or reads) per datagram:
            # whole columns are read and reset per call instead of ctypes attribute accesses.
            size = ctypes.sizeof(_MMsgHdr)
            raw = np.frombuffer(memoryview((ctypes.c_uint8 * (size * batch)).from_address(
                ctypes.addressof(self._msgs))), dtype=np.uint8).reshape(batch, size)
            self.lengths = _column(raw, _MMsgHdr.msg_len.offset, np.uint32)
            self._namelen = _column(raw, _MMsgHdr.msg_hdr.offset + _MsgHdr.msg_namelen.offset, np.uint32)
            self._controllen = _column(raw, _MMsgHdr.msg_hdr.offset + _MsgHdr.msg_controllen.offset, np.uint64)
        else:
            self.lengths = np.zeros(batch, dtype=np.uint32)
            self._fallback = bytearray(header_bytes + payload_bytes + OVERFLOW_BYTES)

    def rows(self, index: np.ndarray) -> np.ndarray:
        """Datagrams ``index`` whole again, header then payload: uint8 [len(index), header + payload bytes]
        (a copy; bytes past a datagram's length are left over from earlier ones)."""
        return np.concatenate((self.headers[index, :self.header_bytes], self.payloads[index]), axis=1)

    def receive(self, timeout_s: float, expect_data: bool = False) -> int:
        """Wait up to ``timeout_s`` for data, then take what is queued (at most ``batch``).

        ``expect_data``: data is probably queued already (the caller slept while
        it came), so take it first and wait only if there was none: one system
        call instead of two."""
        if expect_data and self.vectorised:
            self._call_time_s = time.time()
            count = self._receive_many()
            if count:
                return count
        if not self._poll.poll(int(timeout_s * 1000)):
            return 0
        self._call_time_s = time.time()
        if self.vectorised:
            return self._receive_many()
        return self._receive_one_by_one()

    def arrival_s(self, i: int) -> float:
        """When datagram ``i`` of the last call reached the socket (the call's time if the kernel did not say)."""
        if self.timestamped and self._controllen[i] >= CONTROL_BYTES:
            return int(self._stamp_sec[i]) + int(self._stamp_nsec[i]) * 1e-9
        return self._call_time_s

    def arrivals_s(self, n: int) -> np.ndarray:
        """``arrival_s(i)`` for datagrams 0..n-1, as float64 seconds."""
        if not self.timestamped:
            return np.full(n, self._call_time_s)
        stamps = self._stamp_sec[:n] + self._stamp_nsec[:n] * 1e-9
        return np.where(self._controllen[:n] >= CONTROL_BYTES, stamps, self._call_time_s)

    def _receive_many(self) -> int:
        self._namelen[:] = SOCKADDR_IN_BYTES
        if self.timestamped:
            self._controllen[:] = CONTROL_BYTES
        count = _RECVMMSG(self.sock.fileno(), self._msgs, self.batch, MSG_DONTWAIT, None)
        if count < 0:
            code = ctypes.get_errno()
            if code in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR):
                return 0
            raise OSError(code, f"recvmmsg: {errno.errorcode.get(code, code)}")
        return count

    def _receive_one_by_one(self) -> int:
        header, payload = self.header_bytes, self.payloads.shape[1]
        received = np.frombuffer(self._fallback, dtype=np.uint8)
        count = 0
        while count < self.batch:
            try:
                size, sender = self.sock.recvfrom_into(self._fallback, flags=MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                break
            self.headers[count, :header] = received[:header]
            self.payloads[count] = received[header:header + payload]
            self.lengths[count] = size
            self.sources[count] = ipv4_word(sender[0])
            count += 1
        return count
