"""Receiving many UDP datagrams per system call (Linux recvmmsg through ctypes). No ROS import.

At the study's configuration the DCA1000 sends 173 datagrams per frame, 5,200
per second. One ``recvfrom_into`` per datagram costs a system call and a
round of Python bytecode each; ``recvmmsg`` fills up to ``batch`` datagram
slots of one NumPy buffer per call, and the caller then works on whole
columns (sequence numbers, byte counts, source addresses) at once.

Where recvmmsg is not available (not Linux, or a libc without it) the
receiver falls back to ``recvfrom_into`` one datagram at a time, with the
same result layout.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import errno
import select
import socket
import struct
import sys
import time

import numpy as np

MSG_DONTWAIT = 0x40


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
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        function = libc.recvmmsg
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.POINTER(_MMsgHdr), ctypes.c_uint, ctypes.c_int, ctypes.c_void_p]
    function.restype = ctypes.c_int
    return function


_RECVMMSG = _load_recvmmsg()
SOCKADDR_IN_BYTES = 16


class BatchReceiver:
    """Receives up to ``batch`` datagrams of at most ``slot_bytes`` each per call.

    After the first datagram of a burst is ready it waits ``gather_s`` for more.

    ``receive(timeout_s)`` returns the number ``n`` of datagrams; their bytes
    are ``data[:n, :lengths[i]]``, their IPv4 source addresses (as integers in
    host order) ``sources[:n]``. The arrays are reused by the next call.
    """

    def __init__(self, sock: socket.socket, batch: int = 256, slot_bytes: int = 2048, use_recvmmsg: bool = True,
                 gather_s: float = 0.0):
        self.sock = sock
        self.gather_s = gather_s
        self.batch = batch
        self.data = np.zeros((batch, slot_bytes), dtype=np.uint8)
        self.lengths = np.zeros(batch, dtype=np.int64)
        self.sources = np.zeros(batch, dtype=np.uint32)
        self._names = np.zeros((batch, SOCKADDR_IN_BYTES), dtype=np.uint8)
        self._poll = select.poll()
        self._poll.register(sock.fileno(), select.POLLIN)
        self.vectorised = use_recvmmsg and _RECVMMSG is not None
        if self.vectorised:
            self._iov = (_IoVec * batch)()
            self._msgs = (_MMsgHdr * batch)()
            base, name_base = self.data.ctypes.data, self._names.ctypes.data
            for i in range(batch):
                self._iov[i].iov_base = base + i * slot_bytes
                self._iov[i].iov_len = slot_bytes
                header = self._msgs[i].msg_hdr
                header.msg_name = name_base + i * SOCKADDR_IN_BYTES
                header.msg_iov = ctypes.pointer(self._iov[i])
                header.msg_iovlen = 1
            # NumPy views of the headers' msg_len and msg_namelen fields: whole columns
            # are read and reset per call instead of 2 x batch ctypes attribute accesses.
            size = ctypes.sizeof(_MMsgHdr)
            raw = np.frombuffer((ctypes.c_uint8 * (size * batch)).from_address(ctypes.addressof(self._msgs)),
                                dtype=np.uint8).reshape(batch, size)
            length_at = _MMsgHdr.msg_len.offset
            namelen_at = _MMsgHdr.msg_hdr.offset + _MsgHdr.msg_namelen.offset
            self._msg_len = raw[:, length_at:length_at + 4].view(np.uint32)[:, 0]
            self._msg_namelen = raw[:, namelen_at:namelen_at + 4].view(np.uint32)[:, 0]
        self._fallback_view = memoryview(self.data.reshape(-1))

    def receive(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for data, then take what is queued (at most ``batch``)."""
        if not self._poll.poll(int(timeout_s * 1000)):
            return 0
        if self.gather_s:
            # Let the rest of a burst arrive: a DCA1000 sends a frame as ~170 packets
            # within a few milliseconds, and one call for many of them costs far less
            # CPU than one per packet. Adds at most gather_s of latency.
            time.sleep(self.gather_s)
        if self.vectorised:
            return self._receive_many()
        return self._receive_one_by_one()

    def _receive_many(self) -> int:
        self._msg_namelen[:] = SOCKADDR_IN_BYTES
        count = _RECVMMSG(self.sock.fileno(), self._msgs, self.batch, MSG_DONTWAIT, None)
        if count < 0:
            code = ctypes.get_errno()
            if code in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR):
                return 0
            raise OSError(code, f"recvmmsg: {errno.errorcode.get(code, code)}")
        self.lengths[:count] = self._msg_len[:count]
        # sockaddr_in: family (2), port (2, network order), address (4, network order)
        self.sources[:count] = self._names[:count, 4:8].copy().view(">u4").ravel()
        return count

    def _receive_one_by_one(self) -> int:
        slot = self.data.shape[1]
        count = 0
        while count < self.batch:
            try:
                size, sender = self.sock.recvfrom_into(self._fallback_view[count * slot:(count + 1) * slot],
                                                       flags=MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                break
            self.lengths[count] = size
            self.sources[count] = struct.unpack(">I", socket.inet_aton(sender[0]))[0]
            count += 1
        return count


def ipv4_to_int(address: str) -> int:
    return struct.unpack(">I", socket.inet_aton(address))[0]
