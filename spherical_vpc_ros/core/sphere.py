"""Spherical point features (σ, γ), eq. (3), and the spherical image Jacobian, eqs. (14)–(17).

Convention (written once, used everywhere): the sphere is aligned with the body FRD frame;
σ is the colatitude measured from the body +z (down) axis, γ the azimuth in the body x–y
plane measured from forward towards the right wing. s = (π/2, 0) is straight ahead; an
object below the aircraft has σ < π/2.

Eq. (15) of the paper is misprinted; :func:`point_jacobian` is the standard spherical point
Jacobian (Corke 2010), checked against finite differences of the projection in the tests.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.types import Bearing, Feature, FloatArray

#: Minimum distance from the poles (rad) below which γ and the Jacobian are undefined.
POLE_TOLERANCE = 1e-9


def bearing_to_features(bearing: ArrayLike) -> Feature:
    """Map direction vector(s) (…, 3) in the sphere frame to features (…, 2) = (σ, γ).

    σ = atan2(√(X² + Y²), Z), γ = atan2(Y, X) (eq. 3 inverted; not arcsin, which fails
    behind the equator). Raises :class:`GeometryError` for non-finite or zero vectors and
    for directions on a pole, where γ is undefined.
    """
    b = np.asarray(bearing, dtype=np.float64)
    if b.shape == (3,):  # one bearing: scalar math, 15× faster than the array path
        return _one_bearing_to_features(float(b[0]), float(b[1]), float(b[2]))
    if b.shape[-1] != 3:
        raise GeometryError(f"bearing must have 3 components, got shape {b.shape}")
    if not np.all(np.isfinite(b)):
        raise GeometryError("bearing contains NaN or inf")
    norm = np.linalg.norm(b, axis=-1)
    if np.any(norm < 1e-12):
        raise GeometryError("bearing has zero length")
    horizontal = np.hypot(b[..., 0], b[..., 1])
    if np.any(horizontal / norm < POLE_TOLERANCE):
        raise GeometryError("bearing is on a pole of the sphere: azimuth undefined")
    sigma = np.arctan2(horizontal, b[..., 2])
    gamma = np.arctan2(b[..., 1], b[..., 0])
    return np.stack([sigma, gamma], axis=-1)


def _one_bearing_to_features(x: float, y: float, z: float) -> Feature:
    """:func:`bearing_to_features` of a single vector (same checks, same formulas)."""
    return np.array(vector_to_features(x, y, z))


def vector_to_features(x: float, y: float, z: float) -> tuple[float, float]:
    """(σ, γ) of one direction vector as floats: :func:`bearing_to_features`' scalar form."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise GeometryError("bearing contains NaN or inf")
    norm = math.sqrt(x * x + y * y + z * z)
    if norm < 1e-12:
        raise GeometryError("bearing has zero length")
    horizontal = math.hypot(x, y)
    if horizontal / norm < POLE_TOLERANCE:
        raise GeometryError("bearing is on a pole of the sphere: azimuth undefined")
    return math.atan2(horizontal, z), math.atan2(y, x)


def features_to_bearing(features: ArrayLike) -> Bearing:
    """Unit direction(s) (…, 3) from features (…, 2) = (σ, γ), eq. (3) with r = 1."""
    s = np.asarray(features, dtype=np.float64)
    if s.shape[-1] != 2 or not np.all(np.isfinite(s)):
        raise GeometryError(f"features must be finite (σ, γ) pairs, got {s!r}")
    sigma, gamma = s[..., 0], s[..., 1]
    return np.stack(
        [np.sin(sigma) * np.cos(gamma), np.sin(sigma) * np.sin(gamma), np.cos(sigma)], axis=-1
    )


def _check_jacobian_inputs(sigma: float, range_m: float) -> None:
    if not (np.isfinite(sigma) and np.isfinite(range_m)):
        raise GeometryError("σ and range must be finite")
    if range_m <= 0.0:
        raise GeometryError(f"range must be positive, got {range_m}")
    if abs(np.sin(sigma)) < POLE_TOLERANCE:
        raise GeometryError("σ is at a pole: the spherical Jacobian is undefined (1/sin σ)")


def point_jacobian(sigma: float, gamma: float, range_m: float) -> FloatArray:
    """Full 2×6 spherical point Jacobian: d(σ, γ)/dt = L · (v, ω).

    Parameters
    ----------
    sigma, gamma
        Feature (rad).
    range_m
        Range ‖P‖ to the point (m), not depth. The controller passes r* instead.

    Returns
    -------
    numpy.ndarray
        Shape (2, 6); rows (σ̇, γ̇), columns (v_x, v_y, v_z, ω_x, ω_y, ω_z) of the sphere
        frame's own velocity, for a static point.
    """
    _check_jacobian_inputs(sigma, range_m)
    ss, cs, sg, cg = np.sin(sigma), np.cos(sigma), np.sin(gamma), np.cos(gamma)
    r = range_m
    return np.array(
        [
            [-cg * cs / r, -sg * cs / r, ss / r, sg, -cg, 0.0],
            [sg / (r * ss), -cg / (r * ss), 0.0, cg * cs / ss, sg * cs / ss, -1.0],
        ]
    )


def reduced_feature_rates(
    sigma: float, gamma: float, *, v_x: float, v_z: float, omega_z: float, range_m: float
) -> FloatArray:
    """Feature rates (σ̇, γ̇) of eqs. (16)–(17): de-rotated features, v_y = ω_x = ω_y = 0."""
    _check_jacobian_inputs(sigma, range_m)
    sigma_dot = -np.cos(sigma) * np.cos(gamma) / range_m * v_x + np.sin(sigma) / range_m * v_z
    gamma_dot = np.sin(gamma) / (range_m * np.sin(sigma)) * v_x - omega_z
    return np.array([sigma_dot, gamma_dot])
