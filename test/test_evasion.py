"""The evasion planner and guard (core.vpc.evasion) against motion written out by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from spherical_vpc_ros.core.sphere import bearing_to_features
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.evasion import (
    EvasionGuard,
    best_evasion,
    candidate_velocities,
    predicted_ranges,
    world_velocity,
)
from spherical_vpc_ros.core.vpc.settings import AvoidanceSettings


def test_without_a_lag_the_least_range_is_the_straight_line_closest_approach():
    """Both flying straight: |r + (v_o − w)·t| is least at t* = −r·Δv/|Δv|² (on the grid
    here), where it is |r + Δv t*|."""
    relative = np.array([2.0, 0.5, 0.0])
    object_velocity = np.array([-0.3, 0.0, 0.0])
    command = np.array([0.1, 0.0, 0.0])
    miss, when = predicted_ranges(relative, object_velocity, command, command[None], 0.0, 10.0)
    dv = object_velocity - command
    t_star = -float(relative @ dv) / float(dv @ dv)
    assert when[0] == pytest.approx(t_star)
    assert miss[0] == pytest.approx(float(np.linalg.norm(relative + dv * t_star)))


def test_the_aircraft_reaches_its_command_as_a_first_order_lag_integrated_by_hand():
    """The displacement w·t + (v₀ − w)·T·(1 − e^{−t/T}) against v̇ = (w − v)/T integrated
    in 1 ms steps: the least range to a static point agrees to a millimetre."""
    relative, start, command, lag = np.array([1.5, 0.4, -0.2]), np.array([0.2, 0.0, 0.0]), (
        np.array([0.0, -0.3, 0.1])
    ), 0.4  # fmt: skip
    miss, _ = predicted_ranges(relative, np.zeros(3), start, command[None], lag, 6.0)
    position, velocity, least, dt = np.zeros(3), start.copy(), math.inf, 1e-3
    for _ in range(6000):
        velocity += (command - velocity) / lag * dt
        position += velocity * dt
        least = min(least, float(np.linalg.norm(relative - position)))
    assert miss[0] == pytest.approx(least, abs=2e-3)


def test_the_candidates_are_a_fan_with_a_hover_on_each_allowed_level():
    level = candidate_velocities(0.2, 0.4, climb=False, descend=False)
    assert level.shape == (17, 3)
    assert np.all(level[:, 2] == 0.0)
    assert np.linalg.norm(level[1:, :2], axis=1) == pytest.approx(np.full(16, 0.2))
    both = candidate_velocities(0.2, 0.4, climb=True, descend=True)
    assert sorted(set(both[:, 2])) == [-0.4, 0.0, 0.4]  # NED: −0.4 climbs


def test_the_best_evasion_from_an_object_dead_ahead_turns_off_the_line_of_sight():
    """Flying at 0.2 m/s at a static object 1 m ahead: flying on meets it; the best
    evasion does not close on it and misses by more than flying on."""
    relative, own = np.array([1.0, 0.0, 0.0]), np.array([0.2, 0.0, 0.0])
    flying_on, _ = predicted_ranges(relative, np.zeros(3), own, own[None], 0.4, 6.0)
    candidates = candidate_velocities(0.2, 0.4, climb=True, descend=True)
    best = best_evasion(relative, np.zeros(3), own, candidates, 0.4, 6.0)
    assert flying_on[0] < 0.05
    assert best.miss_m > flying_on[0] + 0.5
    assert float(best.velocity @ relative) <= 0.0  # never towards it


def test_world_velocity_turns_the_level_components_by_the_heading():
    state = AircraftState(0.0, yaw=math.pi / 2, v_forward=0.3, v_lateral=0.1, v_down=-0.2)
    assert world_velocity(state) == pytest.approx([-0.1, 0.3, -0.2])


def _weaving_past(t: float, object_at: np.ndarray) -> tuple[AircraftState, FeatureMeasurement]:
    """At ``t``: an aircraft weaving on at 0.2 m/s north (the weave makes the range
    observable) and its exact bearing to an object at ``object_at`` (world NED)."""
    position = np.array([0.2 * t, 0.05 * math.sin(1.2 * t), -1.0])
    velocity = np.array([0.2, 0.06 * math.cos(1.2 * t), 0.0])
    yaw = math.atan2(velocity[1], velocity[0])
    forward = velocity[0] * math.cos(yaw) + velocity[1] * math.sin(yaw)
    offset = object_at - position
    c, s = math.cos(yaw), math.sin(yaw)
    level = np.array([c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1], offset[2]])
    sigma, gamma = bearing_to_features(level)
    return AircraftState(t, position, yaw, v_forward=forward), FeatureMeasurement(
        t, float(sigma), float(gamma)
    )


def _run_guard(miss_m: float, engaged: bool) -> tuple[list[tuple[float, str]], EvasionGuard]:
    """The weaving aircraft (:func:`_weaving_past`), an object crossing from the right to
    pass ``miss_m`` from where the aircraft would be at 8 s; exact bearings at 25 Hz. The
    guard's events (time, name)."""
    guard = EvasionGuard(AvoidanceSettings(), 0.2, 0.4)
    crossing = np.array([1.6, miss_m, -1.0])
    object_velocity = np.array([0.0, -0.3, 0.0])
    events: list[tuple[float, str]] = []
    for k in range(250):
        t = 0.04 * k
        state, feature = _weaving_past(t, crossing + object_velocity * (t - 8.0))
        guard.observe(state, feature)
        step: list[str] = []
        guard.update(state, step)
        guard.check(state, engaged, (0.3, 4.0))  # once the step's command is out
        events += [(t, name) for name in step]
    return events, guard


def test_the_guard_evades_a_predicted_pass_inside_its_radius_and_then_lets_go():
    events, guard = _run_guard(miss_m=0.1, engaged=True)
    names = [name for _, name in events]
    assert names[:2] == ["evasion", "evasion_ended"]
    assert guard.count >= 1
    started = events[0][0]
    assert started < 6.0  # seconds before the pass, once the weave has shown the range


def test_the_guard_leaves_a_clear_pass_and_an_unengaged_avoider_alone():
    clear, _ = _run_guard(miss_m=1.5, engaged=True)
    assert clear == []
    idle, guard = _run_guard(miss_m=0.1, engaged=False)
    assert idle == [] and guard.count == 0


def test_a_pass_found_by_a_check_is_evaded_from_the_next_update_on():
    """check() (after a step's command) plans; the next update() begins it — not the
    update of the step the check followed."""
    guard = EvasionGuard(AvoidanceSettings(), 0.2, 0.4)
    object_at = np.array([1.0, 0.0, -1.0])  # static, 1 m ahead, on the aircraft's path
    for k in range(80):
        t = 0.04 * k
        state, feature = _weaving_past(t, object_at)
        guard.observe(state, feature)
        events: list[str] = []
        before = guard.update(state, events)
        guard.check(state, True, (0.3, 4.0))
        if guard.found is not None:  # the check found one: not flown yet
            assert before is None and events == []
            later: list[str] = []
            assert guard.update(dataclasses.replace(state, time_s=t + 0.04), later) is not None
            assert later == ["evasion"] and guard.count == 1
            return
    pytest.fail("no evasion found for an object on the aircraft's path")
