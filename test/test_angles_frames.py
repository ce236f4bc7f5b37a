"""Angle wrapping and REP-103 ↔ aircraft-frame conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spherical_vpc_ros.core.angles import angle_diff, wrap_scalar, wrap_to_pi
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.frames import (
    enu_quaternion_from_euler_ned,
    enu_to_ned,
    euler_ned_from_enu_quaternion,
    flu_to_frd,
    frd_to_flu,
    ned_to_enu,
    rotation_ned_frd_from_enu_flu,
    yaw_enu_to_ned,
    yaw_ned_to_enu,
)

angles = st.floats(-20.0, 20.0, allow_nan=False)


@given(angles)
def test_wrap_interval_and_equivalence(a):
    w = float(wrap_to_pi(a))
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_wrap_keeps_plus_pi():
    assert float(wrap_to_pi(math.pi)) == pytest.approx(math.pi)
    assert float(wrap_to_pi(-math.pi)) == pytest.approx(math.pi)
    assert wrap_scalar(-math.pi) == pytest.approx(math.pi)
    assert math.isnan(wrap_scalar(math.nan))


@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_scalar_wrap_is_the_array_wrap(a):
    """The float form used on hot paths gives the array form's value, bit for bit."""
    w = wrap_scalar(a)
    assert w == float(wrap_to_pi(a))
    assert -math.pi < w <= math.pi


def test_angle_diff_short_way_across_pi():
    assert float(angle_diff(math.radians(179), math.radians(-179))) == pytest.approx(
        math.radians(-2)
    )
    assert float(angle_diff(math.radians(-170), math.radians(170))) == pytest.approx(
        math.radians(20)
    )


def test_world_and_body_axes():
    east, north, up = np.eye(3)
    assert np.allclose(enu_to_ned(east), [0, 1, 0])  # east is NED y
    assert np.allclose(enu_to_ned(north), [1, 0, 0])
    assert np.allclose(enu_to_ned(up), [0, 0, -1])
    assert np.allclose(flu_to_frd([0, 1, 0]), [0, -1, 0])  # left is −right
    v = np.array([0.3, -1.2, 2.0])
    assert np.allclose(ned_to_enu(enu_to_ned(v)), v)
    assert np.allclose(frd_to_flu(flu_to_frd(v)), v)


def test_yaw_conventions():
    # ENU yaw 0 faces east; in NED that is heading +90° (clockwise from north).
    assert float(yaw_enu_to_ned(0.0)) == pytest.approx(math.pi / 2)
    assert float(yaw_enu_to_ned(math.pi / 2)) == pytest.approx(0.0)
    assert float(yaw_ned_to_enu(yaw_enu_to_ned(1.0))) == pytest.approx(1.0)


@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.1, 3.1))
def test_euler_round_trip_through_rep103_quaternion(roll, pitch, yaw):
    q = enu_quaternion_from_euler_ned(roll, pitch, yaw)
    r2, p2, y2 = euler_ned_from_enu_quaternion(q)
    assert np.allclose([r2, p2], [roll, pitch], atol=1e-9)
    assert abs(float(angle_diff(y2, yaw))) < 1e-9


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_the_written_out_quaternions_are_scipys_frame_changes(roll, pitch, yaw):
    """Oracle: the rotation matrices ENU ← NED · R_zyx(ψ, θ, φ) · FRD ← FLU through scipy,
    sign included (scipy's from_matrix makes the largest component positive)."""
    from spherical_vpc_ros.core.frames import ENU_TO_NED, FLU_TO_FRD

    r_ned_frd = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    expected = Rotation.from_matrix(ENU_TO_NED @ r_ned_frd @ FLU_TO_FRD).as_quat()
    q = enu_quaternion_from_euler_ned(roll, pitch, yaw)
    assert np.allclose(q, expected, atol=1e-12) or np.allclose(q, -expected, atol=1e-12)
    if np.max(np.abs(expected)) - np.sort(np.abs(expected))[-2] > 1e-6:  # no tie in sign
        assert np.allclose(q, expected, atol=1e-12)
    # and back: the ZYX angles of the NED/FRD matrix of any quaternion's rotation
    tilted = Rotation.from_euler("xyz", [roll, 0.7 * pitch, yaw]).as_quat()
    matrix = ENU_TO_NED @ Rotation.from_quat(tilted).as_matrix() @ FLU_TO_FRD
    yaw2, pitch2, roll2 = Rotation.from_matrix(matrix).as_euler("ZYX")
    got = euler_ned_from_enu_quaternion(tilted)
    assert abs(float(angle_diff(got[0], roll2))) < 1e-9
    assert got[1] == pytest.approx(pitch2, abs=1e-9)
    assert abs(float(angle_diff(got[2], yaw2))) < 1e-9


def test_rotation_maps_body_vectors_consistently():
    q = Rotation.from_euler("xyz", [0.2, -0.3, 1.1]).as_quat()
    r_ned_frd = rotation_ned_frd_from_enu_flu(q)
    v_flu = np.array([1.0, 2.0, -0.5])
    v_enu = Rotation.from_quat(q).apply(v_flu)
    assert np.allclose(r_ned_frd @ flu_to_frd(v_flu), enu_to_ned(v_enu))


def test_bad_quaternion_is_refused():
    with pytest.raises(GeometryError):
        euler_ned_from_enu_quaternion([0, 0, 0, 0])
    with pytest.raises(GeometryError):
        euler_ned_from_enu_quaternion([np.nan, 0, 0, 1])
    with pytest.raises(GeometryError):
        euler_ned_from_enu_quaternion([0, 0, 1])
    with pytest.raises(GeometryError):
        euler_ned_from_enu_quaternion([[0, 0], [0, 1]])
