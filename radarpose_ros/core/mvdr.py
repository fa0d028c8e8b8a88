"""Batched MVDR (Capon) angle estimation for all detections at once (thesis 4.5.6). No ROS import.

Angles are handled as direction cosines in ``radar_link``: ``u = sin(az) cos(el)``
along +y (left) and ``w = sin(el)`` along +z (up). A virtual channel at
``(a, e)`` half wavelengths sees a plane wave from ``(u, w)`` with phase
``pi (a u + e w)`` (core.test_pattern and the simulator use the same sign).

1. Covariance per detection from its M snapshots, ``R = X^H X / M``, with
   diagonal loading ``delta * trace(R) / C``, and forward-backward averaging of
   the azimuth ULA (on by default: it decorrelates coherent reflections).
2. Azimuth: the MVDR spectrum ``P(u) = 1 / (a(u)^H R^-1 a(u))`` of the
   8-element half-wavelength ULA over a grid of azimuth angles, for all
   detections with one batched inverse and one matrix product.
3. Angle selection per detection: the study's K highest-power grid angles, or
   the local maxima of the spectrum within ``peak_threshold_db`` of the highest
   (at most K), the study's own recommendation (7.0.1).
4. Elevation for each selected u, from the full array: with elevation indices
   0 and 1 only (the AWR1843BOOST), ``a^H Q a = alpha + 2 Re(gamma e^{j pi w})``
   for ``Q = R^-1``, so the MVDR elevation spectrum has its peak in closed form,
   ``w = (pi - arg gamma) / pi`` wrapped into [-1, 1], then clipped to the
   elevation field of view. No elevation grid is searched.
"""
from __future__ import annotations

import dataclasses

import numpy as np

SELECTIONS = ("top_k", "peaks")


@dataclasses.dataclass(frozen=True)
class MvdrParams:
    azimuth_min_deg: float = -70.0
    azimuth_max_deg: float = 70.0
    azimuth_step_deg: float = 1.0
    elevation_limit_deg: float = 45.0  # |elevation| at most this
    diagonal_loading: float = 0.01  # delta, relative to the mean channel power
    # On: the reflections of a static body are coherent from frame to frame, and
    # without it two coherent targets 20 degrees apart give spurious peaks at
    # +-30 degrees only 4 dB down (measured, test_dsp.py); with it, a 19 dB dip.
    forward_backward: bool = True
    selection: str = "top_k"  # the study's K highest-power angles; or "peaks"
    angles_per_detection: int = 10  # K
    peak_threshold_db: float = 6.0  # "peaks": keep maxima within this of the highest


@dataclasses.dataclass
class AngleEstimates:
    """One row per (detection, selected angle): index of the detection, u, w, MVDR power."""

    detection: np.ndarray  # int64 [P]
    u: np.ndarray  # float64 [P]
    w: np.ndarray  # float64 [P]
    power: np.ndarray  # float64 [P], Capon power at (u, w)


def steering(azimuth_index: np.ndarray, u: np.ndarray) -> np.ndarray:
    """[channels, grid] steering vectors of a ULA with element positions in half wavelengths."""
    return np.exp(1j * np.pi * np.outer(azimuth_index, u))


class MvdrEstimator:
    def __init__(self, channel_azimuth_index: np.ndarray, channel_elevation_index: np.ndarray,
                 params: MvdrParams = MvdrParams()):
        if params.selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got '{params.selection}'")
        self.params = params
        self.azimuth_index = np.asarray(channel_azimuth_index)
        self.elevation_index = np.asarray(channel_elevation_index)
        if set(np.unique(self.elevation_index)) - {0, 1}:
            raise ValueError("the closed-form elevation needs elevation indices 0 and 1 (AWR1843BOOST)")
        self.ula = self._ula_channels()
        self.azimuth_grid_deg = np.arange(params.azimuth_min_deg, params.azimuth_max_deg + 1e-9,
                                          params.azimuth_step_deg)
        self.u_grid = np.sin(np.radians(self.azimuth_grid_deg))
        self._a_ula = steering(self.azimuth_index[self.ula] - self.azimuth_index[self.ula][0], self.u_grid)
        self.has_elevation = bool((self.elevation_index == 1).any())
        self.lower = np.flatnonzero(self.elevation_index == 0)
        self.upper = np.flatnonzero(self.elevation_index == 1)

    def _ula_channels(self) -> np.ndarray:
        """The longest run of consecutive azimuth positions in the bottom row, one channel per position."""
        row = np.flatnonzero(self.elevation_index == 0)
        order = row[np.argsort(self.azimuth_index[row], kind="stable")]
        _, first = np.unique(self.azimuth_index[order], return_index=True)
        order = order[first]
        breaks = np.flatnonzero(np.diff(self.azimuth_index[order]) != 1) + 1
        return max(np.split(order, breaks), key=len)

    @staticmethod
    def covariance(snapshots: np.ndarray, loading: float) -> np.ndarray:
        """[N, C, C] loaded sample covariance of snapshots [N, M, C]."""
        m = snapshots.shape[1]
        r = np.einsum("nmi,nmj->nij", snapshots, snapshots.conj()) / m
        c = r.shape[-1]
        level = np.real(np.trace(r, axis1=1, axis2=2)) / c
        r[:, np.arange(c), np.arange(c)] += (loading * level + 1e-12)[:, None]
        return r

    def azimuth_spectrum(self, snapshots: np.ndarray) -> np.ndarray:
        """[N, grid] MVDR azimuth power of every detection (ULA channels only)."""
        x = snapshots[:, :, self.ula]
        r = self.covariance(x, self.params.diagonal_loading)
        if self.params.forward_backward:
            r = 0.5 * (r + np.flip(r.conj(), axis=(1, 2)))
        r_inv = np.linalg.inv(r)
        n, c, _ = r_inv.shape
        a = self._a_ula
        quad = np.einsum("ncg,ncg->ng", a.conj()[None], (r_inv.reshape(n * c, c) @ a).reshape(n, c, -1))
        return 1.0 / np.maximum(quad.real, 1e-30)

    def _select(self, spectrum: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(detection index, grid index) of the selected angles."""
        k = min(self.params.angles_per_detection, spectrum.shape[1])
        if self.params.selection == "top_k":
            top = np.argpartition(-spectrum, k - 1, axis=1)[:, :k]
            return np.repeat(np.arange(spectrum.shape[0]), k), top.ravel()
        padded = np.pad(spectrum, ((0, 0), (1, 1)), constant_values=-np.inf)
        is_peak = (spectrum > padded[:, :-2]) & (spectrum >= padded[:, 2:])
        is_peak &= spectrum >= spectrum.max(axis=1, keepdims=True) * 10 ** (-self.params.peak_threshold_db / 10)
        ranked = np.where(is_peak, spectrum, -np.inf)
        top = np.argsort(-ranked, axis=1)[:, :k]
        keep = np.take_along_axis(is_peak, top, axis=1)
        rows = np.repeat(np.arange(spectrum.shape[0]), k).reshape(-1, k)
        return rows[keep], top[keep]

    def estimate(self, snapshots: np.ndarray) -> AngleEstimates:
        """Angles of every detection; snapshots [N, M, C] complex."""
        snapshots = np.asarray(snapshots, dtype=np.complex128)
        if len(snapshots) == 0:
            empty = np.zeros(0)
            return AngleEstimates(np.zeros(0, dtype=np.int64), empty, empty, empty)
        spectrum = self.azimuth_spectrum(snapshots)
        det, grid = self._select(spectrum)
        u = self.u_grid[grid]
        w = np.zeros_like(u)
        if self.has_elevation and len(det):
            w = self._elevation(snapshots, det, u)
        return AngleEstimates(det, u, w, spectrum[det, grid])

    def _elevation(self, snapshots: np.ndarray, det: np.ndarray, u: np.ndarray) -> np.ndarray:
        q = np.linalg.inv(self.covariance(snapshots, self.params.diagonal_loading))  # [N, C, C]
        b = np.exp(1j * np.pi * self.azimuth_index[None, :] * u[:, None])  # [P, C] azimuth part
        bl, bu = b[:, self.lower], b[:, self.upper]
        q_lu = q[det][:, self.lower][:, :, self.upper]  # [P, L, U]
        gamma = np.einsum("pl,plu,pu->p", bl.conj(), q_lu, bu)
        w = (np.pi - np.angle(gamma)) / np.pi
        w = (w + 1.0) % 2.0 - 1.0
        limit = np.sin(np.radians(self.params.elevation_limit_deg))
        # Keep (u, w) a real direction: u^2 + w^2 <= 1.
        w = np.clip(w, -limit, limit)
        return np.clip(w, -np.sqrt(np.maximum(1 - u ** 2, 0)), np.sqrt(np.maximum(1 - u ** 2, 0)))
