"""Pairing by time stamp, vectorised. No ROS import."""
from __future__ import annotations

import numpy as np


def nearest_in_time(reference_ns, query_ns, max_slop_s: float) -> np.ndarray:
    """For every query stamp, the index of the nearest reference stamp, or -1 when it is farther than
    ``max_slop_s``. Reference stamps need not be sorted; indices refer to their original order."""
    reference = np.asarray(reference_ns, dtype=np.int64)
    query = np.asarray(query_ns, dtype=np.int64)
    if reference.size == 0:
        return np.full(query.shape, -1, dtype=np.int64)
    order = np.argsort(reference, kind="stable")
    ordered = reference[order]
    right = np.clip(np.searchsorted(ordered, query), 0, len(ordered) - 1)
    left = np.clip(right - 1, 0, len(ordered) - 1)
    pick = np.where(np.abs(ordered[left] - query) <= np.abs(ordered[right] - query), left, right)
    best = order[pick]
    best[np.abs(reference[best] - query) > max_slop_s * 1e9] = -1
    return best
