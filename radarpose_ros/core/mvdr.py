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

from radarpose_ros.core.radar_config import longest_ula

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


def batched_inverse(r: np.ndarray) -> np.ndarray:
    """Inverses of a batch [N, C, C] of Hermitian positive-definite matrices (loaded covariances).

    Gauss-Jordan elimination without pivoting, vectorised over the batch: C steps
    of a few whole-batch NumPy operations. For the small matrices of MVDR (C = 8
    or 12) and ~100 detections this is faster than ``np.linalg.inv``, which calls
    LAPACK once per matrix; pivoting is not needed for positive-definite matrices.
    """
    a = np.array(r, copy=True)
    c = a.shape[-1]
    for k in range(c):
        pivot = 1.0 / a[:, k, k]
        column = a[:, :, k].copy()
        column[:, k] = 0
        a[:, k, :] *= pivot[:, None]
        a[:, k, k] = pivot
        row = a[:, k, :].copy()
        row[:, k] = 0
        a -= column[:, :, None] * row[:, None, :]
        a[:, :, k] = -column * pivot[:, None]
        a[:, k, k] = pivot
    return a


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
        self.ula = longest_ula(self.azimuth_index, self.elevation_index)
        self.azimuth_grid_deg = np.arange(params.azimuth_min_deg, params.azimuth_max_deg + 1e-9,
                                          params.azimuth_step_deg)
        self.u_grid = np.sin(np.radians(self.azimuth_grid_deg))
        self._a_ula = steering(self.azimuth_index[self.ula] - self.azimuth_index[self.ula][0],
                               self.u_grid).astype(np.complex64)
        a = self._a_ula
        self._quadratic_ula = (a.conj()[:, None, :] * a[None, :, :]).reshape(-1, len(self.u_grid))  # [C*C, grid]
        self.has_elevation = bool((self.elevation_index == 1).any())
        self.lower = np.flatnonzero(self.elevation_index == 0)
        self.upper = np.flatnonzero(self.elevation_index == 1)
        b = steering(self.azimuth_index, self.u_grid).astype(np.complex64)  # [C, grid]
        self._quadratic_elevation = (b[self.lower].conj()[:, None, :] * b[self.upper][None, :, :]).reshape(
            -1, len(self.u_grid))  # [L*U, grid]

    @staticmethod
    def covariance(snapshots: np.ndarray, loading: float) -> np.ndarray:
        """[N, C, C] loaded sample covariance R = X^H X / M of snapshots X [N, M, C] (one batched GEMM)."""
        m = snapshots.shape[1]
        r = np.matmul(snapshots.transpose(0, 2, 1), snapshots.conj()) / m
        c = r.shape[-1]
        diagonal = np.arange(c)
        level = r[:, diagonal, diagonal].real.mean(axis=1)
        r[:, diagonal, diagonal] += (loading * level + 1e-12)[:, None]
        return r

    def _ula_inverse(self, r_full: np.ndarray) -> np.ndarray:
        r = r_full[:, self.ula[:, None], self.ula[None, :]]
        if self.params.forward_backward:
            r = 0.5 * (r + np.flip(r.conj(), axis=(1, 2)))
        return batched_inverse(r)

    def azimuth_spectrum(self, snapshots: np.ndarray) -> np.ndarray:
        """[N, grid] MVDR azimuth power of every detection (ULA channels only)."""
        r = self.covariance(np.asarray(snapshots, dtype=np.complex64), self.params.diagonal_loading)
        return self._spectrum(self._ula_inverse(r))

    def _spectrum(self, r_inv: np.ndarray) -> np.ndarray:
        # a^H Q a = sum_ij Q_ij conj(a_i) a_j: the flattened Q of every detection times the
        # precomputed [C*C, grid] matrix of conj(a_i) a_j, one GEMM for all detections and angles.
        n = r_inv.shape[0]
        quad = (r_inv.reshape(n, -1) @ self._quadratic_ula).real
        return 1.0 / np.maximum(quad, 1e-30)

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
        snapshots = np.asarray(snapshots, dtype=np.complex64)
        if len(snapshots) == 0:
            empty = np.zeros(0)
            return AngleEstimates(np.zeros(0, dtype=np.int64), empty, empty, empty)
        r = self.covariance(snapshots, self.params.diagonal_loading)
        spectrum = self._spectrum(self._ula_inverse(r))
        det, grid = self._select(spectrum)
        u = self.u_grid[grid]
        w = np.zeros_like(u)
        if self.has_elevation and len(det):
            w = self._elevation(batched_inverse(r), det, grid, u)
        return AngleEstimates(det, u, w, spectrum[det, grid])

    def _elevation(self, q: np.ndarray, det: np.ndarray, grid: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Closed-form MVDR elevation (module docstring, step 4) for each (detection, u)."""
        q_lu = q[:, self.lower[:, None], self.upper[None, :]].reshape(len(q), -1)  # [N, L*U]
        gamma = (q_lu @ self._quadratic_elevation)[det, grid]  # sum_lu conj(b_l) Q_lu b_u at each grid u
        w = (np.pi - np.angle(gamma)) / np.pi
        w = (w + 1.0) % 2.0 - 1.0
        limit = min(np.sin(np.radians(self.params.elevation_limit_deg)), 1.0)
        bound = np.minimum(limit, np.sqrt(np.maximum(1.0 - u ** 2, 0.0)))  # (u, w) stays a real direction
        return np.clip(w, -bound, bound)
