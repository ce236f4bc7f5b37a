"""Bearings-only object motion (core.vpc.object_motion) against motion written out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.sphere import bearing_to_features
from spherical_vpc_ros.core.vpc.object_motion import (
    ObjectMotionEstimator,
    fit_constant_velocity,
    line_of_sight_world,
    pseudo_linear_fit,
)

OBJECT_NOW = np.array([2.0, 1.0, -0.5])  # world NED at t = 3 s
OBJECT_VELOCITY = np.array([-0.3, 0.1, 0.05])


def _turning_path(t: np.ndarray) -> np.ndarray:
    """An aircraft flying on while it weaves across and climbs: the range is observable."""
    return np.column_stack([0.2 * t, 0.3 * np.sin(t), -0.1 * t**2])


def _lines(t: np.ndarray, aircraft: np.ndarray) -> np.ndarray:
    offsets = OBJECT_NOW + np.outer(t - 3.0, OBJECT_VELOCITY) - aircraft
    return offsets / np.linalg.norm(offsets, axis=1)[:, None]


def test_exact_bearings_from_a_manoeuvring_aircraft_give_the_motion_exactly():
    t = np.linspace(0.0, 3.0, 75)
    aircraft = _turning_path(t)
    motion = fit_constant_velocity(t, aircraft, _lines(t, aircraft), 3.0)
    assert motion is not None
    assert motion.position == pytest.approx(OBJECT_NOW, abs=1e-9)
    assert motion.velocity == pytest.approx(OBJECT_VELOCITY, abs=1e-9)
    assert motion.position_error_m < 1e-9


def test_flying_straight_at_constant_velocity_leaves_the_range_unobservable():
    """Every (p, v) that scales the relative motion fits as well — the aircraft's own path
    among them: no estimate from exact bearings, and from noisy ones a range whose error
    says so."""
    t = np.linspace(0.0, 3.0, 75)
    straight = np.column_stack([0.2 * t, np.zeros_like(t), np.zeros_like(t)])
    lines = _lines(t, straight)
    assert fit_constant_velocity(t, straight, lines, 3.0) is None
    noisy = lines + np.random.default_rng(3).normal(0.0, 1e-3, lines.shape)
    noisy /= np.linalg.norm(noisy, axis=1)[:, None]
    motion = fit_constant_velocity(t, straight, noisy, 3.0, bearing_noise=1e-3)
    assert motion is None or motion.range_error_ratio > 0.5


def test_the_fit_is_not_drawn_towards_the_aircraft_as_the_pseudo_linear_one_is():
    """A weakly observable window (a gentle weave) with 0.1° of bearing noise: over many
    draws the pseudo-linear fit puts the object nearer than it is on average, the
    maximum-likelihood fit does not (its mean range within 3 % of the truth), and the
    range error it reports is the scatter it has."""
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 3.0, 75)
    weave = np.column_stack([0.2 * t, 0.02 * np.sin(2.0 * t), np.zeros_like(t)])
    exact = _lines(t, weave)
    truth = float(np.linalg.norm(OBJECT_NOW - weave[-1]))
    linear, likely, told = [], [], []
    for _ in range(100):
        noisy = exact + rng.normal(0.0, math.radians(0.1) / math.sqrt(2), exact.shape)
        noisy /= np.linalg.norm(noisy, axis=1)[:, None]
        start = pseudo_linear_fit(t, weave, noisy, 3.0)
        motion = fit_constant_velocity(t, weave, noisy, 3.0)
        assert start is not None and motion is not None
        linear.append(float(np.linalg.norm(start[:3] - weave[-1])))
        likely.append(float(np.linalg.norm(motion.position - weave[-1])))
        told.append(motion.range_error_ratio)
    assert np.mean(linear) < 0.9 * truth
    assert abs(np.mean(likely) - truth) < 0.03 * truth
    scatter = float(np.std(likely)) / truth
    assert 0.67 < float(np.mean(told)) / scatter < 1.5


def test_the_reported_error_matches_the_error_made():
    """With 0.1° of bearing noise the position's actual error, over many draws, is of the
    size its standard error says (the residuals scale the covariance: no noise model)."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 3.0, 75)
    aircraft = _turning_path(t)
    exact = _lines(t, aircraft)
    made, told = [], []
    for _ in range(300):
        noisy = exact + rng.normal(0.0, math.radians(0.1) / math.sqrt(2), exact.shape)
        motion = fit_constant_velocity(
            t, aircraft, noisy / np.linalg.norm(noisy, axis=1)[:, None], 3.0
        )
        assert motion is not None
        made.append(float(np.sum((motion.position - OBJECT_NOW) ** 2)))
        told.append(motion.position_error_m**2)
    ratio = math.sqrt(np.mean(made) / np.mean(told))
    assert 0.6 < ratio < 1.6, ratio


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_the_line_of_sight_turns_the_level_feature_by_the_heading(yaw):
    offset = np.array([1.0, -2.0, 0.7])
    c, s = math.cos(yaw), math.sin(yaw)
    level = np.array([c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1], offset[2]])
    sigma, gamma = bearing_to_features(level)
    unit = line_of_sight_world(float(sigma), float(gamma), yaw)
    assert unit == pytest.approx(offset / np.linalg.norm(offset), abs=1e-12)


def test_the_estimator_pairs_late_features_with_the_pose_at_their_image_stamp():
    """Features stamped 0.1 s before they arrive: each is paired with the (interpolated)
    pose at its stamp, as the exact fit is; a stamp before every pose is refused."""
    estimator = ObjectMotionEstimator(window_s=3.0)
    poses_t = np.arange(0.0, 3.2001, 0.04)
    path = _turning_path(poses_t)
    yaw = 0.3 * np.sin(poses_t)
    assert not estimator.add_feature(-0.5, 1.5, 0.2)
    image_t = np.arange(0.02, 3.1, 0.04)  # between the poses
    k = 0
    for i, now in enumerate(poses_t):
        estimator.record_pose(float(now), path[i], float(yaw[i]))
        while k < len(image_t) and image_t[k] <= now - 0.1:
            stamp = image_t[k]
            here = _turning_path(np.array([stamp]))[0]
            heading = float(np.interp(stamp, poses_t, yaw))
            offset = OBJECT_NOW + (stamp - 3.0) * OBJECT_VELOCITY - here
            c, s = math.cos(heading), math.sin(heading)
            level = np.array(
                [c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1], offset[2]]
            )
            sigma, gamma = bearing_to_features(level)
            assert estimator.add_feature(float(stamp), float(sigma), float(gamma))
            k += 1
    motion = estimator.estimate(3.0)
    assert motion is not None
    # the pose interpolated linearly between 40 ms samples of a curved path: mm errors
    assert motion.position == pytest.approx(OBJECT_NOW, abs=0.02)
    assert motion.velocity == pytest.approx(OBJECT_VELOCITY, abs=0.02)


def test_a_gap_longer_than_the_window_starts_the_fit_afresh():
    estimator = ObjectMotionEstimator(window_s=1.0)
    t = np.arange(0.0, 1.0001, 0.04)
    path = _turning_path(t)
    for k, now in enumerate(t):
        estimator.record_pose(float(now), path[k], 0.0)
        sigma, gamma = bearing_to_features(_lines(t[k : k + 1], path[k : k + 1])[0])
        assert estimator.add_feature(float(now), float(sigma), float(gamma))
    assert estimator.estimate(1.0) is not None
    later = 2.6  # 1.6 s without a line of sight
    estimator.record_pose(later, _turning_path(np.array([later]))[0], 0.0)
    assert estimator.add_feature(later, 1.5, 0.3)
    assert estimator.estimate(later) is None  # one line of sight left
