"""Monte Carlo miss-distance statistics."""

from __future__ import annotations

import math

import pytest

from spherical_vpc_ros.sim.montecarlo import monte_carlo, wilson_interval, write_monte_carlo
from spherical_vpc_ros.sim.report import default_scenario_dir
from spherical_vpc_ros.sim.scenario import load_scenario


def test_wilson_interval_matches_the_textbook_values():
    low, high = wilson_interval(0, 100)
    assert low == 0.0 and high == pytest.approx(0.037, abs=5e-4)
    low, high = wilson_interval(50, 100)
    assert low == pytest.approx(0.404, abs=1e-3) and high == pytest.approx(0.596, abs=1e-3)


def test_monte_carlo_is_seeded_and_keeps_the_safety_sphere(tmp_path):
    base = load_scenario(default_scenario_dir() / "fig7.yaml")
    a = monte_carlo(base, 6, seed=3)
    b = monte_carlo(base, 6, seed=3)
    assert a["miss_distance_m"] == b["miss_distance_m"]
    assert a["safety_violations"] == 0 and a["solver_failures"] == 0
    assert a["miss_distance_m"]["min"] > base.object.safety_radius_m
    starts = {tuple(r["object_position_ned"]) for r in a["rows"]}
    assert len(starts) == 6  # every run is a different encounter
    assert all(math.dist(s, base.object.position_ned) <= 0.3 * math.sqrt(3) + 1e-9 for s in starts)
    out = write_monte_carlo(a, tmp_path / "mc", base.object.safety_radius_m)
    assert (out / "stats.json").exists() and (out / "miss_distance.png").stat().st_size > 5000
