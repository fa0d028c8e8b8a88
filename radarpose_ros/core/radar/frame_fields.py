"""The fields of a radarpose_msgs/RadarFrame, for any message class (rclpy or rosbags). No ROS import.

One mapping between RadarConfig + raw words and the message, used by the live
conversion (radarpose_ros.ros.conversions) and by bag writers alike.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from radarpose_ros.core.radar.config import (
    AWR1843_MAX_ADC_START_S,
    AWR1843_MAX_FREQUENCY_HZ,
    AWR1843_MAX_IDLE_S,
    AWR1843_MAX_RAMP_END_S,
    AWR1843_MAX_SLOPE_HZ_PER_S,
    AWR1843_MIN_FREQUENCY_HZ,
    AWR1843_NUM_RX,
    AWR1843_NUM_TX,
    AWR1843_SAMPLE_RATE_HZ,
    AWR1843_SLOPE_STEP_HZ_PER_S,
    IqOrder,
    Profile,
    RadarConfig,
)


def radar_frame_fields(samples: np.ndarray, config: RadarConfig, frame_number: int,
                       lost_bytes: int = 0) -> dict[str, Any]:
    """Every RadarFrame field but the header; sequences as NumPy arrays. ValueError on a size mismatch."""
    samples = np.asarray(samples)
    if samples.dtype != np.int16:
        raise ValueError(f"raw samples must be int16, got {samples.dtype}")
    expected = config.samples_per_frame * 2
    if samples.size != expected:
        raise ValueError(f"a frame of this configuration has {expected} int16 words, got {samples.size}")
    p = config.profile
    return {
        "frame_number": int(frame_number),
        "samples_per_chirp": config.samples_per_chirp,
        "chirp_loops": config.chirp_loops,
        "tx_order": np.asarray(config.tx_order, dtype=np.uint8),
        "rx_count": config.rx_count,
        "sample_rate_hz": p.sample_rate_hz,
        "slope_hz_per_s": p.slope_hz_per_s,
        "start_frequency_hz": p.start_frequency_hz,
        "idle_time_s": p.idle_time_s,
        "adc_start_time_s": p.adc_start_time_s,
        "ramp_end_time_s": p.ramp_end_time_s,
        "frame_period_s": config.frame_period_s,
        "iq_order": int(config.iq_order),
        "samples": np.ascontiguousarray(samples.ravel(), dtype="<i2"),
        "lost_bytes": int(lost_bytes),
        "complete": lost_bytes == 0,
    }


MAX_FRAME_PERIOD_S = 60.0  # far beyond any live use; a longer period is a corrupt field


def _check_layout(msg: Any) -> None:
    """ValueError naming the first field of a RadarFrame that no radar could have sent."""
    for name in ("sample_rate_hz", "slope_hz_per_s", "frame_period_s", "start_frequency_hz"):
        value = float(getattr(msg, name))
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"RadarFrame {name} is {value}; it must be a positive number")
    for name in ("idle_time_s", "adc_start_time_s", "ramp_end_time_s"):
        value = float(getattr(msg, name))
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"RadarFrame {name} is {value}; it must be 0 or more")
    limits = {"sample_rate_hz": AWR1843_SAMPLE_RATE_HZ, "slope_hz_per_s": (0.5 * AWR1843_SLOPE_STEP_HZ_PER_S, AWR1843_MAX_SLOPE_HZ_PER_S),
              "idle_time_s": (0.0, AWR1843_MAX_IDLE_S), "adc_start_time_s": (0.0, AWR1843_MAX_ADC_START_S),
              "ramp_end_time_s": (0.0, AWR1843_MAX_RAMP_END_S), "frame_period_s": (0.0, MAX_FRAME_PERIOD_S)}
    for name, (low, high) in limits.items():
        value = float(getattr(msg, name))
        if not low <= value <= high * (1 + 1e-6):
            raise ValueError(f"RadarFrame {name} is {value:g}; the AWR1843's is {low:g} to {high:g}")
    if not AWR1843_MIN_FREQUENCY_HZ <= float(msg.start_frequency_hz) < AWR1843_MAX_FREQUENCY_HZ:
        raise ValueError(f"RadarFrame start_frequency_hz {float(msg.start_frequency_hz) / 1e9:g} GHz is outside "
                         "the AWR1843's 76-81 GHz band")
    bad_tx = [int(t) for t in msg.tx_order if int(t) >= AWR1843_NUM_TX]
    if bad_tx:
        raise ValueError(f"RadarFrame tx_order names TX index {bad_tx[0]}; the AWR1843 has 0..{AWR1843_NUM_TX - 1}")
    if int(msg.rx_count) > AWR1843_NUM_RX:
        raise ValueError(f"RadarFrame rx_count {msg.rx_count}; the AWR1843 has {AWR1843_NUM_RX} receivers")
    if int(msg.samples_per_chirp) % 2:
        raise ValueError(f"RadarFrame samples_per_chirp {msg.samples_per_chirp} is odd (LVDS carries pairs)")


def config_from_frame(msg: Any) -> RadarConfig:
    """The RadarConfig a RadarFrame (any message class with its fields) describes. ValueError if empty."""
    if msg.rx_count == 0 or msg.samples_per_chirp == 0 or msg.chirp_loops == 0 or len(msg.tx_order) == 0:
        raise ValueError("RadarFrame has an empty layout (rx_count, samples_per_chirp, chirp_loops, tx_order)")
    if msg.iq_order not in (IqOrder.I_FIRST, IqOrder.Q_FIRST):
        raise ValueError(f"RadarFrame iq_order {msg.iq_order} is not one of IQ_ORDER_*")
    _check_layout(msg)
    profile = Profile(
        profile_id=0, start_frequency_hz=float(msg.start_frequency_hz), idle_time_s=float(msg.idle_time_s),
        adc_start_time_s=float(msg.adc_start_time_s), ramp_end_time_s=float(msg.ramp_end_time_s),
        slope_hz_per_s=float(msg.slope_hz_per_s), tx_start_time_s=0.0, samples_per_chirp=int(msg.samples_per_chirp),
        sample_rate_hz=float(msg.sample_rate_hz), rx_gain_db=0.0,
    )
    # As load_cfg: the samples are taken during the ramp (so a chirp lasts at least its sampling time, and the
    # velocity bins are finite).
    if profile.sampling_end_s > profile.ramp_end_time_s + 1e-12:
        raise ValueError(f"RadarFrame ramp_end_time_s {profile.ramp_end_time_s * 1e6:g} us is shorter than "
                         f"adc_start_time_s + samples_per_chirp / sample_rate_hz = {profile.sampling_end_s * 1e6:.2f} "
                         "us: the samples do not fit in the ramp")
    tx_order = tuple(int(t) for t in msg.tx_order)
    tx_mask = 0
    for t in tx_order:
        tx_mask |= 1 << t
    return RadarConfig(
        profile=profile, rx_mask=(1 << int(msg.rx_count)) - 1, tx_mask=tx_mask, tx_order=tx_order,
        chirp_loops=int(msg.chirp_loops), frame_period_s=float(msg.frame_period_s), num_frames=0,
        iq_order=IqOrder(int(msg.iq_order)), complex_output=True, lvds_enabled=True, source="RadarFrame",
    )
