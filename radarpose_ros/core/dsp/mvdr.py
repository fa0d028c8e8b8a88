"""Batched MVDR (Capon) angle estimation for all detections at once (thesis 4.5.6). No ROS import.

Angles are handled as direction cosines in ``radar_link``: ``u = sin(az) cos(el)``
along +y (left) and ``w = sin(el)`` along +z (up). A virtual channel at
``(a, e)`` half wavelengths sees a plane wave from ``(u, w)`` with phase
``pi (a u + e w)`` (core.radar.test_pattern and the simulator use the same sign).

1. Covariance per detection from its M snapshots ``x_m`` (rows of ``X``),
   ``R = sum_m x_m x_m^H / M``, with diagonal loading ``eps = delta * trace(R) / C``,
   and forward-backward averaging of the azimuth ULA (on by default: it
   decorrelates coherent reflections).
2. Azimuth: the MVDR spectrum ``P(u) = 1 / (a(u)^H R^-1 a(u))`` of the
   8-element half-wavelength ULA over a grid of azimuth angles, for all
   detections with one batched inverse and one matrix product. A
   forward-backward averaged ULA covariance is centro-Hermitian, so the unitary
   transform ``Q`` of unitary ESPRIT makes it real, ``Q^H R_fb Q = Re(Q^H R Q)``,
   and makes the centred steering vectors real too (``v = Q^H a``): the
   inverse and the spectrum are computed in real arithmetic, ``P = 1 / (v^T
   (Q^H R_fb Q)^-1 v)``, the same numbers at about half the work.
3. Angle selection per detection: the study's K highest-power grid angles, or
   the local maxima of the spectrum within ``peak_threshold_db`` of the highest
   (at most K), the study's own recommendation (7.0.1), or ``lobes``: the K
   highest of every lobe, a lobe being a grid angle that is the spectrum's
   highest within ``lobe_separation_deg`` either side and within
   ``lobe_threshold_db`` of the highest, with a dip of ``lobe_dip_db`` below
   the lower of two neighbouring lobes between them (else they are one), each
   grid angle belonging to the nearest lobe; only for detections of
   ``lobe_min_snr_db`` or more (a weak detection's spectrum has lobes of
   noise). A detection is a range-Doppler cell, and people side by side at one
   range (and still) share their cells: with ``top_k`` their K angles are
   shared out among them, the strongest taking most, so each has fewer points
   than alone; with ``lobes`` each keeps the K of its own lobe. A detection
   with one lobe gets exactly the ``top_k`` angles.
4. Elevation for each selected u, from the full array: with elevation indices
   0 and 1 only (the AWR1843BOOST), ``a^H Q a = alpha + 2 Re(gamma e^{j pi w})``
   for ``Q = R^-1``, so the MVDR elevation spectrum has its peak in closed form,
   ``w = (pi - arg gamma) / pi`` wrapped into [-1, 1], then clipped to the
   elevation field of view. No elevation grid is searched. Only the
   lower-upper block of ``Q`` is needed; with fewer snapshots than channels
   (M = 9 < C = 12) it comes from the Woodbury identity, ``R^-1 = (I - Y (M eps
   I + Y^H Y)^-1 Y^H) / eps`` with ``Y = X^T``: an M x M system solved for the
   upper channels' columns only, instead of a C x C inverse.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from radarpose_ros.core.radar.config import longest_ula

SELECTIONS = ("top_k", "peaks", "lobes")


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
    selection: str = "lobes"  # K per lobe of the spectrum; or "top_k" (the study's K highest-power angles), "peaks"
    angles_per_detection: int = 10  # K
    peak_threshold_db: float = 6.0  # "peaks": keep maxima within this of the highest
    lobe_threshold_db: float = 10.0  # "lobes": a lobe is within this of the highest,
    lobe_separation_deg: float = 10.0  # the highest within this either side,
    lobe_dip_db: float = 3.0  # and the spectrum dips this far below the lower of two lobes between them
    lobe_min_snr_db: float = 9.0  # "lobes": weaker detections (a noise-like spectrum's lobes) get the top K


@dataclasses.dataclass
class AngleEstimates:
    """One row per (detection, selected angle): index of the detection, u, w, MVDR power."""

    detection: np.ndarray  # int64 [P]
    u: np.ndarray  # float64 [P]
    w: np.ndarray  # float64 [P]
    power: np.ndarray  # float64 [P], Capon power at (u, w)


def inverse_batch_last(r: np.ndarray) -> np.ndarray:
    """Inverses of a batch [C, C, N] of Hermitian positive-definite matrices (loaded covariances),
    the batch on the last axis.

    Gauss-Jordan elimination without pivoting (not needed for positive-definite
    matrices), vectorised over the batch: C steps of a few whole-batch NumPy
    operations. With the batch last every operation runs over contiguous memory,
    which makes it about 1.7 times faster than with the batch first, and faster
    than ``np.linalg.inv``, which calls LAPACK once per matrix.
    """
    a = np.array(r, copy=True)
    for k in range(a.shape[0]):
        pivot = 1.0 / a[k, k]
        row = a[k] * pivot
        column = a[:, k].copy()
        a -= column[:, None, :] * row[None, :, :]
        a[k] = row
        a[:, k] = -column * pivot
        a[k, k] = pivot
    return a


def solve_batch_last(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^-1 B`` for a batch of Hermitian positive-definite ``a`` [n, n, N] and right-hand sides ``b``
    [n, r, N], the batch on the last axis: Gauss-Jordan elimination of the augmented [A | B], without
    pivoting, only the columns right of each pivot updated. Cheaper than ``inverse_batch_last`` followed
    by the product when r is small."""
    n = a.shape[0]
    augmented = np.concatenate([a, b], axis=1)
    for k in range(n):
        row = augmented[k, k + 1:] * (1.0 / augmented[k, k])
        augmented[:, k + 1:] -= augmented[:, k:k + 1] * row
        augmented[k, k + 1:] = row
    return augmented[:, n:]


def batched_inverse(r: np.ndarray) -> np.ndarray:
    """Inverses of a batch [N, C, C] of Hermitian positive-definite matrices (``inverse_batch_last``)."""
    return np.moveaxis(inverse_batch_last(np.moveaxis(np.asarray(r), 0, -1)), -1, 0)


def steering(azimuth_index: np.ndarray, u: np.ndarray) -> np.ndarray:
    """[channels, grid] steering vectors of a ULA with element positions in half wavelengths."""
    return np.exp(1j * np.pi * np.outer(azimuth_index, u))


def _loaded_covariance(x: np.ndarray, eps: np.ndarray, snapshots: int | None = None) -> np.ndarray:
    """[C, C, N] sum_m x_m x_m^H / M + eps I of snapshots [M, C, N] (detections on the last axis);
    ``snapshots`` is M when the rows of ``x`` are not the snapshots themselves (real and imaginary
    parts stacked). One batched matrix product (N small GEMMs), then to the batch-last layout."""
    per_detection = np.ascontiguousarray(x.transpose(2, 1, 0))  # [N, C, M]
    r = np.matmul(per_detection, per_detection.conj().transpose(0, 2, 1))  # [N, C, C]
    r = np.ascontiguousarray(r.transpose(1, 2, 0))
    r /= snapshots or x.shape[0]
    diagonal = np.arange(x.shape[1])
    r[diagonal, diagonal, :] += eps.astype(r.real.dtype)
    return r


def unitary_centro(n: int) -> np.ndarray:
    """The sparse unitary ``Q`` [n, n] that turns centro-Hermitian matrices real (``Q^H R Q``) and
    the steering vectors of an n-element ULA, phase-centred, into real vectors."""
    k = n // 2
    eye, flip = np.eye(k), np.fliplr(np.eye(k))
    q = np.zeros((n, n), dtype=np.complex128)
    q[:k, :k], q[:k, n - k:] = eye, 1j * eye
    q[n - k:, :k], q[n - k:, n - k:] = flip, -1j * flip
    if n % 2:
        q[k, k] = np.sqrt(2.0)
    return q / np.sqrt(2.0)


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
        positions = self.azimuth_index[self.ula].astype(np.float64)
        a = steering(positions - positions.mean(), self.u_grid)  # phase-centred [n, grid]
        if params.forward_backward:
            q = unitary_centro(len(self.ula))
            self._unitary_conj = q.conj().astype(np.complex64)
            v = (q.conj().T @ a).real  # Q^H a, real
            self._quadratic_ula = (v[:, None, :] * v[None, :, :]).reshape(-1, len(self.u_grid)).astype(np.float32)
        else:
            a = a.astype(np.complex64)
            # a^H Q a = sum_ij Q_ij conj(a_i) a_j: [n*n, grid]
            self._quadratic_ula = (a.conj()[:, None, :] * a[None, :, :]).reshape(-1, len(self.u_grid))
        self.has_elevation = bool((self.elevation_index == 1).any())
        self.lower = np.flatnonzero(self.elevation_index == 0)
        self.upper = np.flatnonzero(self.elevation_index == 1)
        limit = min(np.sin(np.radians(params.elevation_limit_deg)), 1.0)
        # |w| at most the limit, and (u, w) a real direction: u^2 + w^2 <= 1.
        self._elevation_bound = np.minimum(limit, np.sqrt(np.maximum(1.0 - self.u_grid ** 2, 0.0)))
        b = steering(self.azimuth_index, self.u_grid).astype(np.complex64)  # [C, grid]
        self._quadratic_elevation = (b[self.lower].conj()[:, None, :] * b[self.upper][None, :, :]).reshape(
            -1, len(self.u_grid))  # [L*U, grid]

    @staticmethod
    def covariance(snapshots: np.ndarray, loading: float) -> np.ndarray:
        """[N, C, C] loaded sample covariance R = sum_m x_m x_m^H / M of snapshots X [N, M, C]."""
        eps = MvdrEstimator.loading_level(snapshots, loading)
        return np.moveaxis(_loaded_covariance(snapshots.transpose(1, 2, 0), eps), -1, 0)

    @staticmethod
    def loading_level(snapshots: np.ndarray, loading: float) -> np.ndarray:
        """[N] diagonal loading eps = delta * trace(R) / C, from the snapshots X [N, M, C] directly."""
        snapshots = np.ascontiguousarray(snapshots, dtype=np.complex64)
        floats = snapshots.view(np.float32).reshape(len(snapshots), -1)  # re, im of every value
        power = np.einsum("ij,ij->i", floats, floats) / (snapshots.shape[1] * snapshots.shape[2])
        return loading * power + 1e-12

    def azimuth_spectrum(self, snapshots: np.ndarray) -> np.ndarray:
        """[N, grid] MVDR azimuth power of every detection (ULA channels only)."""
        snapshots = np.asarray(snapshots, dtype=np.complex64)
        eps = self.loading_level(snapshots, self.params.diagonal_loading)
        return self._spectrum(np.ascontiguousarray(snapshots.transpose(1, 2, 0)), eps)

    # From here on arrays keep the detections on their last axis (inverse_batch_last):
    # snapshots [M, C, N], covariances [C, C, N].

    def _spectrum(self, x_all: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """[N, grid] azimuth spectrum from snapshots [M, C, N] and loading eps [N]."""
        n = x_all.shape[2]
        size = len(self.ula)
        x = x_all[:, self.ula, :]  # [M, n, N]
        if self.params.forward_backward:
            # z_m = Q^H x_m; Re(Q^H R Q) = sum_m (Re z_m Re z_m^T + Im z_m Im z_m^T) / M.
            z = np.matmul(self._unitary_conj.T, x)  # [M, n, N]
            r = _loaded_covariance(np.concatenate([z.real, z.imag], axis=0), eps, snapshots=len(z))
        else:
            r = _loaded_covariance(x, eps)
        # v^H R^-1 v = sum_ij (R^-1)_ij conj(v_i) v_j: the precomputed [n*n, grid] matrix of
        # conj(v_i) v_j times the flattened inverses, one GEMM for all detections and angles.
        quad = (inverse_batch_last(r).reshape(size * size, n).T @ self._quadratic_ula).real  # [N, grid]
        return 1.0 / np.maximum(quad, 1e-30)

    def _lower_upper_inverse(self, x: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """[L, U, N]: the block of R^-1 between the lower and the upper elevation row (loaded R, no
        forward-backward averaging), from snapshots [M, C, N]."""
        m, c, _ = x.shape
        lower, upper = x[:, self.lower, :], x[:, self.upper, :].conj()
        if m >= c:
            return inverse_batch_last(_loaded_covariance(x, eps))[self.lower[:, None], self.upper[None, :], :]
        # Woodbury (module docstring, step 4): the identity has no lower-upper entries, so
        # Q_lu = -(X_L^T (M eps I + conj(X) X^T)^-1 conj(X_U)) / eps.
        # M eps I + conj(X) X^T: the loaded "covariance" of the M snapshot vectors over the C channels.
        per_detection = x.transpose(2, 0, 1)  # [N, M, C], a view
        g = np.ascontiguousarray(np.matmul(per_detection.conj(), per_detection.transpose(0, 2, 1)).transpose(1, 2, 0))
        diagonal = np.arange(m)
        g[diagonal, diagonal, :] += (m * eps).astype(g.real.dtype)  # [M, M, N]
        right = solve_batch_last(g, upper)  # G^-1 conj(X_U): [M, U, N]
        block = (lower[:, :, None, :] * right[:, None, :, :]).sum(axis=0)  # [L, U, N]
        block *= -1.0 / eps
        return block

    def _select(self, spectrum: np.ndarray, snr_db: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(detection index, grid index) of the selected angles."""
        k = min(self.params.angles_per_detection, spectrum.shape[1])
        if self.params.selection == "lobes":
            return self._select_lobes(spectrum, k, snr_db)
        if self.params.selection == "top_k":
            return self._top_k(spectrum, k)
        padded = np.pad(spectrum, ((0, 0), (1, 1)), constant_values=-np.inf)
        is_peak = (spectrum > padded[:, :-2]) & (spectrum >= padded[:, 2:])
        is_peak &= spectrum >= spectrum.max(axis=1, keepdims=True) * 10 ** (-self.params.peak_threshold_db / 10)
        ranked = np.where(is_peak, spectrum, -np.inf)
        top = np.argsort(-ranked, axis=1)[:, :k]
        keep = np.take_along_axis(is_peak, top, axis=1)
        rows = np.repeat(np.arange(spectrum.shape[0]), k).reshape(-1, k)
        return rows[keep], top[keep]

    def _lobes(self, spectrum: np.ndarray) -> np.ndarray:
        """[N, grid] bool: the lobes of every detection's spectrum (module docstring, step 3)."""
        reach = max(1, int(round(self.params.lobe_separation_deg / self.params.azimuth_step_deg)))
        highest = ndimage.maximum_filter1d(spectrum, size=2 * reach + 1, axis=1, mode="constant", cval=-np.inf)
        floor = spectrum.max(axis=1, keepdims=True) * 10 ** (-self.params.lobe_threshold_db / 10)
        lobes = (spectrum == highest) & (spectrum >= floor)
        # a flat top (equal neighbours) is one lobe: its first angle
        lobes[:, 1:] &= ~(lobes[:, :-1] & (spectrum[:, 1:] == spectrum[:, :-1]))
        rows, cols = np.nonzero(lobes)  # row-major: each row's lobes from left to right
        if len(rows) <= len(spectrum):
            return lobes
        # Two neighbouring lobes without a dip of lobe_dip_db below the lower between them are one: the
        # lower is dropped (a noise-like spectrum's ripples, not two reflectors).
        flat = spectrum.ravel()
        at = rows * spectrum.shape[1] + cols
        valley = np.minimum.reduceat(flat, at)[:-1]  # from each lobe up to the next one
        pair = rows[1:] == rows[:-1]
        peak = flat[at]
        lower = np.minimum(peak[:-1], peak[1:])
        joined = pair & (valley > lower * 10 ** (-self.params.lobe_dip_db / 10))
        drop = np.zeros(len(at), dtype=bool)
        drop[:-1] |= joined & (peak[:-1] < peak[1:])
        drop[1:] |= joined & (peak[1:] <= peak[:-1])
        lobes[rows[drop], cols[drop]] = False
        return lobes

    def _select_lobes(self, spectrum: np.ndarray, k: int,
                      snr_db: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` highest grid angles of every lobe; the plain top ``k`` of a detection with one lobe or
        an SNR under ``lobe_min_snr_db``."""
        strong = (np.ones(len(spectrum), dtype=bool) if snr_db is None
                  else np.asarray(snr_db) >= self.params.lobe_min_snr_db)
        lobes = np.zeros(spectrum.shape, dtype=bool)
        if strong.any():
            lobes[strong] = self._lobes(spectrum[strong])
        several = lobes.sum(axis=1) > 1
        if not several.any():
            return self._top_k(spectrum, k)
        rows = np.flatnonzero(several)
        part, marks = spectrum[rows], lobes[rows]
        size = part.shape[1]
        grid = np.arange(size)
        # the nearest lobe of every grid angle: the last lobe at or before it and the first at or after
        before = np.maximum.accumulate(np.where(marks, grid, -size), axis=1)
        after = np.minimum.accumulate(np.where(marks, grid, 2 * size)[:, ::-1], axis=1)[:, ::-1]
        nearest = np.where(after - grid < grid - before, after, before)
        # one row per lobe: its detection's spectrum with every angle of another lobe at -inf, then its top k
        lobe_row, lobe_at = np.nonzero(marks)
        own = np.where(nearest[lobe_row] == lobe_at[:, None], part[lobe_row], -np.inf)
        kth = np.sort(own, axis=1)[:, -min(k, size)]
        picked_lobe, grid_multi = np.nonzero((own >= kth[:, None]) & (own > -np.inf))
        det_multi = rows[lobe_row[picked_lobe]]
        single = np.flatnonzero(~several)
        det_single, grid_single = self._top_k(spectrum[single], k)
        det = np.concatenate([single[det_single], det_multi])
        grid_all = np.concatenate([grid_single, grid_multi])
        by_detection = np.argsort(det * size + grid_all, kind="stable")  # row-major, as the other selections
        return det[by_detection], grid_all[by_detection]

    def _top_k(self, spectrum: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(detection index, grid index) of the ``k`` highest grid angles of every detection."""
        # The k-th highest value of each row from a (SIMD) sort, then every value at or above
        # it: faster than argpartition row by row. Ties at the k-th value would give more.
        kth = np.sort(spectrum, axis=1)[:, -k]
        selected = np.flatnonzero(spectrum >= kth[:, None])  # row-major, as np.nonzero; faster
        if len(selected) == k * spectrum.shape[0]:
            return np.divmod(selected, spectrum.shape[1])
        top = np.argpartition(-spectrum, k - 1, axis=1)[:, :k]
        return np.repeat(np.arange(spectrum.shape[0]), k), top.ravel()

    def estimate(self, snapshots: np.ndarray, snr_db: np.ndarray | None = None) -> AngleEstimates:
        """Angles of every detection; snapshots [N, M, C] complex; ``snr_db`` [N] (the CFAR's), for
        ``lobes``: a detection below ``lobe_min_snr_db`` gets the plain top K (without ``snr_db``, every
        detection may have several lobes)."""
        snapshots = np.asarray(snapshots, dtype=np.complex64)
        if len(snapshots) == 0:
            empty = np.zeros(0)
            return AngleEstimates(np.zeros(0, dtype=np.int64), empty, empty, empty)
        eps = self.loading_level(snapshots, self.params.diagonal_loading)
        x = np.ascontiguousarray(snapshots.transpose(1, 2, 0))  # [M, C, N]
        spectrum = self._spectrum(x, eps)
        det, grid = self._select(spectrum, snr_db)
        u = self.u_grid[grid]
        w = np.zeros_like(u)
        if self.has_elevation and len(det):
            w = self._elevation(self._lower_upper_inverse(x, eps), det, grid)
        return AngleEstimates(det, u, w, spectrum[det, grid])

    def _elevation(self, q_lu: np.ndarray, det: np.ndarray, grid: np.ndarray) -> np.ndarray:
        """Closed-form MVDR elevation (module docstring, step 4) for each (detection, u); q_lu [L, U, N]."""
        q_lu = q_lu.reshape(-1, q_lu.shape[-1])  # [L*U, N]
        gamma = (self._quadratic_elevation.T @ q_lu)[grid, det]  # sum_lu conj(b_l) Q_lu b_u at each grid u
        # w = (pi - arg gamma) / pi wrapped into [-1, 1] is arg(-conj(gamma)) / pi.
        w = np.arctan2(gamma.imag, -gamma.real) / np.pi
        bound = self._elevation_bound[grid]
        return np.clip(w, -bound, bound)
