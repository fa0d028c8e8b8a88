"""Recorded raw radar data -> bags of radarpose_msgs/RadarFrame on /radar/adc. No ROS import.

- ``adc_data.bin`` (DCA1000 CLI / mmWave Studio) with the .cfg it was captured with;
- the study's HDF5 layout (h5py, an optional dependency)::

      /Sensors/TI_Radar/Data/Frame_<i>/frame_data     [channels, chirp loops, samples], complex
      /Sensors/TI_Radar/Parameters/profileCfg/<arg>    startFreq (GHz), idleTime, adcStartTime,
                                                       rampEndTime (us), freqSlopeConst (MHz/us),
                                                       numAdcSamples, digOutSampleRate (ksps)
      /Sensors/TI_Radar/Parameters/frameCfg/<arg>      numLoops, framePeriodicity (ms)

  ``frame_data`` may be a complex array, a compound of real and imaginary
  parts (``real``/``imag`` or ``r``/``i``), or real numbers with a leading or
  trailing axis of two (real, imaginary). Parameters may be datasets or
  attributes of their group. The TX order is not stored: it defaults to the
  study's (TX1, TX2, TX3 for 12 channels; TX1, TX3 for 8).
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.radar.adc import cube_to_raw
from radarpose_ros.core.radar.adc_bin import read_bin_frames
from radarpose_ros.core.radar.config import ConfigError, RadarConfig, load_cfg, parse_cfg_text
from radarpose_ros.core.radar.frame_fields import radar_frame_fields
from radarpose_ros.offline.bags import BagWriter, header, message_class, stamp
from radarpose_ros.topics import Topic

ADC_TOPIC = Topic.ADC
FRAME_TYPE = "radarpose_msgs/msg/RadarFrame"
DEFAULT_TX_ORDER = {4: (1,), 8: (1, 3), 12: (1, 2, 3)}


class RawImportError(RadarposeError, RuntimeError):
    """A recording that cannot be imported; names the file and the cause."""


def radar_frame_message(words: np.ndarray, config: RadarConfig, stamp_ns: int, frame_number: int,
                        frame_id: str = "radar_link", lost_bytes: int = 0):
    """A rosbags RadarFrame message (recorded or simulated: its last packet is stamped as its first)."""
    RadarFrame = message_class(FRAME_TYPE)
    return RadarFrame(header=header(stamp_ns, frame_id), last_packet_stamp=stamp(stamp_ns),
                      **radar_frame_fields(words, config, frame_number, lost_bytes))


def _write_frames(out: str | Path, frames, config: RadarConfig, start_ns: int, frame_id: str, storage: str) -> int:
    period_ns = int(round(config.frame_period_s * 1e9))
    count = 0
    with BagWriter(out, storage=storage) as writer:
        writer.add_topic(ADC_TOPIC, FRAME_TYPE)
        for index, words in enumerate(frames):
            stamp_ns = start_ns + index * period_ns
            writer.write(ADC_TOPIC, stamp_ns, radar_frame_message(words, config, stamp_ns, index, frame_id))
            count += 1
    return count


def import_bin(bin_path: str | Path, cfg_path: str | Path, out: str | Path, start_ns: int | None = None,
               frame_id: str = "radar_link", storage: str = "mcap", log=None) -> int:
    """adc_data.bin + .cfg -> bag; frames stamped from ``start_ns`` (default: the file's mtime). A trailing
    partial frame (a capture stopped mid-frame) is left out and said so through ``log`` (one line)."""
    config = load_cfg(cfg_path)
    frames = read_bin_frames(bin_path, config)
    if start_ns is None:
        start_ns = int(os.stat(bin_path).st_mtime * 1e9)
    rest = getattr(frames, "trailing_bytes", 0)
    if rest and log is not None:
        log(f"{bin_path}: the last {rest} bytes are a partial frame ({rest / config.bytes_per_frame:.1%} of "
            f"{config.bytes_per_frame} bytes): left out")
    return _write_frames(out, frames, config, start_ns, frame_id, storage)


# ---------------------------------------------------------------------------
# HDF5
# ---------------------------------------------------------------------------

_PROFILE_ARGS = ("startFreq", "idleTime", "adcStartTime", "rampEndTime", "freqSlopeConst", "numAdcSamples",
                 "digOutSampleRate")
_FRAME_ARGS = ("numLoops", "framePeriodicity")


def _parameter(group, name: str, path: str):
    if name in group.attrs:
        value = group.attrs[name]
    elif name in group:
        value = group[name][()]
    else:
        raise RawImportError(f"{path}: parameter {group.name}/{name} is missing")
    return float(np.asarray(value).ravel()[0])


def _complex_cube(dataset, path: str) -> np.ndarray:
    data = dataset[()]
    if data.dtype.names:
        names = set(data.dtype.names)
        for real, imag in (("real", "imag"), ("r", "i"), ("re", "im")):
            if {real, imag} <= names:
                return data[real] + 1j * data[imag]
        raise RawImportError(f"{path}: {dataset.name} has fields {sorted(names)}, not real and imaginary parts")
    if np.iscomplexobj(data):
        return data
    if data.ndim == 4 and data.shape[0] == 2:
        return data[0] + 1j * data[1]
    if data.ndim == 4 and data.shape[-1] == 2:
        return data[..., 0] + 1j * data[..., 1]
    raise RawImportError(f"{path}: {dataset.name} of shape {data.shape} and type {data.dtype} is not a complex "
                       "[channels, chirps, samples] cube")


def hdf5_config(h5, path: str, tx_order: tuple[int, ...] | None, channels: int) -> RadarConfig:
    """A validated RadarConfig from the study's HDF5 parameters (through the .cfg parser's rules)."""
    try:
        params = h5["Sensors/TI_Radar/Parameters"]
        profile = {name: _parameter(params["profileCfg"], name, path) for name in _PROFILE_ARGS}
        frame = {name: _parameter(params["frameCfg"], name, path) for name in _FRAME_ARGS}
    except KeyError as error:
        raise RawImportError(f"{path}: no parameter group {error}") from None
    if tx_order is None:
        tx_order = DEFAULT_TX_ORDER.get(channels)
        if tx_order is None:
            raise RawImportError(f"{path}: {channels} channels; give the TX order (--tx-order)")
    rx_count = channels // len(tx_order)
    if rx_count * len(tx_order) != channels or not 1 <= rx_count <= 4:
        raise RawImportError(f"{path}: {channels} channels do not fit TX order {tx_order}")
    tx_mask = sum(1 << (t - 1) for t in set(tx_order))
    lines = [f"channelCfg {(1 << rx_count) - 1} {tx_mask} 0", "adcCfg 2 1", "adcbufCfg -1 0 0 1 1",
             "profileCfg 0 {startFreq:g} {idleTime:g} {adcStartTime:g} {rampEndTime:g} 0 0 {freqSlopeConst:g} 1 "
             "{numAdcSamples:.0f} {digOutSampleRate:.0f} 0 0 30".format(**profile)]
    lines += [f"chirpCfg {i} {i} 0 0 0 0 0 {1 << (t - 1)}" for i, t in enumerate(tx_order)]
    lines.append(f"frameCfg 0 {len(tx_order) - 1} {frame['numLoops']:.0f} 0 {frame['framePeriodicity']:g} 1 0")
    try:
        return parse_cfg_text("\n".join(lines), source=f"{path} parameters", log=lambda _: None)
    except ConfigError as error:
        raise RawImportError(str(error)) from None


def import_hdf5(h5_path: str | Path, out: str | Path, tx_order: tuple[int, ...] | None = None,
                start_ns: int | None = None, frame_id: str = "radar_link", storage: str = "mcap") -> int:
    """The study's HDF5 capture -> bag of RadarFrame (I_FIRST words, rounded to int16)."""
    try:
        import h5py
    except ImportError:
        raise RawImportError("import-hdf5 needs h5py (pip install h5py)") from None
    path = str(h5_path)
    try:
        h5 = h5py.File(path, "r")
    except (OSError, ValueError) as error:
        raise RawImportError(f"{path}: not a readable HDF5 file ({error})") from None
    with h5:
        try:
            data = h5["Sensors/TI_Radar/Data"]
        except KeyError:
            raise RawImportError(f"{path}: no group /Sensors/TI_Radar/Data") from None
        names = sorted((n for n in data if re.fullmatch(r"Frame_\d+", n)), key=lambda n: int(n.split("_")[1]))
        if not names:
            raise RawImportError(f"{path}: /Sensors/TI_Radar/Data has no Frame_<i> groups")
        first = _complex_cube(data[names[0]]["frame_data"], path)
        config = hdf5_config(h5, path, tx_order, first.shape[0])
        expected = (config.num_virtual_channels, config.chirp_loops, config.samples_per_chirp)

        def frames():
            for name in names:
                try:
                    cube = _complex_cube(data[name]["frame_data"], path)
                except KeyError:
                    raise RawImportError(f"{path}: {name} has no frame_data") from None
                if cube.shape != expected:
                    raise RawImportError(f"{path}: {name}/frame_data has shape {cube.shape}; the parameters give "
                                       f"{expected} [channels, chirps, samples]")
                yield cube_to_raw(np.transpose(cube, (1, 0, 2)), config)

        if start_ns is None:
            start_ns = int(os.stat(path).st_mtime * 1e9)
        # A bad frame stops the import there; the frames before it stay in the (valid) bag.
        return _write_frames(out, frames(), config, start_ns, frame_id, storage)
