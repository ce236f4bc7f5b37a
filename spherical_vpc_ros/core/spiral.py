"""Conical-spiral kinematics (paper §III-B, ref. [15]; derivation in shared/notes/math.md §6).

α is the angle between the velocity and the line of sight to the apex (the object), β the
half-angle of the cone (apex at the object, vertical axis) on which the path lies. Then

    ṙ = −V cos α,   θ̇ = V sin α / (r sin β),   r(θ) = r₀ exp(−sin β cot α (θ − θ₀)),

with θ the angle swept about the cone axis. |α| > π/2 is the divergent spiral the paper
flies: range grows by exp(2π sin β |cot α|) per revolution.
"""

from __future__ import annotations

import numpy as np

from spherical_vpc_ros.core.errors import GeometryError


def spiral_range(theta: np.ndarray | float, *, r0: float, alpha: float, beta: float) -> np.ndarray:
    """Range to the apex after sweeping θ − θ₀ = ``theta`` (rad) about the cone axis."""
    if np.isclose(np.sin(alpha), 0.0):
        raise GeometryError("α = 0 or π is a straight line through the apex, not a spiral")
    return r0 * np.exp(-np.sin(beta) * np.asarray(theta) / np.tan(alpha))


def spiral_rates(
    range_m: float, *, speed: float, alpha: float, beta: float
) -> tuple[float, float]:
    """(ṙ, θ̇) on the spiral for range r (m) and speed V (m/s)."""
    if range_m <= 0.0 or np.isclose(np.sin(beta), 0.0):
        raise GeometryError("range must be positive and the cone must not be degenerate")
    return -speed * np.cos(alpha), speed * np.sin(alpha) / (range_m * np.sin(beta))


def growth_per_revolution(*, alpha: float, beta: float) -> float:
    """Range ratio r(θ₀ + 2π)/r(θ₀) of the spiral; > 1 means divergent."""
    return float(np.exp(-2.0 * np.pi * np.sin(beta) / np.tan(abs(alpha))))


def spiral_angles_from_features(sigma: float, gamma: float) -> tuple[float, float]:
    """(α, β) of the spiral flown while holding de-rotated features (σ, γ) with no sideslip.

    Holding σ̇ = 0 with forward speed v_x needs v_z = v_x cos σ cos γ / sin σ (eq. 16 with
    the true range). The velocity direction in the level frame is then ∝ (sin σ, 0,
    cos σ cos γ), the line of sight is (sin σ cos γ, sin σ sin γ, cos σ), so

        cos α = cos γ / √(sin²σ + cos²σ cos²γ),

    and the line of sight keeps angle σ with the down axis: the aircraft lies on the cone of
    half-angle β = σ about the vertical through the object (measured from the upward axis
    when the object is below, σ < π/2).
    """
    if np.isclose(np.sin(sigma), 0.0):
        raise GeometryError("σ at a pole has no spiral")
    cos_alpha = np.cos(gamma) / np.sqrt(np.sin(sigma) ** 2 + (np.cos(sigma) * np.cos(gamma)) ** 2)
    return float(np.arccos(np.clip(cos_alpha, -1.0, 1.0))), float(sigma)
