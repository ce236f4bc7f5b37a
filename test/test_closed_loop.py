"""Closed-loop simulation of the paper's scenarios (virtual point, static and moving objects)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spherical_vpc_ros.core.vpc.solver import VpcSolver
from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.plant import PlantCommand, PlantParameters, PlantState, QuadrotorPlant
from spherical_vpc_ros.sim.report import default_scenario_dir, results_table
from spherical_vpc_ros.sim.scenario import load_scenario, with_seed

SCENARIOS = default_scenario_dir()
STATIC = [*sorted(p.stem for p in SCENARIOS.glob("fig2_*.yaml")), "fig5", "fig6", "fig7"]
DYNAMIC = sorted(p.stem for p in SCENARIOS.glob("fig8_*.yaml"))
_solvers: dict = {}


def _run(name: str, seed: int | None = None):
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    if seed is not None:
        scenario = with_seed(scenario, seed)
    key = scenario.vpc
    if key not in _solvers:
        _solvers[key] = VpcSolver(key)
    return run_scenario(scenario, solver=_solvers[key])


def test_the_paper_set_is_complete():
    assert len(STATIC) == 9
    assert len(DYNAMIC) == 10
    assert (SCENARIOS / "fig4_camera.yaml").exists() and (SCENARIOS / "fig4_virtual.yaml").exists()


@pytest.mark.parametrize("name", STATIC)
def test_static_object_keeps_the_safety_sphere_and_stops(name):
    result = _run(name)
    m = result.metrics
    assert not m["violated_safety"], m
    assert m["stop_time_s"] is not None, f"{name}: J_OPT never fell below ε"
    series = result.series
    stop = int(np.searchsorted(series["t"], m["stop_time_s"]))
    avoiding = series["mode"] == 1
    d = series["yaw"] - series["yaw_ref"]
    yaw_error = np.abs(np.arctan2(np.sin(d), np.cos(d)))
    # The stop comes when the spiral has turned the aircraft back towards ψ* (§IV-A): the
    # heading error is well below its largest excursion during the avoidance.
    assert yaw_error[stop - 1] < 0.5 * yaw_error[avoiding].max(), name
    assert m["final_feature_error_deg"] < 2.5
    assert m["solver_failures"] == 0


def _first_crossing(t: np.ndarray, cost: np.ndarray, epsilon: float, engaged: float) -> float:
    """The stop rule written out: the first J_OPT ≤ ε after J has been above ε, at least
    ``min_avoid_time_s`` (2 s) after engaging."""
    armed = False
    for time_s, j in zip(t, cost, strict=True):
        if not np.isfinite(j):
            continue
        armed = armed or j > epsilon
        if armed and time_s - engaged >= 2.0 and j <= epsilon:
            return float(time_s)
    raise AssertionError(f"J_OPT never fell below {epsilon}")


def test_stop_fires_at_the_first_crossing_of_epsilon():
    """Figs. 5 and 6 differ only in ε (0.6 vs 0.8). A run that never stops (ε tiny) gives the
    J_OPT series; each figure must stop exactly where that series first crosses its ε, and
    the crossing of 0.8 comes strictly before that of 0.6 on this encounter."""
    scenario = load_scenario(SCENARIOS / "fig5.yaml")
    never = scenario.vpc.with_overrides(avoidance={"stop_threshold": 1e-9})
    key = never
    _solvers.setdefault(key, VpcSolver(key))
    endless = run_scenario(replace(scenario, vpc=never), solver=_solvers[key])
    t, cost = endless.series["t"], endless.series["cost"]
    engaged = endless.metrics["engaged_time_s"]
    expected = {eps: _first_crossing(t, cost, eps, engaged) for eps in (0.6, 0.8)}
    assert expected[0.8] < expected[0.6]
    assert _run("fig5").metrics["stop_time_s"] == pytest.approx(expected[0.6], abs=1e-6)
    assert _run("fig6").metrics["stop_time_s"] == pytest.approx(expected[0.8], abs=1e-6)


def test_dynamic_objects_keep_the_safety_sphere(capsys):
    results = [_run(name) for name in DYNAMIC]
    with capsys.disabled():
        print("\n" + results_table(results))
    violated = [r.metrics["scenario"] for r in results if r.metrics["violated_safety"]]
    assert not violated
    assert all(r.metrics["solver_failures"] == 0 for r in results)


def test_camera_section_tracks_the_spiral_like_the_virtual_point():
    camera, virtual = _run("fig4_camera"), _run("fig4_virtual")
    for r in (camera, virtual):
        assert not r.metrics["violated_safety"]
        assert r.metrics["final_feature_error_deg"] < 3.0
    assert camera.metrics["camera_out_of_view"] == 0


def test_same_seed_same_metrics_other_seed_other_noise():
    a, b = _run("fig5", seed=11), _run("fig5", seed=11)
    c = _run("fig5", seed=12)
    # The same run to floating-point reproducibility: BLAS kernels may round a sum in another
    # order when an array lands at another alignment (seen once, 8e-15 in a feature error on
    # CI's machine). A seeding fault is ≈ the feature noise (0.1° ≈ 1.7e-3 rad), far above.
    for k in ("min_range_m", "stop_time_s", "final_feature_error_deg"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-9, abs=1e-12), k
    assert a.metrics["solver_failures"] == b.metrics["solver_failures"]
    np.testing.assert_allclose(a.series["sigma_meas"], b.series["sigma_meas"], rtol=0, atol=1e-9)
    n = min(len(a.series["t"]), len(c.series["t"]))  # another seed stops at another time
    other_noise = np.abs(a.series["sigma_meas"][:n] - c.series["sigma_meas"][:n])
    assert np.nanmax(other_noise) > 1e-4


def test_plant_step_is_converged():
    """The simulator's 2 ms step agrees with a 0.2 ms step over 5 s of manoeuvring: to 1e-3
    in position (m) and velocity (m/s) — measured 4.5e-4 and 4.0e-4 — and 1e-5 rad in yaw."""

    def fly(step_s: float) -> PlantState:
        state = PlantState(velocity=np.array([0.2, 0.0, 0.0]))
        plant = QuadrotorPlant(PlantParameters(), state, step_s=step_s)
        for k in range(125):
            command = PlantCommand(
                7.2 + 0.3 * math.sin(k / 10),
                0.5 * math.cos(k / 20),
                0.05 * math.sin(k / 7),
                -0.04 * math.cos(k / 9),
            )
            plant.advance(command, 0.04, np.zeros(3), 0.3)
        return plant.state

    coarse, fine = fly(0.002), fly(0.0002)
    assert np.allclose(coarse.position, fine.position, atol=1e-3)
    assert np.allclose(coarse.velocity, fine.velocity, atol=1e-3)
    assert abs(coarse.yaw - fine.yaw) < 1e-5


def test_scenario_files_refuse_unknown_keys(tmp_path: Path):
    from spherical_vpc_ros.core.errors import ConfigError

    bad = tmp_path / "bad.yaml"
    bad.write_text("duration_s: 10\nobject:\n  positon_ned: [0, 0, 0]\n")
    with pytest.raises(ConfigError, match="positon_ned"):
        load_scenario(bad)


def test_position_rule_flies_into_the_oblique_crossing_object_and_los_rate_does_not():
    """README claim: on the 0.2 m/s oblique crossing (fig. 8), the paper's position rule
    turns into the object's path (inside the 0.5 m sphere); the line-of-sight-rate rule
    keeps clear by more than a metre. The side rule alone: the evasion off (it would catch
    the position rule's turn, 1.21 m)."""
    scenario = load_scenario(SCENARIOS / "fig8_oblique_v020.yaml")
    ranges = {}
    for rule in ("position", "los_rate"):
        vpc = scenario.vpc.with_overrides(avoidance={"side_selection": rule, "evasion": False})
        _solvers.setdefault(vpc, VpcSolver(vpc))
        ranges[rule] = run_scenario(replace(scenario, vpc=vpc), solver=_solvers[vpc]).metrics[
            "min_range_m"
        ]
    assert ranges["position"] < 0.5 < 1.0 < ranges["los_rate"], ranges


def test_the_aircraft_cruises_at_the_speed_its_scenario_gives():
    """A scenario file giving only ``aircraft.forward_speed_mps`` means that speed for the
    avoider's cruise too (it would otherwise start at it and slow to the VPC's 0.2 m/s);
    one that gives both keeps both; an encounter model's aircraft speed is the one flown,
    so its collision course is the one drawn."""
    from spherical_vpc_ros.sim.encounters import EncounterModel, draw_encounter
    from spherical_vpc_ros.sim.scenario import scenario_from_dict

    fast = {"duration_s": 3.0, "aircraft": {"forward_speed_mps": 0.35}}
    fast["object"] = {"position_ned": [50.0, 0.0, -1.0]}  # far away: nothing to avoid
    result = run_scenario(scenario_from_dict(fast))
    # (the start's transient: level at first, drag slows it by ≈ 0.03 m/s, then the LQRI)
    assert np.mean(result.series["v_forward_true"][-25:]) == pytest.approx(0.35, abs=0.02)
    both = {**fast, "vpc": {"model": {"forward_speed_mps": 0.25}}}
    assert scenario_from_dict(both).vpc.model.forward_speed_mps == 0.25
    assert scenario_from_dict({}).vpc.model.forward_speed_mps == 0.2
    model = EncounterModel.from_yaml(
        Path(__file__).resolve().parents[1] / "config/encounters.yaml"
    )
    scenario, params = draw_encounter(replace(model, aircraft_speed_mps=0.4), "head_on", 2)
    assert params["cpa_no_avoid_m"] < model.safety_radius_m
    series = run_scenario(replace(scenario, duration_s=4.0)).series  # (not engaged by then)
    assert np.mean(series["v_forward_true"][-25:]) == pytest.approx(0.4, abs=0.02)
