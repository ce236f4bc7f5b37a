"""Spherical features, the image Jacobian, de-rotation and conical spirals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from spherical_vpc_ros.core.angles import angle_diff
from spherical_vpc_ros.core.derotation import (
    derotate,
    level_from_body,
    rerotate,
    rotate_level_from_body,
)
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.sphere import (
    bearing_to_features,
    features_to_bearing,
    point_jacobian,
    reduced_feature_rates,
    vector_to_features,
)
from spherical_vpc_ros.core.spiral import (
    growth_per_revolution,
    spiral_angles_from_features,
    spiral_range,
    spiral_rates,
)

coord = st.floats(-10.0, 10.0, allow_nan=False)
vel = st.floats(-2.0, 2.0, allow_nan=False)


def _features_of_point_seen_from(point, position, rotation_world_body):
    """(σ, γ) of a static world point seen from a moving sphere frame."""
    return bearing_to_features(rotation_world_body.T @ (point - position))


def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@given(coord, coord, coord, vel, vel, vel, vel, vel, vel)
def test_point_jacobian_matches_finite_differences(X, Y, Z, vx, vy, vz, wx, wy, wz):
    P = np.array([X, Y, Z])
    R = float(np.linalg.norm(P))
    assume(R > 0.5 and math.hypot(X, Y) / R > 0.05)
    v, w = np.array([vx, vy, vz]), np.array([wx, wy, wz])
    sigma, gamma = bearing_to_features(P)
    h = 1e-6

    # Moving frame: position p(t) = v t, orientation R(t) = expm([w]× t) (body velocities).
    def feats(t):
        rot = Rotation.from_rotvec(w * t).as_matrix()
        return _features_of_point_seen_from(P, v * t, rot)

    numeric = (feats(h) - feats(-h)) / (2 * h)
    numeric[1] = float(angle_diff(feats(h)[1], feats(-h)[1])) / (2 * h)
    analytic = point_jacobian(sigma, gamma, R) @ np.concatenate([v, w])
    assert np.allclose(analytic, numeric, atol=1e-6, rtol=1e-6)


@given(st.floats(0.2, 2.9), st.floats(-3.1, 3.1), vel, vel, vel, st.floats(0.5, 5))
def test_reduced_rates_are_the_full_jacobian_without_sideslip(sigma, gamma, vx, vz, wz, r):
    full = point_jacobian(sigma, gamma, r) @ np.array([vx, 0, vz, 0, 0, wz])
    reduced = reduced_feature_rates(sigma, gamma, v_x=vx, v_z=vz, omega_z=wz, range_m=r)
    assert np.allclose(full, reduced, atol=1e-12)


def test_feature_convention():
    assert np.allclose(bearing_to_features([1, 0, 0]), [math.pi / 2, 0])  # forward
    assert np.allclose(bearing_to_features([0, 1, 0]), [math.pi / 2, math.pi / 2])  # right
    below = bearing_to_features([1, 0, 1])  # ahead and below (z down)
    assert below[0] < math.pi / 2
    behind_below = bearing_to_features([-1, 0, 0.2])  # behind the equator: not arcsin's answer
    assert behind_below[0] == pytest.approx(math.atan2(1.0, 0.2))


@given(st.floats(0.01, 3.13), st.floats(-3.14, 3.14))
def test_features_round_trip(sigma, gamma):
    s = bearing_to_features(features_to_bearing([sigma, gamma]))
    assert s[0] == pytest.approx(sigma, abs=1e-9)
    assert float(angle_diff(s[1], gamma)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("bad", [[0, 0, 0], [np.nan, 0, 1], [0, 0, 1], [0, 0, -3], [np.inf, 1, 0]])
def test_bad_bearings_raise(bad):
    with pytest.raises(GeometryError):
        bearing_to_features(bad)


def test_jacobian_refuses_poles_and_bad_range():
    with pytest.raises(GeometryError):
        point_jacobian(0.0, 0.3, 2.0)
    with pytest.raises(GeometryError):
        point_jacobian(1.0, 0.3, 0.0)
    with pytest.raises(GeometryError):
        reduced_feature_rates(math.pi, 0.0, v_x=1, v_z=0, omega_z=0, range_m=2)


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-3.1, 3.1), coord, coord, coord)
def test_derotation_against_scipy_rotation(roll, pitch, yaw, X, Y, Z):
    p_world = np.array([X, Y, Z])
    assume(np.linalg.norm(p_world) > 0.1 and math.hypot(X, Y) > 0.05)
    body_to_world = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    bearing_body = body_to_world.inv().apply(p_world)
    level = Rotation.from_euler("Z", yaw).inv().apply(p_world)  # the yaw-only frame
    expected = bearing_to_features(level)
    got = derotate(bearing_body, roll, pitch)
    assert got[0] == pytest.approx(expected[0], abs=1e-9)
    assert float(angle_diff(got[1], expected[1])) == pytest.approx(0.0, abs=1e-9)
    back = rerotate(got, roll, pitch)
    assert np.allclose(back, bearing_body / np.linalg.norm(bearing_body), atol=1e-9)


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), coord, coord, coord)
def test_scalar_rotation_is_the_matrix_and_its_transpose(roll, pitch, x, y, z):
    R = level_from_body(roll, pitch)
    v = np.array([x, y, z])
    np.testing.assert_allclose(rotate_level_from_body(roll, pitch, x, y, z), R @ v, atol=1e-12)
    back = rotate_level_from_body(roll, pitch, x, y, z, inverse=True)
    np.testing.assert_allclose(back, R.T @ v, atol=1e-12)
    assume(math.hypot(x, y) > 1e-3)
    np.testing.assert_array_equal(vector_to_features(x, y, z), bearing_to_features(v))


def test_level_rotation_is_a_rotation_and_refuses_nan():
    R = level_from_body(0.3, -0.2)
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    with pytest.raises(GeometryError):
        level_from_body(np.nan, 0.0)
    with pytest.raises(GeometryError):
        rotate_level_from_body(0.0, np.inf, 1.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("sigma_deg", "gamma_deg"), [(70, 110), (80, 120), (70, 90), (110, -100), (60, 60)]
)
def test_constant_features_fly_the_conical_spiral(sigma_deg, gamma_deg):
    """Hold (σ, γ) with no sideslip at the true range: the path is r(θ) of math.md §6."""
    sigma, gamma, speed = math.radians(sigma_deg), math.radians(gamma_deg), 0.2
    ell = features_to_bearing([sigma, gamma])  # line of sight in the level frame
    r0 = 2.0
    obj = np.zeros(3)

    def rhs(_t, y):
        pos, psi = y[:3], y[3]
        r = np.linalg.norm(obj - pos)
        v_z = speed * math.cos(sigma) * math.cos(gamma) / math.sin(sigma)  # σ̇ = 0
        omega_z = speed * math.sin(gamma) / (r * math.sin(sigma))  # γ̇ = 0
        c, s = math.cos(psi), math.sin(psi)
        velocity = np.array([c * speed, s * speed, v_z])
        return [*velocity, omega_z]

    alpha, beta = spiral_angles_from_features(sigma, gamma)
    # A converging spiral reaches the apex at t = r0 / (V cos α): stop well before it.
    duration = 40.0 if math.cos(alpha) <= 1e-9 else 0.7 * r0 / (speed * math.cos(alpha))
    start = obj - r0 * ell  # ψ = 0: the level frame is the world frame
    sol = solve_ivp(rhs, (0, duration), [*start, 0.0], rtol=1e-10, atol=1e-12, dense_output=True)
    t = np.linspace(0, duration, 400)
    pos = sol.sol(t)[:3].T
    rel = pos - obj
    r = np.linalg.norm(rel, axis=1)
    theta = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    predicted = spiral_range(np.abs(theta - theta[0]), r0=r0, alpha=alpha, beta=beta)
    assert np.allclose(r, predicted, rtol=1e-6)
    # The features really stayed constant along the path (cone half-angle σ).
    cone = np.arccos(np.clip(-rel[:, 2] / r, -1, 1))
    assert np.allclose(np.cos(cone), math.cos(sigma), atol=1e-7)
    # |γ| > 90° diverges, |γ| = 90° circles, |γ| < 90° converges: range and law agree.
    expected_trend = np.sign(round(-math.cos(gamma), 9))
    assert np.sign(round(r[-1] - r0, 6)) == expected_trend
    assert np.sign(round(growth_per_revolution(alpha=alpha, beta=beta) - 1, 9)) == expected_trend


def test_spiral_rates_match_range_law():
    alpha, beta, speed, r = math.radians(120), math.radians(70), 0.2, 2.0
    r_dot, theta_dot = spiral_rates(r, speed=speed, alpha=alpha, beta=beta)
    dr_dtheta = r_dot / theta_dot
    h = 1e-6
    numeric = (
        spiral_range(h, r0=r, alpha=alpha, beta=beta)
        - spiral_range(-h, r0=r, alpha=alpha, beta=beta)
    ) / (2 * h)
    assert dr_dtheta == pytest.approx(float(numeric), rel=1e-6)
    with pytest.raises(GeometryError):
        spiral_range(1.0, r0=1.0, alpha=0.0, beta=1.0)
