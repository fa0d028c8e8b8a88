"""`radarpose calibrate`: a board's channel calibration from a recording of a corner reflector.

Reads the raw frames (/radar/adc) of a bag, hands them to core.dsp.calibration.measure and writes the
result as a file that range_doppler's ``calibration`` parameter (and ``radarpose evaluate
--calibration``) takes; docs/calibration.md says how to record one with a real board.
"""
from __future__ import annotations

import numpy as np

from radarpose_ros.core.dsp.calibration import CalibrationError, Measurement, measure
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.frame_fields import config_from_frame
from radarpose_ros.offline.bags import read_messages
from radarpose_ros.topics import Topic

ADC = Topic.ADC


def calibrate_bag(bag: str, reflector_range_m: float, search_m: float = 0.3, topic: str = ADC,
                  max_frames: int = 300) -> tuple[Measurement, int]:
    """(The measurement over the first ``max_frames`` whole frames of ``topic``, frames skipped as
    incomplete). CalibrationError (or bags.BagError) names what is wrong."""
    if not (np.isfinite(reflector_range_m) and reflector_range_m > 0):
        raise CalibrationError(f"the reflector range must be a positive distance in metres, got {reflector_range_m}")
    if not (np.isfinite(search_m) and search_m > 0):
        raise CalibrationError(f"the search window must be a positive distance in metres, got {search_m}")
    state = {"config": None, "layout": None, "skipped": 0}

    def cubes():
        taken = 0
        for _, _, msg in read_messages(bag, (topic,)):
            if not msg.complete:
                state["skipped"] += 1
                continue
            try:
                config = config_from_frame(msg)
                cube = raw_to_cube(np.asarray(msg.samples), config)
            except ValueError as error:
                raise CalibrationError(f"{bag}: frame {msg.frame_number} cannot be read: {error}") from None
            layout = (config.profile, config.tx_order, config.rx_count, config.chirp_loops)
            if state["layout"] is None:
                state["config"], state["layout"] = config, layout
            elif layout != state["layout"]:
                raise CalibrationError(f"{bag}: the radar configuration changes at frame {msg.frame_number}; "
                                       "record the reflector with one configuration")
            yield cube
            taken += 1
            if taken == max_frames:
                return

    frames = list(cubes())
    if not frames:
        raise CalibrationError(f"{bag}: no whole radar frames on {topic}" +
                               (f" ({state['skipped']} incomplete ones)" if state["skipped"] else ""))
    return measure(frames, state["config"], reflector_range_m, search_m), state["skipped"]
