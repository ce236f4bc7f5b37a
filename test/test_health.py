"""Sliding-window health: levels follow what happens now and clear when the cause goes away."""

from __future__ import annotations

from spherical_vpc_ros.core.health import HealthMonitor, Level


def _feed(monitor: HealthMonitor, name: str, start: float, stop: float, hz: float) -> float:
    t = start
    while t < stop:
        monitor.received(name, t)
        t += 1.0 / hz
    return t


def test_an_input_at_rate_is_ok_stale_is_warn_and_ok_again_when_it_returns():
    health = HealthMonitor()
    health.add_input("state", 50.0)
    assert health.assess(0.0)[0] == Level.WARN  # nothing received yet
    t = _feed(health, "state", 0.0, 3.0, 50.0)
    assert health.assess(t) == (Level.OK, "")
    level, cause = health.assess(t + 1.0)  # one second of silence: stale
    assert level == Level.WARN and "state: stale" in cause
    t = _feed(health, "state", t + 1.0, t + 4.0, 50.0)
    assert health.assess(t) == (Level.OK, "")


def test_a_slow_input_is_warn_once_a_whole_window_has_passed():
    health = HealthMonitor()
    health.add_input("image", 30.0, window_s=2.0)
    t = _feed(health, "image", 0.0, 1.0, 10.0)  # a third of the expected rate
    assert health.assess(t)[0] == Level.OK  # window not full yet: not judged
    t = _feed(health, "image", t, 4.0, 10.0)
    level, cause = health.assess(t)
    assert level == Level.WARN and "< 30.0 Hz" in cause
    t = _feed(health, "image", t, 7.0, 30.0)
    assert health.assess(t)[0] == Level.OK


def test_recent_faults_warn_and_expire_after_their_window():
    health = HealthMonitor()
    health.add_event("solver failures", window_s=5.0)
    health.counted("solver failures", 0, 0.0)
    assert health.assess(0.5)[0] == Level.OK
    health.counted("solver failures", 2, 1.0)  # cumulative counter: two new
    level, cause = health.assess(1.5)
    assert level == Level.WARN and cause.startswith("2 solver failures")
    health.counted("solver failures", 2, 3.0)  # none new
    assert health.assess(5.9)[0] == Level.WARN
    assert health.assess(6.1)[0] == Level.OK  # the window has moved past them


def test_an_input_with_no_expected_rate_is_reported_but_never_judged():
    health = HealthMonitor()
    health.add_input("feature", 0.0)
    assert health.assess(100.0) == (Level.OK, "")
    health.received("feature", 100.0)
    values = health.values(100.5)
    assert values["feature_rate_hz"] == "0.5" and values["feature_age_s"] == "0.500"


def test_the_worst_level_wins_and_every_cause_is_listed():
    health = HealthMonitor()
    health.add_input("state", 20.0)
    health.add_event("rejected inputs")
    _feed(health, "state", 0.0, 3.0, 20.0)
    health.fault("rejected inputs", 2.9)
    level, cause = health.assess(5.0)
    assert level == Level.WARN
    assert "state: stale" in cause and "1 rejected inputs" in cause
