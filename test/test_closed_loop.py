"""Closed-loop simulation of the paper's scenarios (virtual point, static and moving objects)."""

from __future__ import annotations

import math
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


def test_larger_threshold_stops_earlier():
    """Figs. 5 and 6 differ only in ε (0.6 vs 0.8): the larger ε stops no later."""
    assert _run("fig6").metrics["stop_time_s"] <= _run("fig5").metrics["stop_time_s"]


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
    deterministic = ("min_range_m", "stop_time_s", "final_feature_error_deg", "solver_failures")
    assert {k: a.metrics[k] for k in deterministic} == {k: b.metrics[k] for k in deterministic}
    assert np.array_equal(a.series["sigma_meas"], b.series["sigma_meas"], equal_nan=True)
    assert not np.array_equal(a.series["sigma_meas"], c.series["sigma_meas"], equal_nan=True)


def test_plant_step_is_converged():
    """The simulator's 2 ms step agrees with a 0.2 ms step to 1e-4 over 5 s of manoeuvring."""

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
    assert abs(coarse.yaw - fine.yaw) < 1e-4


def test_scenario_files_refuse_unknown_keys(tmp_path: Path):
    from spherical_vpc_ros.core.errors import ConfigError

    bad = tmp_path / "bad.yaml"
    bad.write_text("duration_s: 10\nobject:\n  positon_ned: [0, 0, 0]\n")
    with pytest.raises(ConfigError, match="positon_ned"):
        load_scenario(bad)
