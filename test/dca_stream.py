"""Test helper: a DCA1000 byte stream with a ledger of what was delivered."""
from __future__ import annotations

import numpy as np

from radarpose_ros.core.dca1000.protocol import MAX_PAYLOAD_BYTES


def stream_bytes(frames: int, frame_bytes: int, seed: int = 0) -> np.ndarray:
    """Random bytes without zeros, so that zero-filled gaps are visible."""
    rng = np.random.default_rng(seed)
    return rng.integers(1, 256, size=frames * frame_bytes, dtype=np.uint8)


def impaired_packets(stream: np.ndarray, loss: float, duplicate: float, reorder: int, seed: int = 1):
    """(sequence, byte_count, payload) in arrival order, and the delivered-byte mask.

    Packets are dropped with probability ``loss``, repeated with probability
    ``duplicate``, and displaced by up to ``reorder`` positions.
    """
    rng = np.random.default_rng(seed)
    offsets = np.arange(0, stream.size, MAX_PAYLOAD_BYTES)
    packets = [(i + 1, int(o), stream[o:o + MAX_PAYLOAD_BYTES].tobytes()) for i, o in enumerate(offsets)]
    delivered = np.zeros(stream.size, dtype=bool)
    out = []
    for packet in packets:
        if rng.random() < loss:
            continue
        out.append(packet)
        delivered[packet[1]:packet[1] + len(packet[2])] = True
        if rng.random() < duplicate:
            out.append(packet)
    if reorder:
        keys = np.arange(len(out)) + rng.uniform(0, reorder, size=len(out))
        out = [out[i] for i in np.argsort(keys, kind="stable")]
    return out, delivered
