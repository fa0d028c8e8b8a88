"""DCA1000 / mmWave Studio ``adc_data.bin`` files, no ROS import.

Such a file is the raw LVDS byte stream of a capture with nothing around it:
frame after frame of int16 words in LVDS order (see core.radar.adc), so its meaning
comes from the .cfg it was captured with. A trailing partial frame (a capture
stopped mid-frame) is reported and left out.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.radar.config import RadarConfig


class AdcBinError(RadarposeError, ValueError):
    """A .bin file that does not fit its configuration."""


def read_bin_frames(path: str | Path, config: RadarConfig) -> np.ndarray:
    """Memory-mapped int16 words of every whole frame: shape [frames, words_per_frame]."""
    path = Path(path)
    if path.is_dir():
        inside = sorted(p.name for p in path.glob("*.bin"))
        hint = f" (it holds {', '.join(inside[:4])}{', ...' if len(inside) > 4 else ''})" if inside else ""
        raise AdcBinError(f"{path}: a folder, not a .bin file{hint}; give the capture's adc_data.bin itself")
    if not path.is_file():
        raise AdcBinError(f"{path}: file not found")
    size = path.stat().st_size
    frames, rest = divmod(size, config.bytes_per_frame)
    if frames == 0:
        raise AdcBinError(f"{path}: {size} bytes is less than one frame of {config.bytes_per_frame} bytes "
                          f"({config.source}); wrong .cfg?")
    words = config.bytes_per_frame // 2
    data = np.memmap(path, dtype="<i2", mode="r", shape=(frames, words))
    data.trailing_bytes = rest  # type: ignore[attr-defined]
    return data


def write_bin(path: str | Path, frames: np.ndarray) -> None:
    """Write int16 LVDS words (any shape) as an adc_data.bin byte stream."""
    np.ascontiguousarray(frames, dtype="<i2").tofile(str(path))


def bin_file_source(path: str | Path, config: RadarConfig):
    """A fake-DCA frame source replaying an adc_data.bin file in a loop."""
    frames = read_bin_frames(path, config)
    return lambda k: frames[k % frames.shape[0]].tobytes()
