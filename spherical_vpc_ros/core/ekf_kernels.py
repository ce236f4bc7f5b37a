"""Compiled (numba) kernels of the mocap EKF: one call predicts, gates and fuses a sample.

The equations are those of :class:`spherical_vpc_ros.core.estimation.MocapEkf`: the
transition and its Jacobian F below, white-acceleration process noise Q, and the standard
EKF update in Joseph form (the same as filterpy's ``ExtendedKalmanFilter.update``, which the
tests use as the oracle). Compiled because the simulator fuses a sample every 10 ms of
simulated time: filterpy's generic update costs ≈ 70 µs a sample from Python, this ≈ 3 µs.
Compiled code is cached next to this module (or in ``$NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from spherical_vpc_ros.core.angles import wrap_scalar

# State layout: x = [n, e, d, v_fwd, v_lat, v_down, ψ, ω_z].
N, E, D, V_FWD, V_LAT, V_DOWN, YAW, YAW_RATE = range(8)
#: Mocap measures north, east, down and yaw.
MEASURED = (N, E, D, YAW)

#: :func:`predict_and_fuse` outcomes.
ACCEPTED, OUTLIER, DIVERGED = 0, 1, 2


#: The project's (−π, π] wrap, compiled for use inside the kernels.
_wrap = njit(cache=True)(wrap_scalar)


@njit(cache=True)
def _mul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B by loops: for 8×8 and smaller, 3–4× faster than numba's BLAS call."""
    rows, inner, cols = A.shape[0], A.shape[1], B.shape[1]
    out = np.zeros((rows, cols))
    for i in range(rows):
        for k in range(inner):
            a = A[i, k]
            if a != 0.0:
                for j in range(cols):
                    out[i, j] += a * B[k, j]
    return out


@njit(cache=True)
def _inverse_spd(S: np.ndarray) -> np.ndarray:
    """S⁻¹ of a small symmetric positive-definite S via Cholesky S = L Lᵀ (loops: LAPACK's
    call overhead is most of the cost at 4×4). All NaN when S is not positive definite."""
    n = S.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:  # also NaN
            return np.full((n, n), np.nan)
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    # L⁻¹ by forward substitution, then S⁻¹ = L⁻ᵀ L⁻¹.
    L_inv = np.zeros((n, n))
    for j in range(n):
        L_inv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            v = 0.0
            for k in range(j, i):
                v -= L[i, k] * L_inv[k, j]
            L_inv[i, j] = v / L[i, i]
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            v = 0.0
            for k in range(j, n):
                v += L_inv[k, i] * L_inv[k, j]
            out[i, j] = out[j, i] = v
    return out


@njit(cache=True)
def _sandwich(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B @ Aᵀ."""
    return _mul(_mul(A, B), A.T.copy())


@njit(cache=True)
def measurement_matrix() -> np.ndarray:
    """H (4×8): picks n, e, d and ψ."""
    H = np.zeros((4, 8))
    for row in range(4):
        H[row, MEASURED[row]] = 1.0
    return H


@njit(cache=True)
def predict(
    x: np.ndarray,
    P: np.ndarray,
    dt: float,
    yaw_rate_cmd: float,
    accel_down: float,
    yaw_damping: float,
    noise: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(x⁻, P⁻) after ``dt`` seconds; ``yaw_rate_cmd`` NaN = no command (ω held).

    ``accel_down`` = g − u_T cosφ cosθ / m (0 without a thrust input); ``noise`` = spectral
    densities (horizontal, vertical, yaw) of the white accelerations.
    """
    vf, vl, vd, psi, w = x[V_FWD], x[V_LAT], x[V_DOWN], x[YAW], x[YAW_RATE]
    c, si = math.cos(psi), math.sin(psi)
    F = np.eye(8)
    F[N, V_FWD], F[N, V_LAT], F[N, YAW] = c * dt, -si * dt, (-si * vf - c * vl) * dt
    F[E, V_FWD], F[E, V_LAT], F[E, YAW] = si * dt, c * dt, (c * vf - si * vl) * dt
    F[D, V_DOWN] = dt
    if math.isnan(yaw_rate_cmd):
        F[YAW, YAW_RATE] = dt
        w_next, commanded = w, 0.0
    else:  # eq. (10) discretised exactly
        decay = math.exp(-yaw_damping * dt)
        w_next, commanded = decay * w + (1 - decay) * yaw_rate_cmd, yaw_rate_cmd
        F[YAW_RATE, YAW_RATE] = decay
        F[YAW, YAW_RATE] = (1 - decay) / yaw_damping
    F[V_FWD, V_LAT], F[V_LAT, V_FWD] = w * dt, -w * dt
    F[V_FWD, YAW_RATE], F[V_LAT, YAW_RATE] = vl * dt, -vf * dt
    x_next = x.copy()
    x_next[N] = x[N] + (c * vf - si * vl) * dt
    x_next[E] = x[E] + (si * vf + c * vl) * dt
    x_next[D] = x[D] + vd * dt + 0.5 * accel_down * dt**2
    x_next[V_FWD] = vf + w * vl * dt
    x_next[V_LAT] = vl - w * vf * dt
    x_next[V_DOWN] = vd + accel_down * dt
    x_next[YAW] = _wrap(psi + F[YAW, YAW_RATE] * w + (dt - F[YAW, YAW_RATE]) * commanded)
    x_next[YAW_RATE] = w_next
    # White acceleration on the three axes (its effect on position taken as isotropic) and
    # on the yaw rate: the (position, velocity) block of each is q·[[dt³/3, dt²/2], [dt²/2, dt]].
    Q = np.zeros((8, 8))
    blocks = (
        (N, V_FWD, noise[0]),
        (E, V_LAT, noise[0]),
        (D, V_DOWN, noise[1]),
        (YAW, YAW_RATE, noise[2]),
    )
    for pos, vel, q in blocks:
        Q[pos, pos], Q[vel, vel] = q * dt**3 / 3, q * dt
        Q[pos, vel] = Q[vel, pos] = q * dt**2 / 2
    return x_next, _sandwich(F, P) + Q


@njit(cache=True)
def fuse(
    x: np.ndarray, P: np.ndarray, R: np.ndarray, z: np.ndarray, gate: float
) -> tuple[int, np.ndarray, np.ndarray]:
    """(outcome, x⁺, P⁺) of fusing z = [n, e, d, ψ] (yaw residual wrapped).

    OUTLIER (x, P returned unchanged) if the normalised innovation squared yᵀS⁻¹y exceeds
    ``gate`` or is NaN.
    """
    H = measurement_matrix()
    # H picks states, so H x, H P Hᵀ, yᵀS⁻¹y and K y are written as loops (numba's BLAS
    # calls cost more than these 4×8 products).
    y = np.empty(4)
    for row in range(4):
        y[row] = z[row] - x[MEASURED[row]]
    y[3] = _wrap(y[3])
    PHT = np.empty((8, 4))
    for i in range(8):
        for row in range(4):
            PHT[i, row] = P[i, MEASURED[row]]
    S = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            S[i, j] = PHT[MEASURED[i], j] + R[i, j]
    S_inv = _inverse_spd(S)
    nis = 0.0
    for i in range(4):
        for j in range(4):
            nis += y[i] * S_inv[i, j] * y[j]
    if not nis <= gate:
        return OUTLIER, x, P
    K = _mul(PHT, S_inv)
    x_new = x.copy()
    for i in range(8):
        for j in range(4):
            x_new[i] += K[i, j] * y[j]
    x_new[YAW] = _wrap(x_new[YAW])
    I_KH = np.eye(8) - _mul(K, H)
    return ACCEPTED, x_new, _sandwich(I_KH, P) + _sandwich(K, R)


@njit(cache=True)
def is_sane(x: np.ndarray, P: np.ndarray, max_abs_position_m: float) -> bool:
    """Finite, with the position inside the plausible range (no divergence)."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
        return False
    return max(abs(x[N]), abs(x[E]), abs(x[D])) <= 2 * max_abs_position_m


@njit(cache=True)
def predict_and_fuse(
    x: np.ndarray,
    P: np.ndarray,
    R: np.ndarray,
    z: np.ndarray,
    dt: float,
    yaw_rate_cmd: float,
    accel_down: float,
    yaw_damping: float,
    noise: np.ndarray,
    gate: float,
    max_abs_position_m: float,
) -> tuple[int, np.ndarray, np.ndarray]:
    """One mocap sample: predict by ``dt``, gate, fuse; (outcome, x, P).

    OUTLIER returns the inputs unchanged; DIVERGED means the fused state is not finite or
    not plausible (the caller re-initialises).
    """
    x_pred, P_pred = predict(x, P, dt, yaw_rate_cmd, accel_down, yaw_damping, noise)
    outcome, x_new, P_new = fuse(x_pred, P_pred, R, z, gate)
    if outcome == OUTLIER:
        return OUTLIER, x, P
    if not is_sane(x_new, P_new, max_abs_position_m):
        return DIVERGED, x_new, P_new
    return ACCEPTED, x_new, P_new


@functools.cache
def load_compiled() -> None:
    """Compile or load the kernels now, once per process (≈ 0.1 s from the cache, seconds
    cold), rather than on the first mocap sample, where it would stall the filter."""
    x, P = np.zeros(8), np.eye(8)
    predict_and_fuse(x, P, np.eye(4), np.zeros(4), 0.01, math.nan, 0.0, 1.0, np.ones(3), 1.0, 1.0)
    predict_and_fuse(x, P, np.eye(4), np.zeros(4), 0.01, 0.0, 0.0, 1.0, np.ones(3), 1.0, 1.0)
