"""Angle wrapping and the modulo-2π difference ⊖ of eqs. (22)–(23)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.types import FloatArray


def wrap_to_pi(angle: ArrayLike) -> FloatArray:
    """Wrap angle(s) to the half-open interval (−π, π]."""
    a = np.asarray(angle, dtype=np.float64)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    # np.mod maps +π to −π; the convention here is (−π, π].
    return np.where(wrapped <= -np.pi, wrapped + 2.0 * np.pi, wrapped)


def angle_diff(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Return a ⊖ b: the short-way difference a − b wrapped to (−π, π]."""
    return wrap_to_pi(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))
