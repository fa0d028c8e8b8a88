"""2D CFAR on the channel-summed range-Doppler power map (thesis 4.5.5). No ROS import.

Window around each cell under test, per side: ``guard`` cells (range, Doppler)
that are left out, then ``train`` cells that estimate the noise. The study's
guard matrix of 20 x 3 and training matrix of 30 x 5 cells become guard
(10, 1) and training (5, 1) per side: an outer window of 31 x 5 around a
guard block of 21 x 3. Doppler wraps around (it is periodic); range does not
(cells near the ends use the edge values, ``nearest``).

The threshold factor comes from the probability of false alarm for the
power actually tested: a sum over ``channels`` independent complex Gaussian
channels is Gamma(channels) distributed, and so is each training cell. For
CA-CFAR, CUT / (sum of N training cells) follows a beta-prime law, so
``P(CUT > c * sum) = Pfa`` gives ``c`` through the inverse regularised
incomplete beta function. This is exact when cells are independent (no
window, no zero padding); windows and zero padding correlate neighbouring
cells and raise the real false-alarm rate somewhat.

OS-CFAR takes the k-th smallest training cell instead of the mean (robust to
targets inside the training window); its factor is calibrated once by Monte
Carlo for the same Gamma noise.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.ndimage
import scipy.special

METHODS = ("ca", "os")


@dataclasses.dataclass(frozen=True)
class CfarParams:
    guard: tuple[int, int] = (10, 1)  # per side, (range, Doppler)
    train: tuple[int, int] = (5, 1)  # per side, beyond the guard cells
    pfa: float = 1e-4  # the study's final value (Table 4.5)
    method: str = "ca"
    os_rank: float = 0.75  # OS-CFAR: the order statistic, as a fraction of the training cells
    peak_grouping: bool = False  # keep only cells that are the maximum of their 3 x 3 neighbourhood
    max_detections: int = 256  # strongest first


class Cfar2D:
    def __init__(self, params: CfarParams = CfarParams(), channels: int = 1):
        if params.method not in METHODS:
            raise ValueError(f"CFAR method must be one of {METHODS}, got '{params.method}'")
        if not 0 < params.pfa < 1:
            raise ValueError("pfa must be between 0 and 1")
        self.params = params
        (gr, gd), (tr, td) = params.guard, params.train
        self.outer = (2 * (gr + tr) + 1, 2 * (gd + td) + 1)  # (range, Doppler) extent
        self.inner = (2 * gr + 1, 2 * gd + 1)
        self.training_cells = self.outer[0] * self.outer[1] - self.inner[0] * self.inner[1]
        if self.training_cells <= 0:
            raise ValueError("the CFAR window has no training cells")
        self.channels = channels
        n, m = self.training_cells, channels
        if params.method == "ca":
            # X ~ Gamma(m), Z = training sum ~ Gamma(n m): X / (X + Z) ~ Beta(m, n m).
            b = scipy.special.betaincinv(m, n * m, 1.0 - params.pfa)
            self.factor = float(b / (1.0 - b))  # threshold = factor * training sum
        else:
            self.rank = int(np.clip(round(params.os_rank * n) - 1, 0, n - 1))
            self.factor = self._calibrate_os(n, m, params.pfa)

    def _calibrate_os(self, n: int, m: int, pfa: float, trials: int = 400_000) -> float:
        """Threshold factor on the k-th order statistic for Gamma(m) noise, by Monte Carlo (fixed seed)."""
        rng = np.random.default_rng(12345)
        ratios = np.empty(trials)
        chunk = 20_000
        for start in range(0, trials, chunk):
            train = rng.gamma(m, size=(chunk, n))
            kth = np.partition(train, self.rank, axis=1)[:, self.rank]
            ratios[start:start + chunk] = rng.gamma(m, size=chunk) / kth
        return float(np.quantile(ratios, 1.0 - pfa))

    def noise_level(self, power: np.ndarray) -> np.ndarray:
        """Training statistic per cell of a [doppler, range] map: the sum (CA) or k-th value (OS)."""
        mode = ("wrap", "nearest")  # axis 0 Doppler, axis 1 range
        size_outer = (self.outer[1], self.outer[0])
        size_inner = (self.inner[1], self.inner[0])
        if self.params.method == "ca":
            power = power.astype(np.float64, copy=False)
            outer = scipy.ndimage.uniform_filter(power, size_outer, mode=mode) * (size_outer[0] * size_outer[1])
            inner = scipy.ndimage.uniform_filter(power, size_inner, mode=mode) * (size_inner[0] * size_inner[1])
            return np.maximum(outer - inner, 0.0)
        footprint = np.ones(size_outer, dtype=bool)
        gd, gr = self.params.guard[1], self.params.guard[0]
        cd, cr = size_outer[0] // 2, size_outer[1] // 2
        footprint[cd - gd:cd + gd + 1, cr - gr:cr + gr + 1] = False
        # scipy's rank_filter has no per-axis mode: wrap Doppler by hand, then 'nearest' on both.
        pad = size_outer[0] // 2
        wrapped = np.concatenate([power[-pad:], power, power[:pad]], axis=0) if pad else power
        ranked = scipy.ndimage.rank_filter(wrapped, self.rank, footprint=footprint, mode="nearest")
        return ranked[pad:pad + power.shape[0]] if pad else ranked

    def detect(self, power: np.ndarray, range_slice: slice = slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(doppler rows, range columns, SNR in dB) of the detections, strongest first.

        Only range columns inside ``range_slice`` can be detected (the near
        bins of TX-RX leakage are left out this way); the whole map still
        feeds the noise estimate.
        """
        noise = self.noise_level(power)
        columns = range(power.shape[1])[range_slice]
        if columns.step != 1:
            raise ValueError(f"the range slice must be contiguous, got {range_slice}")
        tested = slice(columns.start, columns.stop)
        hits = power[:, tested] > self.factor * noise[:, tested]
        if self.params.peak_grouping:
            neighbourhood = scipy.ndimage.maximum_filter(power, size=3, mode=("wrap", "nearest"))
            hits &= power[:, tested] >= neighbourhood[:, tested]
        # Row-major like np.nonzero, and faster on a small map.
        rows, cols = np.divmod(np.flatnonzero(hits), max(hits.shape[1], 1))
        cols += columns.start
        cut = power[rows, cols]
        per_cell_noise = noise[rows, cols] / (self.training_cells if self.params.method == "ca" else 1.0)
        snr_db = 10.0 * np.log10(np.maximum(cut, 1e-30) / np.maximum(per_cell_noise, 1e-30))
        order = np.argsort(-cut, kind="stable")[: self.params.max_detections]
        return rows[order], cols[order], snr_db[order].astype(np.float32)

