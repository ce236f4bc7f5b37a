"""The constant-bearing watch: horizontal LOS turn rate from features, against the formula."""

from __future__ import annotations

import math

import pytest

from spherical_vpc_ros.core.vpc.bearing_monitor import BearingMonitor


def _feed(monitor: BearingMonitor, azimuth_rate: float, sigma: float, t_end: float) -> None:
    t = 0.0
    while t <= t_end + 1e-9:
        azimuth = math.remainder(3.0 + azimuth_rate * t, math.tau)  # crosses ±π
        monitor.add(t, azimuth, sigma)
        t += 0.04


@pytest.mark.parametrize(("azimuth_rate", "sigma"), [(0.05, math.pi / 2), (-0.2, 1.0)])
def test_rate_is_the_turn_rate_of_the_direction_on_the_sphere(azimuth_rate, sigma):
    monitor = BearingMonitor(window_s=2.0, settle_s=0.0, rate_threshold=0.03)
    monitor.restart(0.0)
    _feed(monitor, azimuth_rate, sigma, 3.0)
    # A direction at colatitude σ turning by α̇ in azimuth moves at sin σ · |α̇| rad/s.
    assert monitor.line_of_sight_rate() == pytest.approx(math.sin(sigma) * abs(azimuth_rate))
    assert not monitor.collision_course()


def test_constant_bearing_is_a_collision_course_only_after_settling_and_a_full_window():
    monitor = BearingMonitor(window_s=2.0, settle_s=1.0, rate_threshold=0.03)
    monitor.restart(0.0)
    _feed(monitor, 0.0, 1.2, 2.5)  # only 1.5 s collected after the 1 s settle
    assert monitor.line_of_sight_rate() is None and not monitor.collision_course()
    _feed(monitor, 0.0, 1.2, 3.2)
    assert monitor.collision_course()
    assert monitor.line_of_sight_rate() == pytest.approx(0.0, abs=1e-9)


def test_colatitude_drift_alone_is_not_turning():
    """σ follows the aircraft's own climb towards σ*; only the horizontal turn counts."""
    monitor = BearingMonitor(window_s=1.0, settle_s=0.0, rate_threshold=0.03)
    monitor.restart(0.0)
    for k in range(40):
        monitor.add(0.04 * k, 0.5, 1.0 + 0.05 * 0.04 * k)
    assert monitor.line_of_sight_rate() == pytest.approx(0.0, abs=1e-9)
    assert monitor.collision_course()
