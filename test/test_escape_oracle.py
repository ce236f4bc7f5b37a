"""The escape oracle (sim.escape_oracle) against motion written out by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from spherical_vpc_ros.core.lqri import tilt_compensated_thrust
from spherical_vpc_ros.nodes.graph import config_dir
from spherical_vpc_ros.sim.closed_loop import run_scenario, true_state_at
from spherical_vpc_ros.sim.encounters import EncounterModel, draw_encounter
from spherical_vpc_ros.sim.escape_oracle import (
    MAX_HORIZON_S,
    best_constant_escape,
    escape_from_first_detection,
    escape_horizon,
)
from spherical_vpc_ros.sim.plant import PlantParameters, PlantState
from spherical_vpc_ros.sim.scenario import ObjectSpec, Scenario, WindSpec

MODEL = EncounterModel.from_yaml(config_dir() / "encounters.yaml")
#: An attitude that follows its command at once: the motion has a closed form.
INSTANT = PlantParameters(attitude_time_constant_s=1e-4)


def _head_on(distance: float, speed: float) -> Scenario:
    """An object ``distance`` ahead of an aircraft hovering at the origin, closing head-on
    at ``speed``; no wind, no drag."""
    return Scenario(
        object=ObjectSpec(position_ned=(distance, 0.0, 0.0), velocity_ned=(-speed, 0.0, 0.0)),
        wind=WindSpec(drag_per_s=0.0),
    )


def _least_range(distance: float, speed: float, across: float) -> float:
    """min over t of |(D − u t, ½ a t²)|: an object closing head-on while the aircraft
    accelerates at ``across`` m/s² straight sideways from rest (a fine grid in t)."""
    t = np.linspace(0.0, distance / speed + 1.0, 200_001)
    return float(np.min(np.hypot(distance - speed * t, 0.5 * across * t**2)))


@pytest.mark.parametrize(("distance", "speed"), [(1.0, 0.6), (2.0, 0.4), (0.8, 1.2)])
def test_the_best_escape_does_at_least_the_sideways_one_written_out(distance, speed):
    """Rolled to the plant's tilt limit with the thrust holding the height, the aircraft
    accelerates sideways at g·tan θ: the best escape reaches at least that miss, and no
    more than the range left when the object reaches the start point plus ½ a t² at the
    largest acceleration any thrust flown gives, T/m + g with T the upper bound
    tilt-compensated at the limit — and less than the range at the
    start, which closes at u before any acceleration has built up."""
    scenario = _head_on(distance, speed)
    best = best_constant_escape(scenario, PlantState(), 0.0, plant=INSTANT)
    g = INSTANT.gravity_mps2
    sideways = _least_range(distance, speed, g * math.tan(INSTANT.max_tilt_rad))
    assert best.min_range_m >= sideways - 2e-3
    assert best.min_range_m < distance - 1e-3  # it closes before any escape tells
    tilt = INSTANT.max_tilt_rad  # the largest thrust flown: the upper bound compensated
    largest = (
        tilt_compensated_thrust(scenario.vpc.thrust_bounds_n[1], tilt, tilt) / INSTANT.mass_kg + g
    )
    arrival = distance / speed
    assert best.min_range_m <= 0.5 * largest * arrival**2 + 1e-9
    assert best.tilt_deg == pytest.approx(math.degrees(INSTANT.max_tilt_rad))


def test_the_escape_tilts_with_the_vertical_thrust_the_chain_keeps():
    """An object rising at the hovering aircraft from straight below. The avoider's chain
    keeps the thrust's vertical part at u_T while tilted (the lateral controller's tilt
    compensation), so rolled to θ at the upper bound it accelerates sideways at
    (T_max/m)·tan θ and up at T_max/m − g at once — more than any total thrust inside the
    bounds gives either way. The best escape reaches at least that motion's miss, written
    out, with a total thrust above the upper bound."""
    below = ObjectSpec(position_ned=(0.0, 0.0, 1.0), velocity_ned=(0.0, 0.0, -0.6))
    scenario = dataclasses.replace(_head_on(1.0, 0.0), object=below)
    best = best_constant_escape(scenario, PlantState(), 0.0, plant=INSTANT)
    g, high = INSTANT.gravity_mps2, scenario.vpc.thrust_bounds_n[1]
    sideways = high / INSTANT.mass_kg * math.tan(INSTANT.max_tilt_rad)
    up = high / INSTANT.mass_kg - g
    t = np.linspace(0.0, 1.0 / 0.6 + 1.0, 200_001)
    written_out = float(np.min(np.hypot(0.5 * sideways * t**2, 1.0 - 0.6 * t + 0.5 * up * t**2)))
    assert best.min_range_m >= written_out - 2e-3
    assert best.thrust_n > high


def test_an_object_flying_away_is_never_closer_than_at_the_start():
    """Nothing closes: the best escape's least range is the range at the start."""
    receding = ObjectSpec(position_ned=(1.5, 0.0, 0.0), velocity_ned=(0.3, 0.0, 0.0))
    scenario = dataclasses.replace(_head_on(1.5, 0.0), object=receding)
    best = best_constant_escape(scenario, PlantState(), 0.0, plant=INSTANT)
    assert best.min_range_m == pytest.approx(1.5)


def test_the_escape_starts_from_the_state_and_time_given():
    """The same encounter met 1 s later, from where the aircraft then is: the object has
    come 0.4 m closer, so the best escape is worse — and equal to the first from a start
    0.4 m further back (the same relative motion: the problem is invariant under
    translation)."""
    scenario = _head_on(2.0, 0.4)
    now = best_constant_escape(scenario, PlantState(), 0.0, plant=INSTANT)
    later = best_constant_escape(scenario, PlantState(), 1.0, plant=INSTANT)
    assert later.min_range_m < now.min_range_m - 0.05
    shifted = PlantState(position=np.array([-0.4, 0.0, 0.0]))
    same = best_constant_escape(scenario, shifted, 1.0, plant=INSTANT)
    assert same.min_range_m == pytest.approx(now.min_range_m, abs=1e-9)


def test_the_horizon_runs_one_second_past_the_closest_approach():
    r, v = np.array([2.0, 0.0, 0.0]), np.array([-0.5, 0.0, 0.0])
    assert escape_horizon(r, v) == pytest.approx(5.0)
    assert escape_horizon(r, -v) == pytest.approx(1.0)  # receding: 1 s
    assert escape_horizon(r, np.zeros(3)) == pytest.approx(1.0)
    assert escape_horizon(100 * r, v) == MAX_HORIZON_S


def test_from_a_run_it_starts_at_the_first_detection_or_gives_none():
    """From a run: the start is the true state at the first detection's control step; a
    run whose object a forward camera never sees (an overtaker from behind) has none."""
    seen = Scenario(duration_s=2.0, stop_after_resume_s=None)
    result = run_scenario(seen)
    row = int(np.flatnonzero(np.isfinite(result.series["sigma_meas"]))[0])
    expected = best_constant_escape(
        seen, true_state_at(result.series, row), float(result.series["t"][row])
    )
    assert escape_from_first_detection(result) == expected
    forward = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))
    behind, params = draw_encounter(forward, "overtaking", 1)
    assert params["outside_coverage"]
    unseen = run_scenario(dataclasses.replace(behind, duration_s=4.0))
    assert escape_from_first_detection(unseen) is None


def test_true_state_at_turns_the_level_velocities_back_by_the_yaw():
    series = {
        "north": [1.0], "east": [2.0], "down": [-1.0], "yaw": [math.pi / 2],
        "v_forward_true": [0.3], "v_lateral_true": [0.1], "v_down_true": [-0.2],
        "yaw_rate_true": [0.05], "roll": [0.01], "pitch": [-0.02],
    }  # fmt: skip
    state = true_state_at({k: np.array(v) for k, v in series.items()}, 0)
    # heading east: forward is +east, the right side is −north
    assert state.velocity == pytest.approx([-0.1, 0.3, -0.2])
    assert state.position == pytest.approx([1.0, 2.0, -1.0])
    assert (state.yaw_rate, state.roll, state.pitch) == (0.05, 0.01, -0.02)
