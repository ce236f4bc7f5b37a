"""Closed loop: objects first seen only a few seconds out (time to collision 4–8 s, the
whole sphere seen) that the spiral alone let through are evaded on their estimated
motion (issue: avoidance envelope; core.vpc.evasion)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spherical_vpc_ros.core.vpc.avoider import VpcAvoider
from spherical_vpc_ros.nodes.graph import config_dir
from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.encounters import EncounterModel, draw_encounter
from spherical_vpc_ros.sim.scenario import Scenario

#: The campaign's encounter model (config/encounters.yaml).
CAMPAIGN = EncounterModel.from_yaml(config_dir() / "encounters.yaml")
#: The campaign model with the collision 4–8 s ahead (objects 0.4–6 m away, median 2 m).
LATE = dataclasses.replace(CAMPAIGN, time_to_collision_s=(4.0, 8.0))
#: Violations of the 4–8 s campaign (`--seed 0`) before the evasion, with their miss then.
BROKEN_BEFORE = [
    ("climbing", 152),  # 1.8×, from below and behind on a near-constant bearing: 0.21 m
    ("descending", 43),  # 2.2×: 0.31 m
    ("crossing_right", 298),  # 0.3×: 0.45 m
    ("oblique", 221),  # 1.8×: 0.37 m
    ("static", 359),  # 1.5 s from the sphere when first seen: 0.48 m
    ("crossing_left", 137),  # 2.7×: 0.495 m
    ("head_on", 644),  # 2.9×: 0.45 m
]


def _without_evasion(scenario: Scenario) -> Scenario:
    avoidance = dataclasses.replace(scenario.vpc.avoidance, evasion=False)
    return dataclasses.replace(
        scenario, vpc=dataclasses.replace(scenario.vpc, avoidance=avoidance)
    )


@pytest.mark.parametrize(("class_name", "seed"), BROKEN_BEFORE)
def test_an_object_first_seen_a_few_seconds_out_is_evaded_and_the_course_resumed(class_name, seed):
    scenario, params = draw_encounter(LATE, class_name, seed)
    assert params["cpa_no_avoid_m"] < 0.5 and not params["unavoidable"]
    result = run_scenario(scenario)
    m = result.metrics
    assert not m["violated_safety"], (class_name, seed, m["min_range_m"])
    assert m["stop_reason"] is not None  # it resumed
    assert any(name == "evasion" for _, name in result.events)
    floor = scenario.vpc.avoidance.min_altitude_m
    assert float(-result.series["down"].max()) > floor - 0.05


def test_without_the_evasion_most_of_them_break_the_sphere():
    """The guard is what keeps them: with it off, at least five of the seven fail again."""
    broken = 0
    for class_name, seed in BROKEN_BEFORE:
        scenario, _ = draw_encounter(LATE, class_name, seed)
        broken += run_scenario(_without_evasion(scenario)).metrics["violated_safety"]
    assert broken >= 5


#: The fisheye-rig campaign model (two 200° fisheyes, ahead and astern).
FISHEYE = dataclasses.replace(CAMPAIGN, sensor_modes=("fisheye_rig",))


def test_an_object_still_close_when_the_engagement_times_out_is_evaded_while_resuming():
    """Fisheye campaign encounter 1089 (crossing left at 1.16×): the aircraft flew beside
    the object until the 30 s bound, then RESUME's descent to the old altitude flew into it
    (0.28 m) while the guard watched only AVOID and HOLD. It now guards RESUME too."""
    scenario, params = draw_encounter(FISHEYE, "crossing_left", 1089)
    assert params["cpa_no_avoid_m"] < 0.5
    result = run_scenario(scenario)
    m = result.metrics
    assert m["stop_reason"] == "stopped_timeout"
    stopped = next(t for t, name in result.events if name == "stopped_timeout")
    assert any(name == "evasion" and t > stopped for t, name in result.events)
    assert not m["violated_safety"], m["min_range_m"]


def test_the_deferred_check_gives_the_same_flight_whether_or_not_the_caller_runs_it(
    monkeypatch,
):
    """The node runs the guard's check after publishing (VpcAvoider.finish_step); the
    simulator and the replays leave it to the next step. Both fly the same encounter
    identically, evasion included."""
    scenario, _ = draw_encounter(LATE, *BROKEN_BEFORE[0])
    left_to_the_next_step = run_scenario(scenario)
    step = VpcAvoider.step

    def step_then_finish(self, state, feature):
        output = step(self, state, feature)
        self.finish_step()
        return output

    monkeypatch.setattr(VpcAvoider, "step", step_then_finish)
    finished_at_once = run_scenario(scenario)
    assert any(name == "evasion" for _, name in finished_at_once.events)
    assert finished_at_once.events == left_to_the_next_step.events
    for key in ("north", "east", "down", "yaw"):  # to the last bits' reproducibility
        np.testing.assert_allclose(
            finished_at_once.series[key], left_to_the_next_step.series[key], rtol=0, atol=1e-9
        )
