"""FMCW signal model of the AWR1843 + DCA1000: propagation paths -> raw ADC frames. No ROS import.

What one frame is made of (see docs/simulator.md for what is left out):

- every **path** (radar -> scatterer -> radar, or a floor bounce on the way)
  gives, on virtual channel (TX slot ``t``, RX ``r``), chirp loop ``l`` and ADC
  sample ``n``::

      s = A exp(j 2 pi [ f0 tau + (S tau + Ldot / lambda0) n / Fs - S tau^2 / 2 ])    fast time: beat tone
            exp(j 2 pi Ldot / lambda_c (l T_loop + t T_chirp))                         slow time, TDM delay
            exp(j pi (tx_az[t] u_tx_y + tx_el[t] u_tx_z + rx_az[r] u_rx_y))            array phase

  with ``tau = L / c`` the path's delay, ``L`` its length (twice the range for a
  direct path), ``Ldot`` its rate of change, ``f0`` the carrier at the first ADC
  sample (``lambda0`` its wavelength), ``lambda_c`` the wavelength at the middle of
  the ADC window (where a range bin's chirp-to-chirp phase advances), ``S`` the slope, ``u_tx``/``u_rx`` the unit vectors of departure and
  arrival in ``radar_link`` and the antenna positions of the AWR1843BOOST in
  half wavelengths (the convention of ``RadarConfig.virtual_array``);
- the amplitude ``A`` from the radar equation, ``P_r = P_t G_t G_r lambda^2 sigma /
  ((4 pi)^3 R_t^2 R_r^2)``, taken to ADC counts through the receiver gain of the
  profile (``profileCfg`` rxGain) and the ADC full scale; antenna gains follow a
  ``cos^q`` pattern in azimuth and elevation;
- receiver noise ``k T0 F Fs`` per complex sample (noise figure ``F``);
- TX-to-RX leakage: a tone a few centimetres from the radar, as strong as in
  real AWR1843 captures;
- quantisation to int16 and clipping at the ADC's full scale.

The sum over paths is one complex matrix product, [loops x channels, paths] @
[paths, samples]; static paths (clutter, leakage) are summed once and reused.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.radar.adc import cube_to_raw
from radarpose_ros.core.radar.config import (
    AWR1843BOOST_RX_AZIMUTH,
    AWR1843BOOST_TX_AZIMUTH,
    AWR1843BOOST_TX_ELEVATION,
    SPEED_OF_LIGHT_M_S,
    RadarConfig,
)

BOLTZMANN_J_PER_K = 1.380649e-23
ADC_FULL_SCALE_COUNTS = 32767.0


@dataclasses.dataclass(frozen=True)
class FrontEnd:
    """The RF and IF figures of the radar, with AWR1843 datasheet values as defaults.

    ``rx_gain_db`` of None takes the profile's rxGain from the .cfg. The ADC
    full scale and the leakage level are set so that a simulated frame has the
    noise floor (about 5 counts rms per complex sample) and near-range leakage
    (some tens of counts) of the real AWR1843 frame in ../shared/data/openradar.
    """

    tx_power_dbm: float = 12.0
    antenna_gain_dbi: float = 10.5          # peak gain of each TX and RX patch array
    azimuth_exponent: float = 2.0           # one-way gain ~ cos(azimuth)^q: -6 dB at +-60 deg
    elevation_exponent: float = 9.6         # one-way gain ~ cos(elevation)^q: -6 dB at +-30 deg
    noise_figure_db: float = 15.0           # AWR1843 datasheet, 76-77 GHz
    temperature_k: float = 290.0
    rx_gain_db: float | None = None
    adc_full_scale_v: float = 1.0
    load_ohm: float = 50.0
    system_loss_db: float = 2.0             # radome, feed lines
    leakage_counts: float = 40.0            # amplitude of the TX-RX leakage tone at the ADC
    leakage_range_m: float = 0.04
    adc_bits: int = 16

    def receiver_gain_db(self, config: RadarConfig) -> float:
        return float(config.profile.rx_gain_db if self.rx_gain_db is None else self.rx_gain_db)

    def counts_per_sqrt_watt(self, config: RadarConfig) -> float:
        """ADC counts of the complex amplitude of a tone that carries 1 W at the receiver input."""
        volts = np.sqrt(2.0 * self.load_ohm) * 10 ** (self.receiver_gain_db(config) / 20)
        return float(volts * ADC_FULL_SCALE_COUNTS / self.adc_full_scale_v)

    def noise_power_w(self, config: RadarConfig) -> float:
        """Receiver noise per complex sample, referred to the input: k T0 F Fs."""
        return BOLTZMANN_J_PER_K * self.temperature_k * 10 ** (self.noise_figure_db / 10) * config.sample_rate_hz

    def noise_std_counts(self, config: RadarConfig) -> float:
        """rms of the complex noise per sample, in counts (sqrt of E|n|^2)."""
        return float(np.sqrt(self.noise_power_w(config)) * self.counts_per_sqrt_watt(config))

    def one_way_gain(self, unit: np.ndarray) -> np.ndarray:
        """Linear antenna gain towards unit vectors [..., 3] (zero behind the radar)."""
        unit = np.asarray(unit, dtype=np.float64)
        horizontal = np.hypot(unit[..., 0], unit[..., 1])
        cos_az = np.divide(unit[..., 0], horizontal, out=np.zeros_like(horizontal), where=horizontal > 0)
        cos_el = horizontal  # cos(asin(z)) for a unit vector
        pattern = np.clip(cos_az, 0.0, None) ** self.azimuth_exponent * cos_el ** self.elevation_exponent
        return 10 ** (self.antenna_gain_dbi / 10) * pattern


@dataclasses.dataclass
class Scatterers:
    """Point scatterers in ``radar_link``: positions [N, 3] m, velocities [N, 3] m/s, RCS [N] m^2."""

    positions: np.ndarray
    velocities: np.ndarray
    rcs_m2: np.ndarray

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.velocities = np.asarray(self.velocities, dtype=np.float64).reshape(-1, 3)
        self.rcs_m2 = np.asarray(self.rcs_m2, dtype=np.float64).ravel()
        if not len(self.positions) == len(self.velocities) == len(self.rcs_m2):
            raise ValueError("positions, velocities and rcs_m2 must have one row per scatterer")
        if np.any(self.rcs_m2 < 0):
            raise ValueError("an RCS cannot be negative")

    def __len__(self) -> int:
        return len(self.rcs_m2)

    @classmethod
    def concatenate(cls, parts: list["Scatterers"]) -> "Scatterers":
        """All of ``parts`` in one (empty ones left out; none: an empty set)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        return cls(np.concatenate([p.positions for p in parts]), np.concatenate([p.velocities for p in parts]),
                   np.concatenate([p.rcs_m2 for p in parts]))


@dataclasses.dataclass
class Paths:
    """Propagation paths: length [P] m (round trip), rate [P] m/s, departure and arrival unit vectors
    [P, 3] in radar_link, and the complex amplitude [P] in ADC counts."""

    length_m: np.ndarray
    rate_m_s: np.ndarray
    u_tx: np.ndarray
    u_rx: np.ndarray
    amplitude: np.ndarray

    def __len__(self) -> int:
        return len(self.length_m)

    @classmethod
    def concatenate(cls, parts: list["Paths"]) -> "Paths":
        """All of ``parts`` in one (empty ones left out; none: no path)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls(np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, complex))
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in dataclasses.fields(cls)))


def _unit_and_norm(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(vectors, axis=-1)
    safe = np.maximum(norm, 1e-9)
    return vectors / safe[..., None], norm


def _radar_equation_amplitude(front_end: FrontEnd, config: RadarConfig, rcs_m2: np.ndarray, range_tx_m: np.ndarray,
                              range_rx_m: np.ndarray, u_tx: np.ndarray, u_rx: np.ndarray) -> np.ndarray:
    """Amplitude in counts of P_r = P_t G_t G_r lambda^2 sigma / ((4 pi)^3 R_t^2 R_r^2 L)."""
    power_w = (10 ** ((front_end.tx_power_dbm - 30) / 10) * front_end.one_way_gain(u_tx) * front_end.one_way_gain(u_rx)
               * config.wavelength_m ** 2 * rcs_m2
               / ((4 * np.pi) ** 3 * range_tx_m ** 2 * range_rx_m ** 2 * 10 ** (front_end.system_loss_db / 10)))
    return np.sqrt(power_w) * front_end.counts_per_sqrt_watt(config)


def direct_paths(scatterers: Scatterers, config: RadarConfig, front_end: FrontEnd) -> Paths:
    """radar -> scatterer -> radar for every scatterer (the radar at the origin of radar_link)."""
    unit, distance = _unit_and_norm(scatterers.positions)
    distance = np.maximum(distance, 1e-3)
    radial_velocity = np.einsum("ij,ij->i", unit, scatterers.velocities)
    amplitude = _radar_equation_amplitude(front_end, config, scatterers.rcs_m2, distance, distance, unit, unit)
    return Paths(2 * distance, 2 * radial_velocity, unit, unit, amplitude.astype(np.complex128))


def floor_bounce_paths(scatterers: Scatterers, config: RadarConfig, front_end: FrontEnd, floor_z_m: float,
                       reflection: float = 0.3, normal: np.ndarray | None = None) -> Paths:
    """First-order multipath over a flat floor (a mirror with amplitude ``reflection``): the plane
    ``n . p = floor_z_m`` for the unit upward normal ``n`` (``normal``; default +z, the plane ``z = floor_z_m``;
    a pitched radar sees the floor tilted).

    Three paths per scatterer besides the direct one: out direct and back over
    the floor, out over the floor and back direct (both of length ``R_d + R_i``
    with ``R_i`` the range of the scatterer's mirror image), and over the floor
    both ways (``2 R_i``, amplitude ``reflection^2``).
    """
    if normal is None:
        mirror = np.array([1.0, 1.0, -1.0])
        image_positions = scatterers.positions * mirror
        image_positions[:, 2] += 2 * floor_z_m
        image_velocities = scatterers.velocities * mirror
    else:
        n = np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
        image_positions = scatterers.positions - 2 * (scatterers.positions @ n - floor_z_m)[:, None] * n
        image_velocities = scatterers.velocities - 2 * (scatterers.velocities @ n)[:, None] * n
    u_d, r_d = _unit_and_norm(scatterers.positions)
    u_i, r_i = _unit_and_norm(image_positions)
    rate_d = np.einsum("ij,ij->i", u_d, scatterers.velocities)
    rate_i = np.einsum("ij,ij->i", u_i, image_velocities)
    sigma = scatterers.rcs_m2
    out_direct = _radar_equation_amplitude(front_end, config, sigma, r_d, r_i, u_d, u_i) * reflection
    out_floor = _radar_equation_amplitude(front_end, config, sigma, r_i, r_d, u_i, u_d) * reflection
    both = _radar_equation_amplitude(front_end, config, sigma, r_i, r_i, u_i, u_i) * reflection ** 2
    return Paths(
        length_m=np.concatenate([r_d + r_i, r_i + r_d, 2 * r_i]),
        rate_m_s=np.concatenate([rate_d + rate_i, rate_i + rate_d, 2 * rate_i]),
        u_tx=np.concatenate([u_d, u_i, u_i]),
        u_rx=np.concatenate([u_i, u_d, u_i]),
        amplitude=np.concatenate([out_direct, out_floor, both]).astype(np.complex128),
    )


def _exp_j(phase: np.ndarray) -> np.ndarray:
    """exp(j phase) as complex64, from float64 phases reduced mod 2 pi first (exact for large phases)."""
    reduced = np.mod(phase, 2 * np.pi).astype(np.float32)
    out = np.empty(reduced.shape, dtype=np.complex64)
    out.real = np.cos(reduced)
    out.imag = np.sin(reduced)
    return out


class FmcwSimulator:
    """Raw frames of one radar configuration for given paths, noise and leakage included.

    ``channel_gains`` [channels] multiplies each virtual channel (a board's
    gain and phase mismatch). ``frame_cube(paths, frame_index)`` gives the complex cube [loops, channels,
    samples] in ADC counts (before quantisation); ``frame_words`` the int16 LVDS
    words of the DCA1000. Noise is drawn from a generator seeded by
    ``(seed, frame_index)``, so any frame can be made again on its own.
    """

    def __init__(self, config: RadarConfig, front_end: FrontEnd = FrontEnd(), seed: int = 0,
                 noise: bool = True, leakage: bool = True, channel_gains: np.ndarray | None = None):
        if not config.complex_output:
            raise ValueError("the simulator models complex ADC output (adcCfg ... 1 or 2); this .cfg samples real")
        self.config = config
        self.front_end = front_end
        self.seed = int(seed)
        self.noise = noise
        p = config.profile
        self._f0_hz = p.start_frequency_hz + config.slope_hz_per_s * p.adc_start_time_s
        self._lambda0_m = SPEED_OF_LIGHT_M_S / self._f0_hz
        # Chirp to chirp, the phase of a moving path advances at the frequency of the middle of the ADC window.
        self._lambda_c_m = config.wavelength_m
        self._n = np.arange(config.samples_per_chirp, dtype=np.float64)
        self._loop_t = np.arange(config.chirp_loops) * config.tdm_chirp_interval_s
        self._slot_t = np.arange(config.num_tx_slots) * config.chirp_time_s
        # Times relative to the middle of the active part of the frame, where positions are given.
        self._t_mid = 0.5 * (config.active_frame_time_s - config.chirp_time_s)
        tx = np.asarray(config.tx_order)
        rx = np.asarray(config.rx_channels)
        self._tx_az = AWR1843BOOST_TX_AZIMUTH[tx].astype(np.float64)
        self._tx_el = AWR1843BOOST_TX_ELEVATION[tx].astype(np.float64)
        self._rx_az = AWR1843BOOST_RX_AZIMUTH[rx].astype(np.float64)
        self._shape = (config.chirp_loops, config.num_virtual_channels, config.samples_per_chirp)
        # A board's per-channel gain and phase errors (None: an ideal, calibrated board); leakage is not affected.
        self._channel_gains = None if channel_gains is None else np.asarray(channel_gains, np.complex64)
        self._static = np.zeros(self._shape, dtype=np.complex64)
        if leakage and front_end.leakage_counts > 0:
            self._static += self._leakage_cube()

    # --- the static part ---
    def _leakage_cube(self) -> np.ndarray:
        """A fixed tone at leakage_range_m, with a fixed phase per virtual channel (the coupling differs per pair)."""
        rng = np.random.default_rng([self.seed, 0x1EA4])
        phases = np.exp(2j * np.pi * rng.random(self.config.num_virtual_channels))
        beat = self.config.slope_hz_per_s * 2 * self.front_end.leakage_range_m / SPEED_OF_LIGHT_M_S
        tone = np.exp(2j * np.pi * beat * self._n / self.config.sample_rate_hz)
        cube = self.front_end.leakage_counts * phases[None, :, None] * tone[None, None, :]
        return np.broadcast_to(cube, self._shape).astype(np.complex64)

    def add_static(self, paths: Paths) -> None:
        """Add paths that do not change from frame to frame (clutter): summed once, reused every frame."""
        if np.any(paths.rate_m_s != 0):
            raise ValueError("static paths must have zero rate")
        self._static += self.coherent_cube(paths)

    # --- the signal ---
    def coherent_cube(self, paths: Paths) -> np.ndarray:
        """The noise-free sum of ``paths`` as a complex64 cube [loops, channels, samples] in counts."""
        config = self.config
        loops, channels, samples = self._shape
        if len(paths) == 0:
            return np.zeros(self._shape, dtype=np.complex64)
        tau = paths.length_m / SPEED_OF_LIGHT_M_S
        doppler_hz = paths.rate_m_s / self._lambda_c_m
        slope = config.slope_hz_per_s
        # Per path: carrier phase at the reference time (middle of the frame) and residual video phase.
        phase0 = 2 * np.pi * (self._f0_hz * tau - 0.5 * slope * tau ** 2 - doppler_hz * self._t_mid)
        common = (paths.amplitude * np.exp(1j * np.mod(phase0, 2 * np.pi))).astype(np.complex64)
        loop = _exp_j(2 * np.pi * np.outer(self._loop_t, doppler_hz))                          # [loops, P]
        tx_phase = (np.outer(self._tx_az, paths.u_tx[:, 1]) + np.outer(self._tx_el, paths.u_tx[:, 2])) * np.pi
        slot = _exp_j(2 * np.pi * np.outer(self._slot_t, doppler_hz) + tx_phase)               # [slots, P]
        receive = _exp_j(np.pi * np.outer(self._rx_az, paths.u_rx[:, 1]))                      # [rx, P]
        channel = (slot[:, None, :] * receive[None, :, :]).reshape(channels, -1) * common      # [channels, P]
        if self._channel_gains is not None:
            channel *= self._channel_gains[:, None]
        slow = (loop[:, None, :] * channel[None, :, :]).reshape(loops * channels, -1)          # [loops*ch, P]
        beat_cycles_per_sample = (slope * tau + paths.rate_m_s / self._lambda0_m) / config.sample_rate_hz
        fast = self._tone_rows(beat_cycles_per_sample)                                        # [P, samples]
        return (slow @ fast).reshape(self._shape)

    def _tone_rows(self, cycles_per_sample: np.ndarray) -> np.ndarray:
        """exp(j 2 pi f n) for n < samples, one row per frequency: exp(j 2 pi f (B a + b)) as the product of
        B and ceil(samples / B) exponentials, so that only about 2 sqrt(samples) sines are evaluated per row."""
        samples = self.config.samples_per_chirp
        block = int(np.ceil(np.sqrt(samples)))
        blocks = -(-samples // block)
        low = _exp_j(2 * np.pi * np.outer(cycles_per_sample, np.arange(block)))                     # [P, B]
        high = _exp_j(2 * np.pi * np.outer(cycles_per_sample, np.arange(blocks) * block))           # [P, A]
        return (high[:, :, None] * low[:, None, :]).reshape(len(cycles_per_sample), -1)[:, :samples]

    def frame_cube(self, paths: Paths, frame_index: int = 0) -> np.ndarray:
        """Static part + ``paths`` + receiver noise, in counts (complex64, not yet quantised)."""
        cube = self.coherent_cube(paths)
        cube += self._static
        if self.noise:
            rng = np.random.default_rng([self.seed, int(frame_index)])
            sigma = self.front_end.noise_std_counts(self.config) / np.sqrt(2.0)
            noise = rng.standard_normal(2 * cube.size, dtype=np.float32).view(np.complex64).reshape(cube.shape)
            cube += sigma * noise
        return cube

    def frame_words(self, paths: Paths, frame_index: int = 0) -> np.ndarray:
        """int16 LVDS words of one frame, as the DCA1000 streams them (rounded, clipped to full scale)."""
        return cube_to_raw(self.frame_cube(paths, frame_index), self.config)

    def clipped_fraction(self, cube: np.ndarray) -> float:
        """Share of I/Q values beyond the ADC's full scale (they are clipped in frame_words)."""
        limit = ADC_FULL_SCALE_COUNTS
        return float(np.mean((np.abs(cube.real) > limit) | (np.abs(cube.imag) > limit)))
