"""Raw DCA1000 LVDS words <-> complex ADC cube. No ROS import.

LVDS order of one frame (AWR1843, 2 lanes, complex 16-bit; see
radarpose_msgs/RadarFrame): chirp loop, then chirp slot (TX), then RX, then
pairs of complex samples as four int16 words, ``I0 I1 Q0 Q1`` (IqOrder.I_FIRST)
or ``Q0 Q1 I0 I1`` (IqOrder.Q_FIRST).

The cube is ``[chirp_loops, virtual_channels, samples]`` with virtual channel
``slot * rx_count + rx``.
"""
from __future__ import annotations

import sys

import numpy as np

from radarpose_ros.core.radar_config import IqOrder, RadarConfig


# For each IqOrder, the input word of a group of four that goes to each place of the output
# group I0 Q0 I1 Q1 (two complex numbers).
_TO_COMPLEX_ORDER = {IqOrder.I_FIRST: (0, 2, 1, 3), IqOrder.Q_FIRST: (2, 0, 3, 1)}


def _interleave_groups(words: np.ndarray, order: tuple[int, int, int, int]) -> np.ndarray:
    """int16 words in groups of four, reordered as ``order`` says, with whole-group integer operations:
    each group read as one little-endian uint64, its 16-bit lanes moved by shifts and masks (a few
    contiguous passes, where a transposing copy of 2 x 2 blocks costs several times more)."""
    groups = words.view(np.uint64)
    out = np.zeros_like(groups)
    for lane, source in enumerate(order):
        shift = 16 * (lane - source)
        moved = groups << np.uint64(shift) if shift > 0 else groups >> np.uint64(-shift) if shift < 0 else groups
        out |= moved & np.uint64(0xFFFF << (16 * lane))
    return out.view(np.int16)


def raw_to_cube(words: np.ndarray, config: RadarConfig, dtype: np.dtype = np.complex64) -> np.ndarray:
    """int16 LVDS words of one frame -> complex cube [chirp_loops, virtual_channels, samples]."""
    words = np.asarray(words)
    if words.size != config.samples_per_frame * 2:
        raise ValueError(f"a frame has {config.samples_per_frame * 2} int16 words, got {words.size}")
    real_type = np.float32 if dtype == np.complex64 else np.float64
    shape = (config.chirp_loops, config.num_virtual_channels, config.samples_per_chirp)
    if sys.byteorder == "little":
        interleaved = _interleave_groups(np.ascontiguousarray(words, dtype=np.int16).ravel(),
                                         _TO_COMPLEX_ORDER[IqOrder(config.iq_order)])
        return interleaved.astype(real_type).view(dtype).reshape(shape)
    groups = words.astype(real_type).reshape(-1, 2, 2)  # [sample pairs, half of the group, sample in pair]
    if config.iq_order == IqOrder.Q_FIRST:
        groups = groups[:, ::-1, :]  # -> (I, Q)
    # [pairs, sample in pair, (I, Q)]: the memory layout of complex numbers.
    return np.ascontiguousarray(groups.transpose(0, 2, 1)).view(dtype).reshape(shape)


def cube_to_raw(cube: np.ndarray, config: RadarConfig) -> np.ndarray:
    """Complex cube [chirp_loops, virtual_channels, samples] -> int16 LVDS words (rounded, clipped)."""
    expected = (config.chirp_loops, config.num_virtual_channels, config.samples_per_chirp)
    if cube.shape != expected:
        raise ValueError(f"cube must have shape {expected}, got {cube.shape}")
    flat = cube.reshape(-1, 2)
    real = np.clip(np.rint(flat.real), -32768, 32767).astype(np.int16)
    imag = np.clip(np.rint(flat.imag), -32768, 32767).astype(np.int16)
    pair_a, pair_b = (real, imag) if config.iq_order == IqOrder.I_FIRST else (imag, real)
    return np.concatenate([pair_a, pair_b], axis=1).ravel()
