"""Range-Doppler processing of one radar frame (thesis 4.5.2-4.5.4). No ROS import.

Input: the complex cube ``[chirp_loops, virtual_channels, samples]`` of core.radar.adc.
Steps: optional static-clutter removal (mean over chirp loops), a window and a
(zero-padded) range FFT along samples, a window and a (zero-padded) Doppler
FFT along chirp loops per virtual channel, fftshift in Doppler, and the
non-coherent sum of power over channels that CFAR runs on. Both FFT lengths
default to the next fast length: 142 samples -> 144 range bins, 37 loops -> 40
Doppler bins (37 is prime, and its FFT costs 2.4 times that of 40).

Output maps are ``[doppler_bins, range_bins]`` with Doppler bin ``d`` (row
``d + doppler_bins // 2``) at radial velocity ``d * velocity_bin_m_s``,
positive moving away. The complex map keeps channels:
``[doppler_bins, channels, range_bins]``.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import scipy.fft

from radarpose_ros.core.radar.config import SPEED_OF_LIGHT_M_S, RadarConfig

WINDOWS = ("hann", "hamming", "blackman", "none")


def fast_fft_length(n: int) -> int:
    """The smallest length >= n whose FFT is fast (only factors 2, 3, 5): 142 -> 144."""
    return scipy.fft.next_fast_len(n, real=False)


# Symmetric windows (scipy.signal.get_window(name, n, fftbins=False)); NumPy's own, so that
# the nodes need not import scipy.signal (0.6 s of a node's start-up).
_WINDOW_FUNCTIONS: dict[str, Callable[[int], np.ndarray]] = {"hann": np.hanning, "hamming": np.hamming, "blackman": np.blackman,
                     "none": np.ones}


def _window(name: str, n: int) -> np.ndarray:
    """A window of ``n`` weights, none of them zero: the symmetric window of n + 2 without its two end
    zeros (the symmetric hann of 2 is all zeros, which would blank every map of a 2-loop frame)."""
    if name not in WINDOWS:
        raise ValueError(f"unknown window '{name}'; one of {WINDOWS}")
    if name == "none":
        return np.ones(n, dtype=np.float32)
    return _WINDOW_FUNCTIONS[name](n + 2)[1:-1].astype(np.float32)


@dataclasses.dataclass(frozen=True)
class RangeDopplerParams:
    range_fft: int = 0  # 0: the fast length >= samples per chirp (144 for the study's 142)
    doppler_fft: int = 0  # 0: the fast length >= chirp loops (40 for the study's 37)
    range_window: str = "hann"
    doppler_window: str = "hann"
    clutter_removal: bool = False  # off in the study: its poses are static


class RangeDopplerProcessor:
    """Range-Doppler maps for one configuration; preallocates what it can."""

    def __init__(self, config: RadarConfig, params: RangeDopplerParams = RangeDopplerParams(),
                 channel_coefficients: np.ndarray | None = None):
        """``channel_coefficients`` [virtual channels] complex: each channel's calibration
        (core.dsp.calibration.ChannelCalibration.for_config), folded into the window; None: none."""
        self.config = config
        self.params = params
        self.range_fft = params.range_fft or fast_fft_length(config.samples_per_chirp)
        if self.range_fft < config.samples_per_chirp:
            raise ValueError(f"range_fft {self.range_fft} is shorter than the {config.samples_per_chirp} samples")
        self.doppler_bins = params.doppler_fft or fast_fft_length(config.chirp_loops)
        if self.doppler_bins < config.chirp_loops:
            raise ValueError(f"doppler_fft {self.doppler_bins} is shorter than the {config.chirp_loops} chirp loops")
        # One window for both axes, applied once to the input. With an even Doppler length,
        # (-1)^loop in it is the fftshift: it moves the Doppler spectrum by half its length.
        doppler_window = _window(params.doppler_window, config.chirp_loops)
        # Settings that cannot work with this configuration, and what is done instead (for the log).
        self.warnings: list[str] = []
        self._clutter_removal = params.clutter_removal
        if params.clutter_removal and config.chirp_loops < 2:
            self._clutter_removal = False
            self.warnings.append("clutter_removal is off: with 1 chirp loop a frame has no mean over loops to "
                                 "subtract (it would blank every map)")
        self._shift_in_window = self.doppler_bins % 2 == 0
        if self._shift_in_window:
            doppler_window = doppler_window * (1 - 2 * (np.arange(config.chirp_loops) % 2))
        self._window = (doppler_window[:, None, None]
                        * _window(params.range_window, config.samples_per_chirp)[None, None, :]).astype(np.float32)
        if channel_coefficients is not None:
            coefficients = np.asarray(channel_coefficients, dtype=np.complex64)
            if coefficients.shape != (config.num_virtual_channels,):
                raise ValueError(f"{coefficients.size} channel coefficients for {config.num_virtual_channels} "
                                 "virtual channels")
            self._window = self._window * coefficients[None, :, None]  # [loops, channels, samples] complex64
        # Beat frequency of range bin k is k * fs / n_fft.
        self.range_bin_m = SPEED_OF_LIGHT_M_S * config.sample_rate_hz / (2 * config.slope_hz_per_s * self.range_fft)
        # Doppler bin d turns the phase by 2 pi d / doppler_bins per loop.
        self.velocity_bin_m_s = config.wavelength_m / (2 * self.doppler_bins * config.tdm_chirp_interval_s)
        self.doppler_offset = self.doppler_bins // 2  # row of Doppler bin 0 after fftshift

    @property
    def range_m(self) -> np.ndarray:
        """[range bins] the range of every bin of the map, m."""
        return np.arange(self.range_fft) * self.range_bin_m

    @property
    def velocity_m_s(self) -> np.ndarray:
        """[Doppler bins] the radial velocity of every bin of the map (zero in the middle), m/s, positive away."""
        return (np.arange(self.doppler_bins) - self.doppler_offset) * self.velocity_bin_m_s

    def process(self, cube: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(complex map [doppler, channels, range] complex64, summed power [doppler, range] float32).

        ``out``: where to put the complex map (C-contiguous complex64 of that
        shape; its previous contents are overwritten), else a new array. The
        windowed cube is written into it, zero-padded, and both FFTs run in
        place: no padded copies.
        """
        cube = np.asarray(cube, dtype=np.complex64)
        loops, channels, samples = cube.shape
        shape = (self.doppler_bins, channels, self.range_fft)
        if out is None:
            out = np.zeros(shape, dtype=np.complex64)
        elif out.shape != shape or out.dtype != np.complex64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous complex64 array of shape {shape}")
        else:
            out[:loops, :, samples:] = 0
            out[loops:] = 0
        if self._clutter_removal:
            cube = cube - cube.mean(axis=0, keepdims=True)
        np.multiply(cube, self._window, out=out[:loops, :, :samples])
        _fft_in_place(out[:loops], axis=-1)
        _fft_in_place(out, axis=0)
        if not self._shift_in_window:
            out[...] = scipy.fft.fftshift(out, axes=0)
        # |z|^2 summed over channels: one pass over the map's floats (re and im of each range bin
        # side by side), then each bin's two halves added; half the time of squaring the real and
        # imaginary views into temporaries.
        floats = out.view(np.float32).reshape(out.shape[0], channels, 2 * self.range_fft)
        halves = np.einsum("dcr,dcr->dr", floats, floats)
        power = halves[:, 0::2] + halves[:, 1::2]
        return out, power


def _fft_in_place(x: np.ndarray, axis: int) -> None:
    """FFT of the contiguous complex64 ``x`` along ``axis``, into ``x``. SciPy's pocketfft transforms
    such an array in place when allowed to overwrite it; should a version return a new array
    instead, its result is copied back."""
    result = scipy.fft.fft(x, axis=axis, overwrite_x=True, workers=1)
    if result.__array_interface__["data"][0] != x.__array_interface__["data"][0]:
        x[...] = result


# Returns nearer than this are the board's TX-to-RX coupling, not a scene: on a real AWR1843 frame (and in the
# simulator, which copies its level) the coupling's range bins are often stronger than a person's.
LEAKAGE_RANGE_M = 0.3


def strongest_range_m(cube: np.ndarray, config: RadarConfig, min_range_m: float = LEAKAGE_RANGE_M) -> float:
    """The range (m) of the strongest return of a raw cube [chirps, channels, samples] at ``min_range_m`` or
    beyond (the coupling left out; the zero bin always): the magnitude of every chirp's and channel's range
    FFT, summed (a quick check of a stream)."""
    profile = np.abs(scipy.fft.fft(cube, axis=-1)).sum(axis=tuple(range(cube.ndim - 1)))
    first = max(1, int(np.ceil(min_range_m / config.range_resolution_m)))
    first = first if first < len(profile) else 1  # a range axis shorter than the coupling's: all but bin 0
    return float(np.argmax(profile[first:]) + first) * config.range_resolution_m


def power_db(power: np.ndarray) -> np.ndarray:
    """10 log10 of a power map, with a floor instead of -inf."""
    return (10.0 * np.log10(np.maximum(power, 1e-12))).astype(np.float32)
