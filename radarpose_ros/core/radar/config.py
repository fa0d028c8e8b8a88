"""TI mmWave SDK ``.cfg`` files -> a typed radar configuration with derived quantities.

No ROS import. The CLI commands read here are those that shape the raw ADC
stream (channelCfg, adcCfg, adcbufCfg, profileCfg, chirpCfg, frameCfg,
lvdsStreamCfg); the demo's on-chip processing commands (cfarCfg, guiMonitor,
...) do not affect raw data and are ignored with a log line.

Argument orders follow the mmWave SDK 3.x user guide:

- ``channelCfg <rxChannelEn> <txChannelEn> <cascading>`` (bit masks)
- ``adcCfg <numADCBits: 0=12, 1=14, 2=16> <adcOutputFmt: 0=real, 1=complex1x, 2=complex2x>``
- ``adcbufCfg <subFrameIdx> <adcOutputFmt: 0=complex, 1=real> <sampleSwap> <chanInterleave> <chirpThreshold>``
- ``profileCfg <id> <startFreq GHz> <idleTime us> <adcStartTime us> <rampEndTime us>
  <txOutPower> <txPhaseShifter> <freqSlopeConst MHz/us> <txStartTime us>
  <numAdcSamples> <digOutSampleRate ksps> <hpfCornerFreq1> <hpfCornerFreq2> <rxGain dB>``
- ``chirpCfg <startIdx> <endIdx> <profileId> <startFreqVar> <freqSlopeVar>
  <idleTimeVar> <adcStartTimeVar> <txEnableMask>``
- ``frameCfg <chirpStartIdx> <chirpEndIdx> <numLoops> <numFrames> <framePeriodicity ms>
  <triggerSelect> <frameTriggerDelay ms>``
- ``lvdsStreamCfg <subFrameIdx> <enableHeader> <dataFmt: 0=off, 1=ADC, 4=CP_ADC_CQ> <enableSW>``
"""
from __future__ import annotations

import dataclasses
import enum
import logging
from pathlib import Path
from typing import Callable

import numpy as np

from radarpose_ros.core.errors import RadarposeError

LOG = logging.getLogger(__name__)

SPEED_OF_LIGHT_M_S = 299_792_458.0
AWR1843_MIN_FREQUENCY_HZ = 76e9
AWR1843_MAX_FREQUENCY_HZ = 81e9
AWR1843_NUM_TX = 3
AWR1843_NUM_RX = 4
AWR1843_MAX_LOOPS = 255
# The profile's limits in mmwavelink's rlProfileCfg_t (the API every .cfg line ends in): digOutSampleRate
# 2000-37500 ksps, freqSlopeConst a signed 16-bit count of 48.279 kHz/us, rampEndTime up to 500000 and
# idleTimeConst up to 524287 counts of 10 ns, adcStartTimeConst up to 4095 counts of 10 ns.
AWR1843_SAMPLE_RATE_HZ = (2e6, 37.5e6)
AWR1843_SLOPE_STEP_HZ_PER_S = 48.279e3 / 1e-6  # one count of freqSlopeConst
AWR1843_MAX_SLOPE_HZ_PER_S = 32767 * AWR1843_SLOPE_STEP_HZ_PER_S
AWR1843_MAX_RAMP_END_S = 5e-3
AWR1843_MAX_IDLE_S = 524287 * 10e-9
AWR1843_MAX_ADC_START_S = 4095 * 10e-9
BYTES_PER_COMPLEX_SAMPLE = 4  # int16 I + int16 Q

# AWR1843BOOST antenna positions in units of half a wavelength, in radar_link
# (y to the left, z up, seen from behind the board looking along boresight).
# RX1..RX4 are a half-wavelength ULA; TX1 and TX3 are 4 half-wavelengths
# (2 wavelengths) apart so that TX1 and TX3 together form an 8-element ULA;
# TX2 sits between them, one half-wavelength higher (TI AWR1843BOOST user
# guide, antenna section; mmWave SDK antGeometry0/1 for xWR18xx).
AWR1843BOOST_RX_AZIMUTH = np.array([0, 1, 2, 3])
AWR1843BOOST_TX_AZIMUTH = np.array([0, 2, 4])
AWR1843BOOST_TX_ELEVATION = np.array([0, 1, 0])

# Commands that only steer the SDK demo's on-chip processing or monitoring.
DEMO_ONLY_COMMANDS = frozenset(
    {
        "lowPower", "guiMonitor", "cfarCfg", "multiObjBeamForming", "clutterRemoval",
        "calibDcRangeSig", "extendedMaxVelocity", "compRangeBiasAndRxChanPhase",
        "measureRangeBiasAndRxChanPhase", "CQRxSatMonitor", "CQSigImgMonitor",
        "analogMonitor", "aoaFovCfg", "cfarFovCfg", "calibData", "bpmCfg",
        "nearFieldCfg", "antGeometry0", "antGeometry1", "antPhaseRot", "fovCfg",
        "compressionCfg", "sensorStop", "sensorStart", "flushCfg", "dfeDataOutputMode",
        "advFrameCfg", "subFrameCfg", "dataLogger", "idlePowerDown",
    }
)


class ConfigError(RadarposeError, ValueError):
    """A .cfg file that cannot describe a raw-data capture: names the line and the rule."""

    def __init__(self, message: str, source: str = "<cfg>", line_number: int | None = None, line: str = ""):
        self.source = source
        self.line_number = line_number
        self.line = line
        where = f"{source}:{line_number}" if line_number is not None else source
        text = f"{where}: {message}"
        if line:
            text += f" (line: '{line.strip()}')"
        super().__init__(text)


class IqOrder(enum.IntEnum):
    """Order of the int16 words of two complex samples on the LVDS stream."""

    I_FIRST = 0  # I0 I1 Q0 Q1 (mmWave Studio; adcbufCfg sampleSwap 0)
    Q_FIRST = 1  # Q0 Q1 I0 I1 (mmWave SDK demo default; adcbufCfg sampleSwap 1)


@dataclasses.dataclass(frozen=True)
class Profile:
    """One profileCfg line, in SI units."""

    profile_id: int
    start_frequency_hz: float
    idle_time_s: float
    adc_start_time_s: float
    ramp_end_time_s: float
    slope_hz_per_s: float
    tx_start_time_s: float
    samples_per_chirp: int
    sample_rate_hz: float
    rx_gain_db: float

    @property
    def sampling_end_s(self) -> float:
        """When the last ADC sample is taken, from the ramp's start (adcStartTime + numAdcSamples /
        digOutSampleRate): at most ``ramp_end_time_s`` on a radar, the samples being taken during the ramp."""
        return self.adc_start_time_s + self.samples_per_chirp / self.sample_rate_hz


@dataclasses.dataclass(frozen=True)
class RadarConfig:
    """The raw-data shape and timing of a capture, with derived quantities.

    ``tx_order[t]`` is the TX antenna (0 = TX1) of chirp slot ``t`` within one
    loop; the ADC cube of one frame is ``[chirp_loops, len(tx_order), rx_count,
    samples_per_chirp]`` and virtual channel ``t * rx_count + r`` is the pair
    (TX ``tx_order[t]``, RX ``r``).
    """

    profile: Profile
    rx_mask: int
    tx_mask: int
    tx_order: tuple[int, ...]
    chirp_loops: int
    frame_period_s: float
    num_frames: int
    iq_order: IqOrder
    complex_output: bool
    lvds_enabled: bool
    source: str = "<cfg>"

    # --- convenient views of the profile ---
    @property
    def samples_per_chirp(self) -> int:
        return self.profile.samples_per_chirp

    @property
    def sample_rate_hz(self) -> float:
        return self.profile.sample_rate_hz

    @property
    def slope_hz_per_s(self) -> float:
        return self.profile.slope_hz_per_s

    @property
    def rx_channels(self) -> tuple[int, ...]:
        return tuple(r for r in range(AWR1843_NUM_RX) if self.rx_mask >> r & 1)

    @property
    def rx_count(self) -> int:
        return len(self.rx_channels)

    @property
    def num_tx_slots(self) -> int:
        return len(self.tx_order)

    @property
    def num_virtual_channels(self) -> int:
        return self.num_tx_slots * self.rx_count

    # --- derived radar quantities ---
    @property
    def sampling_time_s(self) -> float:
        return self.samples_per_chirp / self.sample_rate_hz

    @property
    def sampled_bandwidth_hz(self) -> float:
        """Bandwidth swept while the ADC samples; sets the range resolution."""
        return self.slope_hz_per_s * self.sampling_time_s

    @property
    def ramp_bandwidth_hz(self) -> float:
        return self.slope_hz_per_s * self.profile.ramp_end_time_s

    @property
    def center_frequency_hz(self) -> float:
        """Frequency at the middle of the sampling window."""
        p = self.profile
        return p.start_frequency_hz + self.slope_hz_per_s * (p.adc_start_time_s + self.sampling_time_s / 2)

    @property
    def wavelength_m(self) -> float:
        return SPEED_OF_LIGHT_M_S / self.center_frequency_hz

    @property
    def range_resolution_m(self) -> float:
        return SPEED_OF_LIGHT_M_S / (2 * self.sampled_bandwidth_hz)

    @property
    def max_range_m(self) -> float:
        """Range at the highest beat frequency the ADC can represent.

        Complex sampling represents beat frequencies up to the sample rate,
        real sampling up to half of it. (TI's sensing estimator quotes a
        lower "maximum unambiguous range" by keeping a margin for the IF
        filter's roll-off.)
        """
        if_bandwidth_hz = self.sample_rate_hz if self.complex_output else self.sample_rate_hz / 2
        return if_bandwidth_hz * SPEED_OF_LIGHT_M_S / (2 * self.slope_hz_per_s)

    @property
    def chirp_time_s(self) -> float:
        """Chirp repetition interval of one TX slot: idle time plus ramp end time."""
        return self.profile.idle_time_s + self.profile.ramp_end_time_s

    @property
    def tdm_chirp_interval_s(self) -> float:
        """Time between two chirps of the same TX (TDM-MIMO): one loop of all slots."""
        return self.num_tx_slots * self.chirp_time_s

    @property
    def max_velocity_m_s(self) -> float:
        """Largest unambiguous radial speed with TDM-MIMO: lambda / (4 * T_loop)."""
        return self.wavelength_m / (4 * self.tdm_chirp_interval_s)

    @property
    def velocity_resolution_m_s(self) -> float:
        """lambda / (2 * loops * T_loop)."""
        return self.wavelength_m / (2 * self.chirp_loops * self.tdm_chirp_interval_s)

    @property
    def active_frame_time_s(self) -> float:
        return self.chirp_loops * self.tdm_chirp_interval_s

    @property
    def duty_cycle(self) -> float:
        return self.active_frame_time_s / self.frame_period_s

    @property
    def frame_rate_hz(self) -> float:
        return 1.0 / self.frame_period_s

    @property
    def chirps_per_frame(self) -> int:
        return self.chirp_loops * self.num_tx_slots

    @property
    def samples_per_frame(self) -> int:
        """Complex samples in one frame."""
        return self.chirps_per_frame * self.rx_count * self.samples_per_chirp

    @property
    def bytes_per_frame(self) -> int:
        """Bytes of one frame on the LVDS stream (16-bit I and Q per complex sample)."""
        return self.samples_per_frame * BYTES_PER_COMPLEX_SAMPLE

    @property
    def lvds_data_rate_bit_s(self) -> float:
        return self.bytes_per_frame * 8 / self.frame_period_s

    # --- virtual array ---
    def virtual_array(self) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth_index, elevation_index) of every virtual channel, in half wavelengths.

        Both arrays have shape [num_virtual_channels]; channel ``t * rx_count + r``.
        Azimuth grows along +y (left), elevation along +z (up), on the AWR1843BOOST.
        """
        tx = np.asarray(self.tx_order)
        rx = np.asarray(self.rx_channels)
        azimuth = (AWR1843BOOST_TX_AZIMUTH[tx][:, None] + AWR1843BOOST_RX_AZIMUTH[rx][None, :]).ravel()
        elevation = np.repeat(AWR1843BOOST_TX_ELEVATION[tx], len(rx))
        return azimuth.astype(np.int16), elevation.astype(np.int16)

    def azimuth_ula_channels(self) -> np.ndarray:
        """Virtual channels forming the longest half-wavelength ULA in the bottom row, sorted by position.

        With TX1 + TX3 (any order) this is the 8-element row of the study.
        """
        return longest_ula(*self.virtual_array())

    def elevation_pairs(self) -> np.ndarray:
        """Pairs (lower channel, upper channel) at the same azimuth, shape [P, 2]."""
        azimuth, elevation = self.virtual_array()
        pairs = []
        for upper in np.flatnonzero(elevation > 0):
            lower = np.flatnonzero((elevation == elevation[upper] - 1) & (azimuth == azimuth[upper]))
            if lower.size:
                pairs.append((int(lower[0]), int(upper)))
        return np.array(pairs, dtype=np.int64).reshape(-1, 2)

    def summary(self) -> dict[str, float | int | str | list[int]]:
        """The derived table printed by ``radarpose inspect``."""
        azimuth, elevation = self.virtual_array()
        return {
            "source": self.source,
            "start_frequency_ghz": self.profile.start_frequency_hz / 1e9,
            "slope_mhz_per_us": self.slope_hz_per_s / 1e12,
            "sample_rate_ksps": self.sample_rate_hz / 1e3,
            "samples_per_chirp": self.samples_per_chirp,
            "idle_time_us": self.profile.idle_time_s * 1e6,
            "adc_start_time_us": self.profile.adc_start_time_s * 1e6,
            "ramp_end_time_us": self.profile.ramp_end_time_s * 1e6,
            "chirp_loops": self.chirp_loops,
            "tx_order": [t + 1 for t in self.tx_order],
            "rx_channels": [r + 1 for r in self.rx_channels],
            "virtual_channels": self.num_virtual_channels,
            "iq_order": self.iq_order.name,
            "sampled_bandwidth_ghz": self.sampled_bandwidth_hz / 1e9,
            "center_frequency_ghz": self.center_frequency_hz / 1e9,
            "wavelength_mm": self.wavelength_m * 1e3,
            "range_resolution_m": self.range_resolution_m,
            "max_range_m": self.max_range_m,
            "chirp_time_us": self.chirp_time_s * 1e6,
            "tdm_chirp_interval_us": self.tdm_chirp_interval_s * 1e6,
            "max_velocity_m_s": self.max_velocity_m_s,
            "velocity_resolution_m_s": self.velocity_resolution_m_s,
            "frame_period_ms": self.frame_period_s * 1e3,
            "frame_rate_hz": self.frame_rate_hz,
            "active_frame_time_ms": self.active_frame_time_s * 1e3,
            "duty_cycle": self.duty_cycle,
            "bytes_per_frame": self.bytes_per_frame,
            "lvds_data_rate_mbit_s": self.lvds_data_rate_bit_s / 1e6,
            "virtual_azimuth_index": azimuth.tolist(),
            "virtual_elevation_index": elevation.tolist(),
            "azimuth_ula_channels": self.azimuth_ula_channels().tolist(),
        }


def longest_ula(azimuth_index: np.ndarray, elevation_index: np.ndarray) -> np.ndarray:
    """Channels of the longest run of consecutive azimuth positions in the bottom row (elevation 0),
    one channel per position, sorted by position."""
    azimuth_index, elevation_index = np.asarray(azimuth_index), np.asarray(elevation_index)
    row = np.flatnonzero(elevation_index == 0)
    order = row[np.argsort(azimuth_index[row], kind="stable")]
    _, first = np.unique(azimuth_index[order], return_index=True)
    order = order[first]
    breaks = np.flatnonzero(np.diff(azimuth_index[order]) != 1) + 1
    return max(np.split(order, breaks), key=len)


# ----------------------------------------------------------------------------
# Parsing
# ----------------------------------------------------------------------------

@dataclasses.dataclass
class _Line:
    number: int
    text: str
    command: str
    args: list[str]


def _numbers(line: _Line, count: int, source: str, kinds: str) -> list[float]:
    """Parse exactly ``count`` numeric args; ``kinds`` has 'i' (int) or 'f' (float) per arg."""
    if len(line.args) < count:
        raise ConfigError(
            f"{line.command} needs {count} arguments, got {len(line.args)}", source, line.number, line.text
        )
    values: list[float] = []
    for index, (arg, kind) in enumerate(zip(line.args[:count], kinds)):
        try:
            value = int(arg, 0) if kind == "i" else float(arg)
            if not np.isfinite(value):
                raise ValueError
            values.append(value)
        except ValueError:
            wanted = "an integer" if kind == "i" else "a finite number"
            raise ConfigError(
                f"{line.command} argument {index + 1} must be {wanted}, got '{arg}'", source, line.number, line.text
            ) from None
    return values


def _tokenize(text: str) -> list[_Line]:
    lines = []
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.split("%", 1)[0].strip()
        if not stripped:
            continue
        words = stripped.split()
        lines.append(_Line(number, raw, words[0], words[1:]))
    return lines


def parse_cfg_text(text: str, source: str = "<cfg>", iq_order: IqOrder | None = None,
                   log: Callable[[str], None] | None = None) -> RadarConfig:
    """Parse the text of a mmWave SDK .cfg into a validated RadarConfig.

    ``iq_order`` overrides the order derived from adcbufCfg's sampleSwap.
    Raises ConfigError naming the line and rule broken.
    """
    log = log or LOG.info
    lines = _tokenize(text)
    first: dict[str, _Line] = {}
    profiles: dict[int, tuple[Profile, _Line]] = {}
    chirps: dict[int, tuple[int, int, _Line]] = {}  # chirp index -> (profile id, tx mask, line)
    ignored: list[str] = []

    for line in lines:
        cmd = line.command
        if cmd in ("channelCfg", "adcCfg", "adcbufCfg", "frameCfg", "lvdsStreamCfg"):
            if cmd in first:
                raise ConfigError(f"{cmd} appears twice (first on line {first[cmd].number})", source, line.number, line.text)
            first[cmd] = line
        elif cmd == "profileCfg":
            v = _numbers(line, 14, source, "iffffffffiifff")
            profile = Profile(
                profile_id=int(v[0]), start_frequency_hz=v[1] * 1e9, idle_time_s=v[2] * 1e-6,
                adc_start_time_s=v[3] * 1e-6, ramp_end_time_s=v[4] * 1e-6, slope_hz_per_s=v[7] * 1e12,
                tx_start_time_s=v[8] * 1e-6, samples_per_chirp=int(v[9]), sample_rate_hz=v[10] * 1e3,
                rx_gain_db=v[13],
            )
            if profile.profile_id in profiles:
                raise ConfigError(f"profile {profile.profile_id} is defined twice", source, line.number, line.text)
            profiles[profile.profile_id] = (profile, line)
        elif cmd == "chirpCfg":
            v = _numbers(line, 8, source, "iiiffffi")
            start, end = int(v[0]), int(v[1])
            if end < start:
                raise ConfigError("chirpCfg end index is before its start index", source, line.number, line.text)
            for index in range(start, end + 1):
                if index in chirps:
                    raise ConfigError(f"chirp {index} is configured twice", source, line.number, line.text)
                chirps[index] = (int(v[2]), int(v[7]), line)
        elif cmd in DEMO_ONLY_COMMANDS:
            ignored.append(cmd)
        else:
            log(f"{source}:{line.number}: unknown command '{cmd}' ignored")
    if ignored:
        log(f"{source}: ignored {len(ignored)} demo-only commands that do not shape raw data "
            f"({', '.join(sorted(set(ignored)))})")

    for required in ("channelCfg", "adcCfg", "frameCfg"):
        if required not in first:
            raise ConfigError(f"required command {required} is missing", source)
    if not profiles:
        raise ConfigError("required command profileCfg is missing", source)
    if not chirps:
        raise ConfigError("required command chirpCfg is missing", source)

    # channelCfg
    line = first["channelCfg"]
    rx_mask, tx_mask, _ = (int(x) for x in _numbers(line, 3, source, "iii"))
    if not 0 < rx_mask < 1 << AWR1843_NUM_RX:
        raise ConfigError(f"channelCfg RX mask {rx_mask} must enable some of RX1..RX{AWR1843_NUM_RX} (1..15)",
                          source, line.number, line.text)
    if not 0 < tx_mask < 1 << AWR1843_NUM_TX:
        raise ConfigError(f"channelCfg TX mask {tx_mask} must enable some of TX1..TX{AWR1843_NUM_TX} (1..7)",
                          source, line.number, line.text)

    # adcCfg
    line = first["adcCfg"]
    bits, adc_fmt = (int(x) for x in _numbers(line, 2, source, "ii"))
    if bits != 2:
        raise ConfigError("adcCfg numADCBits must be 2 (16-bit): the DCA1000 raw path carries 16-bit samples",
                          source, line.number, line.text)
    if adc_fmt not in (0, 1, 2):
        raise ConfigError(f"adcCfg adcOutputFmt must be 0, 1 or 2, got {adc_fmt}", source, line.number, line.text)
    if adc_fmt == 0:
        raise ConfigError("adcCfg adcOutputFmt 0 (real) is not supported: radarpose processes complex samples",
                          source, line.number, line.text)
    complex_output = True

    # adcbufCfg -> I/Q order
    derived_iq = IqOrder.Q_FIRST
    if "adcbufCfg" in first:
        line = first["adcbufCfg"]
        v = _numbers(line, 5, source, "iiiii")
        if v[1] != 0:
            raise ConfigError("adcbufCfg adcOutputFmt must be 0 (complex) to match adcCfg", source, line.number, line.text)
        derived_iq = IqOrder.Q_FIRST if v[2] == 1 else IqOrder.I_FIRST

    # frameCfg
    line = first["frameCfg"]
    v = _numbers(line, 7, source, "iiiifii")
    chirp_start, chirp_end, loops, num_frames = int(v[0]), int(v[1]), int(v[2]), int(v[3])
    frame_period_s = v[4] * 1e-3
    if chirp_end < chirp_start:
        raise ConfigError("frameCfg chirpEndIdx is before chirpStartIdx", source, line.number, line.text)
    if not 1 <= loops <= AWR1843_MAX_LOOPS:
        raise ConfigError(f"frameCfg numLoops must be 1..{AWR1843_MAX_LOOPS}, got {loops}", source, line.number, line.text)
    if frame_period_s <= 0:
        raise ConfigError("frameCfg framePeriodicity must be positive", source, line.number, line.text)
    frame_line = line

    tx_order: list[int] = []
    profile_ids = set()
    for index in range(chirp_start, chirp_end + 1):
        if index not in chirps:
            raise ConfigError(f"frameCfg uses chirp {index}, which no chirpCfg defines", source, frame_line.number,
                              frame_line.text)
        profile_id, mask, chirp_line = chirps[index]
        if profile_id not in profiles:
            raise ConfigError(f"chirpCfg uses profile {profile_id}, which no profileCfg defines", source,
                              chirp_line.number, chirp_line.text)
        if mask == 0 or mask & (mask - 1):
            raise ConfigError(
                f"chirpCfg txEnableMask {mask} must enable exactly one TX (TDM-MIMO); simultaneous TX (BPM) is not supported",
                source, chirp_line.number, chirp_line.text)
        if mask >= 1 << AWR1843_NUM_TX:
            raise ConfigError(f"chirpCfg txEnableMask {mask} names TX{mask.bit_length()}; the AWR1843 has TX1..TX3",
                              source, chirp_line.number, chirp_line.text)
        if mask & ~tx_mask:
            raise ConfigError(f"chirpCfg uses TX{mask.bit_length()}, which channelCfg does not enable (TX mask {tx_mask})",
                              source, chirp_line.number, chirp_line.text)
        tx_order.append(mask.bit_length() - 1)
        profile_ids.add(profile_id)
    if len(profile_ids) != 1:
        raise ConfigError(f"the chirps of a frame use several profiles {sorted(profile_ids)}; radarpose needs one",
                          source, frame_line.number, frame_line.text)
    if len(set(tx_order)) != len(tx_order):
        LOG.warning("%s: a TX is used by several chirp slots of a loop (%s); their virtual channels overlap",
                    source, [t + 1 for t in tx_order])
    profile, profile_line = profiles[profile_ids.pop()]

    # profile rules
    def profile_error(message: str) -> ConfigError:
        return ConfigError(message, source, profile_line.number, profile_line.text)

    if profile.samples_per_chirp <= 0 or profile.sample_rate_hz <= 0 or profile.slope_hz_per_s <= 0:
        raise profile_error("numAdcSamples, digOutSampleRate and freqSlopeConst must be positive")
    if profile.samples_per_chirp % 2:
        raise profile_error("numAdcSamples must be even: the LVDS stream carries samples in pairs")
    low, high = AWR1843_SAMPLE_RATE_HZ
    if not low <= profile.sample_rate_hz <= high:
        raise profile_error(f"digOutSampleRate {profile.sample_rate_hz / 1e3:g} ksps is outside the device's "
                            f"{low / 1e3:g}-{high / 1e3:g} ksps")
    if not 0.5 * AWR1843_SLOPE_STEP_HZ_PER_S <= profile.slope_hz_per_s <= AWR1843_MAX_SLOPE_HZ_PER_S:
        raise profile_error(f"freqSlopeConst {profile.slope_hz_per_s / 1e12:g} MHz/us is outside the device's "
                            f"{AWR1843_SLOPE_STEP_HZ_PER_S / 1e12:g}-{AWR1843_MAX_SLOPE_HZ_PER_S / 1e12:.0f} MHz/us")
    for name, value, limit in (("rampEndTime", profile.ramp_end_time_s, AWR1843_MAX_RAMP_END_S),
                               ("idleTime", profile.idle_time_s, AWR1843_MAX_IDLE_S),
                               ("adcStartTime", profile.adc_start_time_s, AWR1843_MAX_ADC_START_S)):
        if value > limit + 1e-12:
            raise profile_error(f"{name} {value * 1e6:g} us is above the device's {limit * 1e6:g} us")
    sampling_end_s = profile.sampling_end_s
    if sampling_end_s > profile.ramp_end_time_s + 1e-12:
        raise profile_error(
            f"ramp too short for the samples: adcStartTime + numAdcSamples / digOutSampleRate = "
            f"{sampling_end_s * 1e6:.2f} us exceeds rampEndTime {profile.ramp_end_time_s * 1e6:.2f} us")
    if not AWR1843_MIN_FREQUENCY_HZ <= profile.start_frequency_hz < AWR1843_MAX_FREQUENCY_HZ:
        raise profile_error(f"startFreq {profile.start_frequency_hz / 1e9:g} GHz is outside the AWR1843's 76-81 GHz band")
    sampled_stop_hz = profile.start_frequency_hz + profile.slope_hz_per_s * sampling_end_s
    if sampled_stop_hz > AWR1843_MAX_FREQUENCY_HZ + 1e3:
        raise profile_error(f"the ADC samples up to {sampled_stop_hz / 1e9:.3f} GHz, above the AWR1843's 81 GHz")
    ramp_stop_hz = profile.start_frequency_hz + profile.slope_hz_per_s * profile.ramp_end_time_s
    if ramp_stop_hz > AWR1843_MAX_FREQUENCY_HZ + 1e3:
        log(f"{source}:{profile_line.number}: the ramp runs on to {ramp_stop_hz / 1e9:.3f} GHz after the "
            "samples are taken, above 81 GHz; check the device accepts it")

    lvds_enabled = False
    if "lvdsStreamCfg" in first:
        line = first["lvdsStreamCfg"]
        v = _numbers(line, 4, source, "iiii")
        lvds_enabled = int(v[2]) in (1, 4)
    if not lvds_enabled:
        log(f"{source}: lvdsStreamCfg does not stream ADC data; the DCA1000 receives nothing unless "
            "mmWave Studio drives the radar")

    config = RadarConfig(
        profile=profile, rx_mask=rx_mask, tx_mask=tx_mask, tx_order=tuple(tx_order), chirp_loops=loops,
        frame_period_s=frame_period_s, num_frames=num_frames,
        iq_order=iq_order if iq_order is not None else derived_iq,
        complex_output=complex_output, lvds_enabled=lvds_enabled, source=source,
    )
    if config.active_frame_time_s > frame_period_s:
        raise ConfigError(
            f"frame too short for its chirps: {loops} loops x {len(tx_order)} chirps x "
            f"{config.chirp_time_s * 1e6:.2f} us = {config.active_frame_time_s * 1e3:.3f} ms exceeds "
            f"framePeriodicity {frame_period_s * 1e3:.3f} ms", source, frame_line.number, frame_line.text)
    return config


def load_cfg(path: str | Path, iq_order: IqOrder | None = None,
             log: Callable[[str], None] | None = None) -> RadarConfig:
    """Read and parse a .cfg file; a missing or unreadable file is a ConfigError too."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise ConfigError("file not found", str(path)) from None
    except UnicodeDecodeError:
        raise ConfigError("not a text file (invalid UTF-8)", str(path)) from None
    except OSError as error:
        raise ConfigError(f"cannot read: {error.strerror}", str(path)) from None
    return parse_cfg_text(text, source=str(path), iq_order=iq_order, log=log)


def format_summary(config: RadarConfig) -> str:
    """The derived table as aligned text."""
    rows = []
    for key, value in config.summary().items():
        if isinstance(value, float):
            text = f"{value:.6g}"
        else:
            text = str(value)
        rows.append(f"{key:<26} {text}")
    return "\n".join(rows)

