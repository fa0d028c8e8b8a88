"""Per-virtual-channel calibration of the radar: measured from a corner reflector, read from TI's .cfg
line, applied to the range-Doppler maps. No ROS import.

Every receive path of a real board adds its own gain and phase (trace lengths, the RF front end), so the
channels of a target on boresight differ although the geometry says they should be equal; left alone,
the angles are biased and smeared. A calibration is one complex coefficient per (TX antenna, RX antenna)
pair that multiplies that virtual channel, and a range bias (metres) subtracted from every range.

Order and format are TI's (mmWave SDK ``compRangeBiasAndRxChanPhase``)::

    compRangeBiasAndRxChanPhase <rangeBias> <re(tx0,rx0)> <im(tx0,rx0)> <re(tx0,rx1)> ... <im(tx2,rx3)>

the 12 pairs ordered x[tx][rx] by antenna number (TX1 = tx 0, RX1 = rx 0), whatever order the chirps of
a frame use; ``for_config`` maps them onto the channels of the ADC cube (``RadarConfig``: channel
``t * rx_count + r`` is TX ``tx_order[t]`` with the r-th enabled RX).

``measure`` finds the coefficients as TI's ``measureRangeBiasAndRxChanPhase`` does: the reflector's
range bin (the strongest within a search window around its known range), each channel's complex value
there averaged over the frames, and coefficients that bring every channel to the phase of zero and the
magnitude of the weakest (so none is larger than 1, as TI's Q15 format needs).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.radar.config import AWR1843_NUM_RX, AWR1843_NUM_TX, RadarConfig

TI_COMMAND = "compRangeBiasAndRxChanPhase"
PAIRS = AWR1843_NUM_TX * AWR1843_NUM_RX


class CalibrationError(RadarposeError, ValueError):
    """A calibration file, .cfg line or measurement that cannot be used; the message names it."""


@dataclasses.dataclass(frozen=True)
class ChannelCalibration:
    """``coefficients`` [12] complex, x[tx][rx] by antenna number; ``range_bias_m`` subtracted from ranges."""

    coefficients: np.ndarray
    range_bias_m: float = 0.0

    def __post_init__(self):
        c = np.asarray(self.coefficients, dtype=np.complex128).ravel()
        if c.size != PAIRS:
            raise CalibrationError(f"a calibration has {PAIRS} coefficients (3 TX x 4 RX), got {c.size}")
        if not np.all(np.isfinite(c)) or not np.isfinite(self.range_bias_m):
            raise CalibrationError("a calibration coefficient or the range bias is not finite")
        if np.any(np.abs(c) == 0):
            raise CalibrationError(f"calibration coefficient of channel {tx_rx_name(int(np.flatnonzero(c == 0)[0]))} "
                                   "is zero: it would blank that channel")
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "range_bias_m", float(self.range_bias_m))

    @classmethod
    def identity(cls) -> "ChannelCalibration":
        return cls(np.ones(PAIRS, dtype=np.complex128), 0.0)

    @property
    def is_identity(self) -> bool:
        return self.range_bias_m == 0.0 and bool(np.all(self.coefficients == 1))

    def for_config(self, config: RadarConfig) -> np.ndarray:
        """Coefficient of every virtual channel of ``config``'s cube, complex64 [num_virtual_channels]."""
        tx = np.repeat(np.asarray(config.tx_order), config.rx_count)
        rx = np.tile(np.asarray(config.rx_channels), config.num_tx_slots)
        return self.coefficients[tx * AWR1843_NUM_RX + rx].astype(np.complex64)

    def phases_deg(self) -> np.ndarray:
        return np.degrees(np.angle(self.coefficients))

    # --- TI's .cfg line ---
    @classmethod
    def from_ti_args(cls, args: list[str], where: str = TI_COMMAND) -> "ChannelCalibration":
        """The arguments of a .cfg's compRangeBiasAndRxChanPhase line (the range bias in m, then a re/im
        pair per virtual channel, TX1's RX1-RX4 first: TI's order) as a calibration; CalibrationError names a bad one."""
        if len(args) != 1 + 2 * PAIRS:
            raise CalibrationError(f"{where}: {TI_COMMAND} takes the range bias and {PAIRS} re/im pairs "
                                   f"({1 + 2 * PAIRS} numbers), got {len(args)}")
        try:
            values = np.array([float(a) for a in args])
        except ValueError:
            bad = next(a for a in args if not _is_number(a))
            raise CalibrationError(f"{where}: '{bad}' is not a number") from None
        return _checked(lambda: cls(values[1::2] + 1j * values[2::2], values[0]), where)

    def ti_line(self) -> str:
        """This calibration as a ``compRangeBiasAndRxChanPhase`` line for a TI .cfg."""
        c = self.coefficients
        numbers = " ".join(f"{v.real + 0:.5f} {v.imag + 0:.5f}" for v in c)
        return f"{TI_COMMAND} {self.range_bias_m:.5f} {numbers}"

    # --- files ---
    def save(self, path: str | Path, note: str = "") -> None:
        """YAML: range_bias_m, the coefficients as [re, im] per tx/rx pair, and the TI .cfg line."""
        lines = [f"# radarpose channel calibration (radarpose_ros.core.dsp.calibration){': ' + note if note else ''}",
                 "# coefficients: [re, im] multiplying each virtual channel (TX antenna, RX antenna);",
                 "# range_bias_m: subtracted from every range.",
                 f"range_bias_m: {self.range_bias_m:.6f}", "coefficients:"]
        lines += [f"  {tx_rx_name(k)}: [{v.real + 0:.6f}, {v.imag + 0:.6f}]" for k, v in enumerate(self.coefficients)]
        lines.append(f"ti_cfg_line: '{self.ti_line()}'")
        Path(path).write_text("\n".join(lines) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "ChannelCalibration":
        """A file written by ``save`` (``radarpose calibrate``), or a TI .cfg holding a
        ``compRangeBiasAndRxChanPhase`` line. CalibrationError names what is wrong."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise CalibrationError(f"{path}: calibration file not found") from None
        except (OSError, UnicodeDecodeError) as error:
            raise CalibrationError(f"{path}: cannot read the calibration file "
                                   f"({getattr(error, 'strerror', None) or error})") from None
        if path.suffix == ".cfg":
            found = calibration_from_cfg_text(text, str(path))
            if found is None:
                raise CalibrationError(f"{path}: the .cfg has no {TI_COMMAND} line")
            return found
        import yaml

        try:
            content = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise CalibrationError(f"{path}: not YAML: {str(error).splitlines()[0]}") from None
        if not isinstance(content, dict) or "coefficients" not in content:
            raise CalibrationError(f"{path}: a calibration file holds range_bias_m and coefficients "
                                   "(written by radarpose calibrate), or use a TI .cfg")
        table = content["coefficients"]
        names = [tx_rx_name(k) for k in range(PAIRS)]
        if not isinstance(table, dict) or sorted(table) != sorted(names):
            raise CalibrationError(f"{path}: coefficients must name the {PAIRS} pairs {', '.join(names)}")
        try:
            values = [complex(float(table[n][0]), float(table[n][1])) for n in names]
            bias = float(content.get("range_bias_m", 0.0))
        except (TypeError, ValueError, IndexError, KeyError):
            raise CalibrationError(f"{path}: every coefficient is [re, im] and range_bias_m a number") from None
        return _checked(lambda: cls(np.array(values), bias), str(path))


def tx_rx_name(index: int) -> str:
    """'tx1_rx3' for pair index 2 (antenna numbers as on the board)."""
    return f"tx{index // AWR1843_NUM_RX + 1}_rx{index % AWR1843_NUM_RX + 1}"


def calibration_from_cfg_text(text: str, source: str = "<cfg>") -> ChannelCalibration | None:
    """The ``compRangeBiasAndRxChanPhase`` of a .cfg's text; None when the .cfg has none."""
    found = None
    for number, raw in enumerate(text.splitlines(), start=1):
        words = raw.split("%", 1)[0].split()
        if words and words[0] == TI_COMMAND:
            found = ChannelCalibration.from_ti_args(words[1:], f"{source}:{number}")
    return found


def apply_to_cube(cube: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """``cube`` [loops, channels, samples] with each channel multiplied by its coefficient (a new array)."""
    return cube * coefficients[None, :, None]


@dataclasses.dataclass(frozen=True)
class Measurement:
    calibration: ChannelCalibration
    peak_range_m: float  # where the reflector appears, before the bias is removed
    snr_db: float  # the reflector's bin over the median of the range profile
    frames: int
    phase_spread_deg: float  # rms over frames of each channel's phase about its mean, largest channel


def measure(cubes, config: RadarConfig, reflector_range_m: float, search_m: float = 0.3) -> Measurement:
    """Calibrate from frames of a corner reflector on boresight at ``reflector_range_m`` (the true range).

    ``cubes``: an iterable of ADC cubes [loops, channels, samples] (core.radar.adc.raw_to_cube) of one
    configuration. The reflector must be the strongest return within ``search_m`` of its range.
    """
    from radarpose_ros.core.dsp.range_doppler import RangeDopplerProcessor, _window

    processor = RangeDopplerProcessor(config)  # for its range axis
    n_fft = processor.range_fft
    window = _window("hann", config.samples_per_chirp)
    profiles: list[np.ndarray] = []
    for cube in cubes:
        cube = np.asarray(cube)
        if cube.shape[1:] != (config.num_virtual_channels, config.samples_per_chirp):
            raise CalibrationError(f"frames of different layouts: {cube.shape} after {profiles[0].shape}")
        # A still reflector is at zero Doppler: the mean over chirp loops keeps it and drops movers.
        static = cube.mean(axis=0)  # [channels, samples]
        profiles.append(np.fft.fft(static * window, n=n_fft, axis=-1))  # [channels, range]
    if not profiles:
        raise CalibrationError("no radar frames to calibrate from")
    stacked = np.stack(profiles)  # [frames, channels, range]
    power = np.sum(np.abs(stacked) ** 2, axis=(0, 1))
    bin_m = processor.range_bin_m
    first = max(1, int(np.floor((reflector_range_m - search_m) / bin_m)))
    last = min(n_fft // 2 - 1, int(np.ceil((reflector_range_m + search_m) / bin_m)))
    if last <= first:
        raise CalibrationError(f"the reflector range {reflector_range_m} m is outside the radar's "
                               f"{processor.range_m[n_fft // 2 - 1]:.2f} m")
    peak = first + int(np.argmax(power[first:last + 1]))
    noise = float(np.median(power[1:n_fft // 2]))
    snr_db = float(10 * np.log10(power[peak] / max(noise, 1e-30)))
    if snr_db < 15:
        raise CalibrationError(f"no reflector near {reflector_range_m} m: the strongest bin there, at "
                               f"{peak * bin_m:.2f} m, is only {snr_db:.1f} dB above the floor (15 dB needed)")
    # Range: a parabola through the log-power of the peak and its neighbours.
    a, b, c = np.log(power[peak - 1:peak + 2])
    offset = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    peak_range_m = float((peak + offset) * bin_m)
    values = stacked[:, :, peak].astype(np.complex128)  # [frames, channels]
    mean = values.mean(axis=0)
    if np.any(np.abs(mean) == 0):
        raise CalibrationError("a channel has no signal at the reflector (is a receiver off?)")
    spread = np.angle(values * np.conj(mean)[None, :])
    # Relative to the first channel's phase (channel 0 keeps phase 0), scaled to the weakest's magnitude.
    per_channel = mean * np.exp(-1j * np.angle(mean[0])) / np.abs(mean).min()
    cube_coefficients = 1.0 / per_channel  # brings every channel to phase 0 and the weakest's magnitude
    cube_coefficients /= np.abs(cube_coefficients).max()  # the weakest's is exactly 1
    coefficients = np.ones(PAIRS, dtype=np.complex128)
    tx = np.repeat(np.asarray(config.tx_order), config.rx_count)
    rx = np.tile(np.asarray(config.rx_channels), config.num_tx_slots)
    coefficients[tx * AWR1843_NUM_RX + rx] = cube_coefficients
    return Measurement(ChannelCalibration(coefficients, peak_range_m - reflector_range_m), peak_range_m, snr_db,
                       len(profiles), float(np.degrees(np.sqrt(np.mean(spread ** 2, axis=0))).max()))


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _checked(make, where: str) -> ChannelCalibration:
    try:
        return make()
    except CalibrationError as error:
        raise CalibrationError(f"{where}: {error}") from None
