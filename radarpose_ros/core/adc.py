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
    quads = words.reshape(-1, 4)
    first, second = (quads[:, 0:2], quads[:, 2:4])
    real, imag = (first, second) if config.iq_order == IqOrder.I_FIRST else (second, first)
    cube = np.empty(quads.shape[0] * 2, dtype=dtype)
    cube.real = real.ravel()
    cube.imag = imag.ravel()
    return cube.reshape(config.chirp_loops, config.num_virtual_channels, config.samples_per_chirp)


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
