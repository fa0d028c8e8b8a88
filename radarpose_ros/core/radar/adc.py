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
import numpy.typing as npt

from radarpose_ros.core.radar.config import IqOrder, RadarConfig

# For each IqOrder, the input word of a group of four that goes to each place of the output
# group re0 im0 re1 im1 (two complex numbers).
_TO_COMPLEX_ORDER = {IqOrder.I_FIRST: (0, 2, 1, 3), IqOrder.Q_FIRST: (2, 0, 3, 1)}


def decode_groups(groups: np.ndarray, iq_order: IqOrder, out: np.ndarray) -> None:
    """int16 words in groups of four ``groups`` [..., 4] -> ``out`` [..., 4] float (re0 im0 re1 im1 of the
    group's two complex samples).

    Four strided copies, one per place in the group, each casting as it copies. They beat moving
    16-bit lanes inside uint64 words (twelve whole-array passes with temporaries) and a transposing
    copy of 2 x 2 blocks, most of all when the caches are cold, as they are for a node that waited a
    frame period (docs/benchmarks.md)."""
    for place, word in enumerate(_TO_COMPLEX_ORDER[IqOrder(iq_order)]):
        out[..., place] = groups[..., word]


def raw_to_cube(words: np.ndarray, config: RadarConfig, dtype: npt.DTypeLike = np.complex64) -> np.ndarray:
    """int16 LVDS words of one frame -> complex cube [chirp_loops, virtual_channels, samples]."""
    words = np.asarray(words)
    if words.size != config.samples_per_frame * 2:
        raise ValueError(f"a frame has {config.samples_per_frame * 2} int16 words, got {words.size}")
    real_type = np.float32 if np.dtype(dtype) == np.complex64 else np.float64
    cube = np.empty((config.chirp_loops, config.num_virtual_channels, config.samples_per_chirp), dtype=dtype)
    decode_groups(np.asarray(words, dtype=np.int16).reshape(-1, 4), config.iq_order,
                  cube.view(real_type).reshape(-1, 4))
    return cube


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
