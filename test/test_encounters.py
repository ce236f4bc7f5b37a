"""The encounter model: every class on a collision course by construction."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.sim.encounters import (
    EncounterModel,
    cpa_no_avoid,
    deviation_bound,
    draw_encounter,
    escape_time,
    is_unavoidable,
    time_to_sphere,
)

MODEL_FILE = Path(__file__).resolve().parents[1] / "config" / "encounters.yaml"
MODEL = EncounterModel.from_yaml(MODEL_FILE)


def _straight_line_distances(scenario, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Independent oracle: step both straight lines; (times, distances)."""
    t = np.arange(0.0, scenario.duration_s + dt, dt)[:, None]
    psi = scenario.aircraft.yaw
    v_a = scenario.aircraft.forward_speed_mps * np.array([math.cos(psi), math.sin(psi), 0.0])
    aircraft = np.array(scenario.aircraft.position_ned) + t * v_a
    obj = np.array(scenario.object.position_ned) + t * np.array(scenario.object.velocity_ned)
    return t[:, 0], np.linalg.norm(obj - aircraft, axis=1)


def _straight_line_cpa(scenario, dt: float = 0.001) -> float:
    """The smallest stepped distance."""
    return float(np.min(_straight_line_distances(scenario, dt)[1]))


def _first_inside_sphere(scenario, dt: float = 0.0005) -> float:
    """The first stepped time with the distance below the safety radius."""
    t, distance = _straight_line_distances(scenario, dt)
    inside = np.flatnonzero(distance < scenario.object.safety_radius_m)
    return float(t[inside[0]]) if len(inside) else math.inf


@pytest.mark.parametrize("name", sorted(MODEL.classes))
def test_every_class_is_on_a_collision_course(name):
    radius = MODEL.safety_radius_m
    for seed in range(150):
        scenario, params = draw_encounter(MODEL, name, seed)
        assert params["cpa_no_avoid_m"] < radius
        assert params["cpa_no_avoid_m"] == pytest.approx(params["miss_target_m"], abs=1e-9)
        assert _straight_line_cpa(scenario) == pytest.approx(params["cpa_no_avoid_m"], abs=2e-3)
        lo, hi = MODEL.time_to_collision_s
        assert lo - 1e-9 <= params["cpa_no_avoid_time_s"] <= hi + 1e-9
        assert cpa_no_avoid(scenario)[0] == pytest.approx(params["cpa_no_avoid_m"])


def test_class_geometry_is_what_the_name_says():
    def relative_bearing(name, seed):
        _, p = draw_encounter(MODEL, name, seed)
        return p

    for seed in range(50):
        assert relative_bearing("static", seed)["object_speed_mps"] == 0.0
        head_on = relative_bearing("head_on", seed)
        assert abs(abs(head_on["bearing_deg"]) - 180) <= 15 + 1e-9
        assert 70 <= relative_bearing("crossing_left", seed)["bearing_deg"] <= 110
        assert -110 <= relative_bearing("crossing_right", seed)["bearing_deg"] <= -70
        overtaking = relative_bearing("overtaking", seed)
        assert overtaking["speed_ratio"] >= 1.3 and abs(overtaking["bearing_deg"]) <= 15
        assert relative_bearing("climbing", seed)["climb_deg"] >= 20
        assert relative_bearing("descending", seed)["climb_deg"] <= -20
        assert relative_bearing("head_on", seed)["speed_ratio"] <= 3.0


def test_same_seed_same_encounter_other_seed_other():
    a, pa = draw_encounter(MODEL, "oblique", 7)
    b, pb = draw_encounter(MODEL, "oblique", 7)
    c, _ = draw_encounter(MODEL, "oblique", 8)
    assert a == b and pa == pb and a != c


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"classes": {}}, "at least one"),
        ({"classes": {"x": {"speed": 1}}}, "unknown keys"),
        ({"classes": {"x": {}}, "miss_fraction": [0.5, 1.2]}, "collision"),
        ({"classes": {"x": {}}, "sensor": {"mode": ["virtal"]}}, "sensor.mode"),
        ({"classes": {"x": {"speed_ratio": [2, 1]}}}, "lo ≤ hi"),
        ({"classes": {"x": {}}, "durations": 3}, "unknown keys"),
    ],
)
def test_bad_encounter_models_are_refused(data, message):
    with pytest.raises(ConfigError, match=message):
        EncounterModel.from_dict(data)


@pytest.mark.parametrize("name", ["head_on", "overtaking", "crossing_left", "static"])
def test_time_to_sphere_matches_stepping_the_straight_lines(name):
    for seed in range(20):
        scenario, params = draw_encounter(MODEL, name, seed)
        assert params["time_to_sphere_s"] == pytest.approx(
            _first_inside_sphere(scenario), abs=1e-3
        )


def test_an_object_detected_at_the_sphere_closing_fast_is_unavoidable():
    scenario, params = draw_encounter(MODEL, "head_on", 3)
    assert not params["unavoidable"]  # the model's encounters leave 10–20 s
    close = dataclasses.replace(
        scenario,
        aircraft=dataclasses.replace(scenario.aircraft, position_ned=(0.0, 0.0, -1.0), yaw=0.0),
        object=dataclasses.replace(
            scenario.object, position_ned=(0.6, 0.0, -1.0), velocity_ned=(-0.6, 0.0, 0.0)
        ),
    )
    # reaches the sphere in 0.1 m / 0.8 m/s = 0.125 s; escaping needs 0.5 m off the
    # straight path: backing off (the edge escape's −1 × cruise speed) and climbing at once
    # give at most hypot(2 × 0.2, 0.4) m/s — more than the turning limit allows otherwise
    assert time_to_sphere(close) == pytest.approx(0.125)
    assert escape_time(close, 0.0) == pytest.approx(0.5 / math.hypot(0.4, 0.4))
    assert deviation_bound(close, 1.0) == pytest.approx(math.hypot(0.4, 0.4))
    held = dataclasses.replace(
        close,
        vpc=dataclasses.replace(
            close.vpc,
            avoidance=dataclasses.replace(close.vpc.avoidance, edge_escape_speed_ratio=1.0),
        ),
    )  # speed held: only turning moves it sideways, slower than hypot(v, v_z) at once
    assert 0.5 / math.hypot(0.2, 0.4) < escape_time(held, 0.0) < 0.5 / 0.4
    assert _params_unavoidable(close)


def _params_unavoidable(scenario) -> bool:
    cpa, cpa_time = cpa_no_avoid(scenario)
    params = {
        "time_to_sphere_s": time_to_sphere(scenario),
        "cpa_no_avoid_time_s": cpa_time,
        "escape_time_s": escape_time(scenario, cpa),
    }
    return is_unavoidable(scenario, params, scenario.sensor.delay_s)


def _deviation(
    v: float, speeds: np.ndarray, yaw_rates: np.ndarray, v_downs: np.ndarray, dt: float
) -> np.ndarray:
    """Independent oracle: step a manoeuvre (speed, yaw rate, vertical speed per step) from
    straight level flight along x at speed v; its distances from the straight path."""
    heading = np.cumsum(yaw_rates) * dt
    north = np.cumsum(speeds * np.cos(heading)) * dt
    east = np.cumsum(speeds * np.sin(heading)) * dt
    down = np.cumsum(v_downs) * dt
    straight = v * dt * np.arange(1, len(yaw_rates) + 1)
    return np.sqrt((north - straight) ** 2 + east**2 + down**2)


def _piecewise(rng, lo: float, hi: float, steps: int) -> np.ndarray:
    """A random piecewise-constant profile in [lo, hi] with up to 8 pieces."""
    cuts = np.sort(rng.integers(0, steps, size=rng.integers(1, 8)))
    lengths = np.diff(np.concatenate(([0], cuts, [steps])))
    return np.repeat(rng.uniform(lo, hi, len(lengths)), lengths)


@pytest.mark.parametrize("slowest", [-1.0, 0.0, 1.0])  # back off, stop, speed held
def test_no_manoeuvre_inside_the_envelope_beats_the_deviation_bound(slowest):
    """The escape time is a lower bound only if no flyable manoeuvre gets further off the
    straight path than ``deviation_bound``: random piecewise-constant speeds (r·v … v),
    yaw rates and vertical speeds inside the bounds, and the hardest ones held, each
    checked all along; the hardest one meets the bound."""
    scenario, _ = draw_encounter(MODEL, "head_on", 0)
    avoidance = dataclasses.replace(scenario.vpc.avoidance, edge_escape_speed_ratio=slowest)
    scenario = dataclasses.replace(
        scenario, vpc=dataclasses.replace(scenario.vpc, avoidance=avoidance)
    )
    bounds, v = scenario.vpc.bounds, scenario.aircraft.forward_speed_mps
    dt, steps = 0.005, 1600  # 8 s: beyond the half turn at 0.8 rad/s (3.9 s)
    bound = np.array([deviation_bound(scenario, dt * k) for k in range(1, steps + 1)])
    rng = np.random.default_rng(7)
    ones = np.ones(steps)
    hardest = (slowest * v * ones, bounds.yaw_rate_cmd_max * ones, -bounds.v_z_max * ones)
    manoeuvres = [hardest, (v * ones, bounds.yaw_rate_cmd_max * ones, 0.0 * ones)]
    for _ in range(60):
        manoeuvres.append(
            (
                _piecewise(rng, slowest * v, v, steps),
                _piecewise(rng, bounds.yaw_rate_cmd_min, bounds.yaw_rate_cmd_max, steps),
                _piecewise(rng, bounds.v_z_min, bounds.v_z_max, steps),
            )
        )
    for speeds, yaw, vz in manoeuvres:
        assert np.all(_deviation(v, speeds, yaw, vz, dt) <= bound + 1e-3)
    # ... and it is not loose where it matters: the hardest comes close in the first 2 s
    deviation = _deviation(v, *hardest, dt)
    assert float(np.max(deviation[:400] / bound[:400])) > 0.95


def test_an_object_first_in_view_inside_the_sphere_is_unavoidable():
    """First seen after it entered the sphere: the sphere is already broken, whatever the
    time left to the closest approach."""
    model = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))
    late = [
        p
        for seed in range(400)
        for p in [draw_encounter(model, "crossing_left", seed)[1]]
        if p["time_to_sphere_s"] <= p["first_in_view_s"] < p["time_to_closest_s"]
    ]
    assert late and all(p["unavoidable"] for p in late)


def test_encounters_detected_too_late_are_drawn_as_unavoidable():
    late = dataclasses.replace(MODEL, time_to_collision_s=(0.3, 0.5))
    for name in ("head_on", "crossing_left", "static"):
        for seed in range(5):
            _, params = draw_encounter(late, name, seed)
            assert params["time_to_sphere_s"] < params["escape_time_s"]
            assert params["unavoidable"] is True
    _, params = draw_encounter(MODEL, "head_on", 0)
    assert params["unavoidable"] is False


def test_a_campaign_encounter_is_flown_to_its_end_not_4_s_past_resume():
    """The scenario default ends a run 4 s after RESUME; a campaign must see the rest (an
    object still closing on the return to the old course: two overtaking violations of a
    fisheye campaign were met 6 s after the stop, and one was not counted)."""
    from spherical_vpc_ros.sim.closed_loop import run_scenario

    scenario, _ = draw_encounter(MODEL, "static", 0)
    result = run_scenario(scenario)
    resumed_at = result.metrics["stop_time_s"]
    assert resumed_at is not None and resumed_at + 4.0 < scenario.duration_s - 1.0
    assert result.series["t"][-1] == pytest.approx(scenario.duration_s, abs=0.05)


def test_the_verdict_follows_the_first_detection():
    """Unavoidable iff the first detection comes once the object is in the sphere, or less
    than the escape time before the closest approach (the boundaries written out)."""
    scenario, params = draw_encounter(MODEL, "crossing_left", 11)
    closest, needed = params["cpa_no_avoid_time_s"], params["escape_time_s"]
    into_sphere = params["time_to_sphere_s"]  # (the virtual point sees from t = 0)
    assert 0.0 < needed < closest - into_sphere  # this one enters the sphere in time to act
    assert not is_unavoidable(scenario, params, 0.0)
    assert not is_unavoidable(scenario, params, into_sphere - 0.01)
    assert is_unavoidable(scenario, params, into_sphere)  # already inside
    assert is_unavoidable(scenario, params, math.inf)  # never seen
    late = dataclasses.replace(scenario, object=dataclasses.replace(scenario.object))
    params_late = {**params, "time_to_sphere_s": math.inf}  # (a sphere never entered)
    assert not is_unavoidable(late, params_late, closest - needed - 0.01)
    assert is_unavoidable(late, params_late, closest - needed + 0.01)


@pytest.mark.parametrize("name", ["head_on", "crossing_left", "static"])
def test_the_detection_range_is_the_distance_at_the_start(name):
    for seed in range(5):
        scenario, params = draw_encounter(MODEL, name, seed)
        offset = np.subtract(scenario.object.position_ned, scenario.aircraft.position_ned)
        assert params["detection_range_m"] == pytest.approx(float(np.linalg.norm(offset)))
