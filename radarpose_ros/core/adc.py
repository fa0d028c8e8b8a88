"""Raw DCA1000 LVDS words <-> complex ADC cube. No ROS import.

LVDS order of one frame (AWR1843, 2 lanes, complex 16-bit; see
radarpose_msgs/RadarFrame): chirp loop, then chirp slot (TX), then RX, then
pairs of complex samples as four int16 words, ``I0 I1 Q0 Q1`` (IqOrder.I_FIRST)
or ``Q0 Q1 I0 I1`` (IqOrder.Q_FIRST).

The cube is ``[chirp_loops, virtual_channels, samples]`` with virtual channel
``slot * rx_count + rx``.
"""
from __future__ import annotations

import numpy as np

from radarpose_ros.core.radar_config import IqOrder, RadarConfig


def raw_to_cube(words: np.ndarray, config: RadarConfig, dtype: np.dtype = np.complex64) -> np.ndarray:
    """int16 LVDS words of one frame -> complex cube [chirp_loops, virtual_channels, samples]."""
    words = np.asarray(words)
    if words.size != config.samples_per_frame * 2:
        raise ValueError(f"a frame has {config.samples_per_frame * 2} int16 words, got {words.size}")
    # Cast first (a contiguous pass), then one strided copy: faster than the other way round.
    groups = words.astype(np.float32 if dtype == np.complex64 else np.float64).reshape(-1, 2, 2)
    # [sample pairs, (first, second) half of the group, sample in pair]
    if config.iq_order == IqOrder.Q_FIRST:
        groups = groups[:, ::-1, :]  # -> (I, Q)
    # [pairs, sample in pair, (I, Q)]: the memory layout of complex numbers.
    interleaved = np.ascontiguousarray(groups.transpose(0, 2, 1))
    return interleaved.view(dtype).reshape(config.chirp_loops, config.num_virtual_channels,
                                           config.samples_per_chirp)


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
