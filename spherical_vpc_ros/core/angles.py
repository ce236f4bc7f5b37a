"""Angle wrapping and the modulo-2π difference ⊖ of eqs. (22)–(23).

One convention, (−π, π], in three forms: numpy arrays (:func:`wrap_to_pi`), plain floats on
hot paths (:func:`wrap_scalar`) and CasADi symbolics inside the OCP (:func:`wrap_symbolic`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.types import FloatArray


def wrap_to_pi(angle: ArrayLike) -> FloatArray:
    """Wrap angle(s) to the half-open interval (−π, π]."""
    a = np.asarray(angle, dtype=np.float64)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    # np.mod maps +π to −π; the convention here is (−π, π].
    return np.where(wrapped <= -np.pi, wrapped + 2.0 * np.pi, wrapped)


def wrap_scalar(angle: float) -> float:
    """:func:`wrap_to_pi` for one float (the same formula), without numpy's per-call
    overhead: the EKF and the avoider's hot paths."""
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    return wrapped + 2.0 * math.pi if wrapped <= -math.pi else wrapped


def wrap_symbolic(angle: Any) -> Any:
    """:func:`wrap_to_pi` for a CasADi SX/MX expression (smooth away from ±π)."""
    import casadi as ca

    return ca.atan2(ca.sin(angle), ca.cos(angle))


def angle_diff(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Return a ⊖ b: the short-way difference a − b wrapped to (−π, π]."""
    return wrap_to_pi(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))
