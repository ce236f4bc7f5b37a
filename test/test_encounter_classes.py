"""Closed loop per encounter class with objects at 2.5–3× the aircraft's speed: the safety
sphere is kept, the aircraft resumes its flight, the altitude stays inside the envelope.

Encounters come from the project's encounter model with the speed band narrowed (static
objects stay static); seeds are fixed, so each test is one deterministic flight.
"""

from __future__ import annotations

import dataclasses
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
