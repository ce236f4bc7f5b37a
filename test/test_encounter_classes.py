"""Closed loop per encounter class with objects at 2.5–3× the aircraft's speed: the safety
sphere is kept, the aircraft resumes its flight, the altitude stays inside the envelope.

Encounters come from the project's encounter model with the speed band narrowed (static
objects stay static); seeds are fixed, so each test is one deterministic flight.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.encounters import EncounterModel, draw_encounter

MODEL = EncounterModel.from_yaml(Path(__file__).resolve().parents[1] / "config/encounters.yaml")
FAST = dataclasses.replace(
    MODEL,
    classes={
        name: dataclasses.replace(spec, speed_ratio=(2.5, 3.0) if name != "static" else (0, 0))
        for name, spec in MODEL.classes.items()
    },
)
SEEDS = (11, 12, 13)


@pytest.mark.parametrize("class_name", sorted(FAST.classes))
def test_fast_objects_of_every_class_are_avoided_and_the_flight_resumes(class_name):
    for seed in SEEDS:
        scenario, params = draw_encounter(FAST, class_name, seed)
        assert params["cpa_no_avoid_m"] < scenario.object.safety_radius_m  # would collide
        result = run_scenario(scenario)
        m, series = result.metrics, result.series
        label = f"{class_name} seed {seed} ({params['speed_ratio']:.2f}×)"
        assert not m["violated_safety"], f"{label}: min range {m['min_range_m']:.2f} m"
        assert m["stop_time_s"] is not None, f"{label}: never left AVOID"
        a = scenario.vpc.avoidance
        altitude = -series["down"]
        assert a.min_altitude_m - 0.1 <= altitude.min() and altitude.max() <= a.max_altitude_m


# Detected a few seconds out (time to collision 4–8 s instead of 10–20 s: the object first
# seen 1–4 m away), a fast crosser and an oblique object: the spiral's turn alone is too
# slow; the side escape (climb at once, back off while forward of the beam) keeps them.
CLOSE = dataclasses.replace(MODEL, time_to_collision_s=(4.0, 8.0))


def _with_avoidance(scenario, **overrides):
    """``scenario`` with some avoidance settings replaced (validated again)."""
    return dataclasses.replace(scenario, vpc=scenario.vpc.with_overrides(avoidance=overrides))


@pytest.mark.parametrize(("class_name", "seed"), [("crossing_left", 313), ("oblique", 133)])
def test_objects_first_seen_a_few_seconds_out_are_kept_by_the_side_escape(class_name, seed):
    scenario, params = draw_encounter(CLOSE, class_name, seed)
    assert params["speed_ratio"] > 1.5 and params["time_to_sphere_s"] < 4.0
    kept = run_scenario(scenario).metrics
    assert not kept["violated_safety"], f"min range {kept['min_range_m']:.2f} m"
    assert kept["min_range_m"] > 0.8
    # the spiral alone (no side escape, and no evasion, which keeps them too: 0.88, 0.92 m)
    off = _with_avoidance(scenario, side_escape_bearing=math.pi, evasion=False)
    assert run_scenario(off).metrics["min_range_m"] < 0.3


@pytest.mark.parametrize("seed", [286, 430])
def test_an_overtaker_first_seen_at_the_sphere_is_kept_by_a_climb_from_its_first_detection(
    seed,
):
    """An object overtaking at 1.3–1.6× first seen 0.2–0.6 s before it enters the sphere,
    closing at under 0.15 m/s: the side escape's climb, started at the first detection
    rather than a 0.4 s window later, keeps it (started at the engagement it came within
    0.48 m: the seeded mutation ``side_escape_climb_at_engagement_only``)."""
    scenario, params = draw_encounter(CLOSE, "overtaking", seed)
    assert 1.3 < params["speed_ratio"] < 1.6 and params["time_to_sphere_s"] < 0.6
    result = run_scenario(scenario)
    assert not result.metrics["violated_safety"], f"min {result.metrics['min_range_m']:.3f} m"
    assert any(name == "side_escape_started" for _, name in result.events)


# One forward camera (90°): a slower crosser seen at the side from the start is turned away
# from and lost at the view's edge; it is still crossing the old course when the aircraft
# returns to it, out of view. The return look (the old heading + 60° towards the object's
# side for 2 s) finds it again and engages. (HOLD now flies on past it at twice the cruise
# speed, lost_edge_speed_ratio, which alone keeps these two at 1.37 m; the look is tested
# where it was needed, flying on at the cruise speed.)
FORWARD = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))


@pytest.mark.parametrize("seed", [4722, 6322])
def test_a_slower_crosser_lost_at_the_view_edge_is_looked_for_before_the_return(seed):
    scenario, params = draw_encounter(FORWARD, "crossing_right", seed)
    assert params["speed_ratio"] < 1.0 and params["first_in_view_s"] == 0.0
    result = run_scenario(scenario)
    names = [name for _, name in result.events]
    assert "lost_at_view_edge" in names and "return_look" in names
    assert not result.metrics["violated_safety"], f"min {result.metrics['min_range_m']:.3f} m"
    assert result.metrics["min_range_m"] > 1.0
    at_cruise_speed = _with_avoidance(scenario, lost_edge_speed_ratio=1.0)
    kept = run_scenario(at_cruise_speed).metrics
    assert not kept["violated_safety"] and kept["min_range_m"] > 1.0
    off = _with_avoidance(at_cruise_speed, return_look_angle=0.0)
    assert run_scenario(off).metrics["violated_safety"]  # met blind on the old course
