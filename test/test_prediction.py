"""World-frame pictures of the VPC prediction: dead-reckoned path and bearings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.vpc.prediction import level_bearing_to_world, predicted_positions

TS = 0.04


def _states(yaw: np.ndarray, v_down: np.ndarray) -> np.ndarray:
    x = np.zeros((len(yaw), 5))
    x[:, 0], x[:, 1], x[:, 3] = yaw, v_down, math.pi / 2
    return x


def test_straight_flight_is_a_line_along_the_heading():
    heading = math.radians(30.0)
    states = _states(np.full(11, heading), np.full(11, -0.1))  # climbing at 0.1 m/s
    p = predicted_positions([1.0, 2.0, -3.0], states, 0.2, TS)
    assert p.shape == (11, 3)
    assert p[0] == pytest.approx([1.0, 2.0, -3.0])
    step = 0.2 * TS * np.array([math.cos(heading), math.sin(heading), -0.5])
    np.testing.assert_allclose(np.diff(p, axis=0), np.tile(step, (10, 1)), atol=1e-12)


def test_constant_turn_follows_the_circle():
    rate, speed = 0.8, 0.2  # rad/s, m/s → radius 0.25 m
    yaw = rate * TS * np.arange(11)
    p = predicted_positions(np.zeros(3), _states(yaw, np.zeros(11)), speed, TS)
    radius = speed / rate
    # Exact arc from the origin heading north, turning right (NED, positive yaw).
    exact = np.stack([radius * np.sin(yaw), radius * (1 - np.cos(yaw)), 0 * yaw], axis=1)
    error = np.max(np.linalg.norm(p - exact, axis=1))
    assert error < 1e-4  # trapezoidal; forward Euler would be ≈ 1.3e-3 off here


def test_headings_across_pi_are_unwrapped():
    yaw = math.pi - 0.01 + 0.005 * np.arange(5)
    wrapped = np.angle(np.exp(1j * yaw))  # crosses +π → −π
    a = predicted_positions(np.zeros(3), _states(wrapped, np.zeros(5)), 0.2, TS)
    b = predicted_positions(np.zeros(3), _states(yaw, np.zeros(5)), 0.2, TS)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_lateral_speed_moves_to_the_right_wing():
    p = predicted_positions(np.zeros(3), _states(np.zeros(3), np.zeros(3)), 0.0, TS, 0.1)
    assert p[-1] == pytest.approx([0.0, 2 * TS * 0.1, 0.0])


@pytest.mark.parametrize(
    ("sigma", "gamma", "yaw", "expected"),
    [
        (math.pi / 2, 0.0, 0.0, [1.0, 0.0, 0.0]),  # ahead, heading north → north
        (math.pi / 2, 0.0, math.pi / 2, [0.0, 1.0, 0.0]),  # ahead, heading east → east
        (math.pi / 2, math.pi / 2, 0.0, [0.0, 1.0, 0.0]),  # right wing, heading north → east
        (math.pi / 2, -math.pi / 2, math.pi / 2, [1.0, 0.0, 0.0]),  # left wing, east → north
        (0.0, 0.3, 1.0, [0.0, 0.0, 1.0]),  # σ = 0 is straight down whatever the heading
    ],
)
def test_bearing_in_world(sigma, gamma, yaw, expected):
    np.testing.assert_allclose(level_bearing_to_world(sigma, gamma, yaw), expected, atol=1e-12)


@pytest.mark.parametrize("states", [np.zeros((0, 5)), np.zeros((3, 4)), np.full((3, 5), np.nan)])
def test_bad_predictions_are_refused(states):
    with pytest.raises(GeometryError):
        predicted_positions(np.zeros(3), states, 0.2, TS)
