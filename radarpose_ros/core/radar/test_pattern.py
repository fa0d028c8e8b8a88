"""A deterministic raw-frame test pattern: one point target, no ROS import.

Used by the smoke demo and tests until the full simulator exists. The beat
tone of a target at ``range_m`` and azimuth ``azimuth_rad`` is synthesised per
virtual channel, with the TDM-MIMO chirp timing of the configuration and
complex Gaussian noise, then quantised to int16 LVDS words.
"""
from __future__ import annotations

import numpy as np

from radarpose_ros.core.radar.adc import cube_to_raw
from radarpose_ros.core.radar.config import SPEED_OF_LIGHT_M_S, RadarConfig


def point_target_cube(config: RadarConfig, range_m: float, velocity_m_s: float = 0.0,
                      azimuth_rad: float = 0.0, elevation_rad: float = 0.0, amplitude: float = 1000.0,
                      noise_std: float = 10.0, frame_index: int = 0,
                      rng: np.random.Generator | None = None) -> np.ndarray:
    """Complex cube [chirp_loops, virtual_channels, samples] of one point target plus noise."""
    rng = rng or np.random.default_rng(frame_index)
    n = np.arange(config.samples_per_chirp)
    beat_hz = 2 * range_m * config.slope_hz_per_s / SPEED_OF_LIGHT_M_S
    fast_time = np.exp(2j * np.pi * beat_hz * n / config.sample_rate_hz)
    # Slow time: each chirp's start, loop-major then TX slot, from the frame start.
    loops = np.arange(config.chirp_loops)[:, None]
    slots = np.arange(config.num_tx_slots)[None, :]
    chirp_start_s = frame_index * config.frame_period_s + loops * config.tdm_chirp_interval_s + slots * config.chirp_time_s
    doppler = np.exp(4j * np.pi * velocity_m_s * chirp_start_s / config.wavelength_m)  # [loops, slots]
    azimuth, elevation = config.virtual_array()
    u_y = np.cos(elevation_rad) * np.sin(azimuth_rad)
    u_z = np.sin(elevation_rad)
    steering = np.exp(1j * np.pi * (azimuth * u_y + elevation * u_z))  # half-wavelength units
    phase0 = np.exp(4j * np.pi * range_m / config.wavelength_m)
    per_chirp = np.repeat(doppler, config.rx_count, axis=1) * steering[None, :]  # [loops, channels]
    cube = amplitude * phase0 * per_chirp[:, :, None] * fast_time[None, None, :]
    noise = rng.standard_normal(cube.shape) + 1j * rng.standard_normal(cube.shape)
    return (cube + noise_std / np.sqrt(2) * noise).astype(np.complex64)


def point_target_frame(config: RadarConfig, range_m: float, **kwargs) -> np.ndarray:
    """int16 LVDS words of one frame of a point target (see point_target_cube)."""
    return cube_to_raw(point_target_cube(config, range_m, **kwargs), config)


def pattern_frame_source(config: RadarConfig, range_m: float = 2.0, cycle: int = 8, **kwargs):
    """A fake-DCA frame source (frame index -> LVDS bytes) cycling through ``cycle`` precomputed frames.

    Frame ``k`` is ``point_target_frame(config, range_m, frame_index=k % cycle, **kwargs)``.
    """
    frames = [point_target_frame(config, range_m, frame_index=k, **kwargs).tobytes() for k in range(cycle)]
    return lambda k: frames[k % cycle]
