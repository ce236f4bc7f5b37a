"""The encounter model: every class on a collision course by construction."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.lqri import tilt_compensated_thrust
from spherical_vpc_ros.sim.encounters import (
    DetectionState,
    EncounterModel,
    acceleration_limits,
    cpa_no_avoid,
    cruise_tilt_bound,
    deviation_bound,
    deviation_bounds,
    draw_encounter,
    escape_time,
    farthest_reachable,
    horizontal_acceleration_bound,
    is_unavoidable,
    straight_detection_state,
    time_to_sphere,
    warning_time,
)
from spherical_vpc_ros.sim.plant import PlantCommand, PlantParameters, PlantState, QuadrotorPlant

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


G = 9.81  # the model default


def _forward_camera(scenario):
    """``scenario`` seen by a 90° forward camera: a view limited in azimuth, whose edge
    entries the avoider side-steps from."""
    return dataclasses.replace(
        scenario, sensor=dataclasses.replace(scenario.sensor, mode="camera")
    )


def _close_head_on(speed_ratio: float = -1.0, sidestep_ratio: float = 1.5, evasion: bool = False):
    """An object 0.6 m ahead closing at 0.8 m/s; the aircraft level at 0.2 m/s along x,
    backing off at ``speed_ratio`` and (seen by the virtual point) never side-stepping —
    with ``_forward_camera`` at ``sidestep_ratio`` × cruise speed; the evasion off unless
    ``evasion``."""
    scenario, _ = draw_encounter(MODEL, "head_on", 3)
    return dataclasses.replace(
        scenario,
        aircraft=dataclasses.replace(scenario.aircraft, position_ned=(0.0, 0.0, -1.0), yaw=0.0),
        object=dataclasses.replace(
            scenario.object, position_ned=(0.6, 0.0, -1.0), velocity_ned=(-0.6, 0.0, 0.0)
        ),
        vpc=dataclasses.replace(
            scenario.vpc,
            avoidance=dataclasses.replace(
                scenario.vpc.avoidance,
                edge_escape_speed_ratio=speed_ratio,
                edge_sidestep_speed_ratio=sidestep_ratio,
                evasion=evasion,
            ),
        ),
    )


def _ramp(speed: float, accel: float, t: np.ndarray) -> np.ndarray:
    """Distance after t from rest, accelerating at ``accel`` up to ``speed`` (written out)."""
    t_full = speed / accel
    return np.where(t < t_full, 0.5 * accel * t**2, speed * t - speed**2 / (2 * accel))


def _lagged_horizontal(scenario, speed: float, t: np.ndarray, tilt0: float) -> np.ndarray:
    """Distance after t from rest, the horizontal speed change capped at ``speed``, at the
    acceleration of the tilt lagging towards 25° from ``tilt0`` (τ = 0.08 s), written out
    and integrated by the trapezoid on a fine grid (not the code's sums)."""
    fine = np.linspace(0.0, float(t.max()), 400_001)
    tilt = math.radians(25.0) - (math.radians(25.0) - tilt0) * np.exp(-fine / 0.08)
    tan = np.tan(tilt)
    thrust = scenario.vpc.thrust_bounds_n[1] / scenario.vpc.model.mass_kg
    accel = thrust * np.sqrt(tan**2 + (tan / np.cos(tilt)) ** 2) + 0.3 * 2 * 0.2  # + drag
    steps = np.diff(fine) * 0.5 * (accel[1:] + accel[:-1])
    speed_change = np.minimum(np.concatenate(([0.0], np.cumsum(steps))), speed)
    distance = np.concatenate(
        ([0.0], np.cumsum(np.diff(fine) * 0.5 * (speed_change[1:] + speed_change[:-1])))
    )
    return np.interp(t, fine, distance)


def test_the_acceleration_limits_written_out():
    """Thrust 0.8–1.2 m g, tilt ≤ 25° in pitch and roll, drag 0.3/s at the largest air
    speed (2 × 0.2 m/s across, 0.4 m/s vertically; no wind); the attitude's lag from a
    level start: a_h(0) is the drag alone, a_h(τ) is (1 − 1/e) of the way in tilt."""
    scenario = _close_head_on()
    tan = math.tan(math.radians(25.0))
    a_h, a_z = acceleration_limits(scenario)
    assert scenario.vpc.model.gravity_mps2 == pytest.approx(G)
    assert a_h == pytest.approx(1.2 * G * math.hypot(tan, tan / math.cos(math.radians(25))) + 0.12)
    assert a_z == pytest.approx(0.2 * G + 0.12)
    lagged = horizontal_acceleration_bound(scenario, np.array([0.0, 0.08, 10.0]), 0.0)
    tilt = math.radians(25.0) * (1 - math.exp(-1))
    at_tau = 1.2 * G * math.hypot(math.tan(tilt), math.tan(tilt) / math.cos(tilt)) + 0.12
    assert lagged == pytest.approx([0.12, at_tau, a_h])
    assert cruise_tilt_bound(scenario) == pytest.approx(math.atan(0.12 / G))


def test_an_object_detected_at_the_sphere_closing_fast_is_unavoidable():
    _, params = draw_encounter(MODEL, "head_on", 3)
    assert not params["unavoidable"]  # the model's encounters leave 10–20 s
    close = _forward_camera(_close_head_on())
    # reaches the sphere in 0.1 m / 0.8 m/s = 0.125 s; escaping needs 0.5 m off the
    # straight path: at most the fastest flight on (2 × cruise speed, past an object lost
    # at a side edge) with the side-step (1.5 × cruise speed) plus v, |(2v, 1.5v)| + v,
    # away from the straight path, with the tilt lagging its command, and climbing at
    # once at a_z
    _, a_z = acceleration_limits(close)
    tilt0 = cruise_tilt_bound(close)
    t = np.linspace(0.01, 2.0, 200)
    away = 0.2 * (math.hypot(2.0, 1.5) + 1.0)
    written = np.hypot(_lagged_horizontal(close, away, t, tilt0), _ramp(0.4, a_z, t))
    bound = deviation_bound(close, t)
    assert np.all(bound >= written - 1e-6) and np.all(bound <= written + 2e-3)
    # the lag costs ≈ v·τ of the backing off: more than a centimetre by 0.5 s
    steady = np.hypot(_ramp(away, acceleration_limits(close)[0], t), _ramp(0.4, a_z, t))
    assert np.all(bound <= steady + 2e-3) and steady[24] - bound[24] > 0.01
    grid = np.linspace(0.0, 3.0, 30_001)
    reached = np.hypot(_lagged_horizontal(close, away, grid, tilt0), _ramp(0.4, a_z, grid))
    first = grid[np.argmax(reached >= 0.5)]
    assert time_to_sphere(close) == pytest.approx(0.125)
    assert escape_time(close, 0.0) == pytest.approx(first, abs=3e-3)
    held = _close_head_on(speed_ratio=1.0, sidestep_ratio=0.0)
    # speed held, no side-step: only turning moves it sideways; climbing alone takes
    # 0.5/v_z + v_z/(2 a_z)
    assert 0.5 / math.hypot(0.2, 0.4) < escape_time(held, 0.0) < 0.5 / 0.4 + 0.4 / (2 * a_z)
    # ... so that, seen by the virtual point (neither side-step nor faster flight on), it
    # is unavoidable; with a forward camera's manoeuvres its 0.75 s just suffice (by the bound)
    virtual = _close_head_on()
    assert is_unavoidable(virtual, straight_detection_state(virtual, virtual.sensor.delay_s))
    assert not is_unavoidable(close, straight_detection_state(close, close.sensor.delay_s))


def test_the_reach_bound_counts_the_evasion_s_speed():
    """An evasion flies e·v (e = evasion_speed_ratio) in any direction at once: up to
    (e + 1)·v off the straight flight. With the speed held and no side-step only turning
    moved the aircraft off before; with the evasion on the bound is the lagged horizontal
    reach capped at 2v (e = 1), written out, and the escape comes sooner."""
    held = _close_head_on(speed_ratio=1.0, sidestep_ratio=0.0)
    evading = _close_head_on(speed_ratio=1.0, sidestep_ratio=0.0, evasion=True)
    _, a_z = acceleration_limits(evading)
    tilt0 = cruise_tilt_bound(evading)
    t = np.linspace(0.01, 2.0, 200)
    written = np.hypot(_lagged_horizontal(evading, 2 * 0.2, t, tilt0), _ramp(0.4, a_z, t))
    bound = deviation_bound(evading, t)
    assert np.all(bound >= written - 1e-6) and np.all(bound <= written + 2e-3)
    assert np.all(bound >= deviation_bound(held, t) - 1e-12)
    assert escape_time(evading, 0.0) < escape_time(held, 0.0) - 0.05


def _plant_speed_changes(scenario, commands, tilt0: float, dt: float = 0.002) -> np.ndarray:
    """Independent oracle: the simulator's plant from cruise at 0.2 m/s along x, roll and
    pitch at ``tilt0``, under (pitch, roll, thrust) commands held 0.04 s each and the
    closed loop's tilt compensation; |Δv| across after each plant step."""
    params = PlantParameters()
    state = PlantState(velocity=np.array([0.2, 0.0, 0.0]), roll=tilt0, pitch=tilt0)
    plant = QuadrotorPlant(params, state, step_s=dt)
    out = []
    for pitch, roll, thrust in commands:
        for _ in range(20):  # one control period in plant steps
            held = tilt_compensated_thrust(thrust, plant.state.roll, plant.state.pitch)
            plant.advance(PlantCommand(held, 0.0, pitch, roll), dt, np.zeros(3), 0.3)
            out.append(float(np.linalg.norm(plant.state.velocity[:2] - [0.2, 0.0])))
    del scenario
    return np.array(out)


def test_no_attitude_command_beats_the_lagged_acceleration_bound():
    """The horizontal speed change the plant makes ∫₀ᵗ a_h at most — the hardest command
    (full tilt back and sideways at full thrust) within 5 % of it — from a level start and
    from a tilted one (the bound's θ₀), for random attitude and thrust commands too."""
    scenario = _close_head_on()
    low, high = scenario.vpc.thrust_bounds_n
    dt, periods = 0.002, 15  # 0.6 s: well past the lag
    t = dt * np.arange(1, 20 * periods + 1)
    limit = math.radians(25.0)
    rng = np.random.default_rng(3)
    for tilt0 in (0.0, math.radians(4.0)):
        capacity = np.cumsum(horizontal_acceleration_bound(scenario, t, tilt0)) * dt
        hardest = _plant_speed_changes(scenario, [(limit, limit, high)] * periods, tilt0)
        assert np.all(hardest <= capacity + 1e-9)
        assert float(np.max(hardest / capacity)) > 0.95
        for _ in range(20):
            commands = [
                (rng.uniform(-limit, limit), rng.uniform(-limit, limit), rng.uniform(low, high))
                for _ in range(periods)
            ]
            assert np.all(_plant_speed_changes(scenario, commands, tilt0) <= capacity + 1e-9)


def _deviation(
    v: float,
    speeds: np.ndarray,
    yaw_rates: np.ndarray,
    v_downs: np.ndarray,
    dt: float,
    lateral: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Independent oracle: step a manoeuvre (forward speed, yaw rate, vertical speed and
    lateral speed to the right per step) from straight level flight along x at speed v; its
    distances from the straight path, (across, up or down)."""
    heading = np.cumsum(yaw_rates) * dt
    north = np.cumsum(speeds * np.cos(heading) - lateral * np.sin(heading)) * dt
    east = np.cumsum(speeds * np.sin(heading) + lateral * np.cos(heading)) * dt
    down = np.cumsum(v_downs) * dt
    straight = v * dt * np.arange(1, len(yaw_rates) + 1)
    return np.hypot(north - straight, east), np.abs(down)


def _piecewise(rng, lo: float, hi: float, steps: int) -> np.ndarray:
    """A random piecewise-constant profile in [lo, hi] with up to 8 pieces."""
    cuts = np.sort(rng.integers(0, steps, size=rng.integers(1, 8)))
    lengths = np.diff(np.concatenate(([0], cuts, [steps])))
    return np.repeat(rng.uniform(lo, hi, len(lengths)), lengths)


def _slew(target: np.ndarray, start: float, max_step: float | np.ndarray) -> np.ndarray:
    """``target`` followed with a bounded change per step (an acceleration limit)."""
    out, value = np.empty_like(target), start
    steps = np.broadcast_to(max_step, target.shape)
    for k, wanted in enumerate(target):
        value += float(np.clip(wanted - value, -steps[k], steps[k]))
        out[k] = value
    return out


@pytest.mark.parametrize("slowest", [-1.0, 0.0, 1.0])  # back off, stop, speed held
def test_no_manoeuvre_inside_the_envelope_beats_the_deviation_bound(slowest):
    """The verdict is a lower bound only if no flyable manoeuvre gets further off the
    straight path than ``deviation_bound``: random piecewise-constant speed (r·v … v) and
    vertical-speed targets reached at the acceleration limits (horizontally the lagged one
    from a cruise tilt), random yaw rates inside the bounds, and the hardest ones, each
    checked all along; the hardest meets the bound."""
    scenario, _ = draw_encounter(MODEL, "head_on", 0)
    scenario = _forward_camera(scenario)  # (the side-step is flown with a limited view)
    avoidance = dataclasses.replace(scenario.vpc.avoidance, edge_escape_speed_ratio=slowest)
    scenario = dataclasses.replace(
        scenario, vpc=dataclasses.replace(scenario.vpc, avoidance=avoidance)
    )
    bounds, v = scenario.vpc.bounds, scenario.aircraft.forward_speed_mps
    _, a_z = acceleration_limits(scenario)
    dt, steps = 0.005, 1600  # 8 s: beyond the half turn at 0.8 rad/s (3.9 s)
    times = dt * np.arange(1, steps + 1)
    across, up_down = deviation_bounds(scenario, times)
    # speed changes leave room for the turn's own acceleration (v ω ≤ 0.16 m/s²); the
    # acceleration of step k is the bound's at its start (it rises)
    a_h = horizontal_acceleration_bound(scenario, times - dt, cruise_tilt_bound(scenario))
    speed_step, climb_step = (a_h - v * bounds.yaw_rate_cmd_max) * dt, a_z * dt
    rng = np.random.default_rng(7)
    ones = np.ones(steps)

    def flown(speeds, yaw, v_downs, lateral=None):
        if lateral is None:  # forward speed alone: the whole acceleration for it
            return _slew(speeds, v, speed_step), yaw, _slew(v_downs, 0.0, climb_step), 0.0
        # with a side-step the velocity's change is shared between its two parts
        shared = speed_step / math.sqrt(2.0)
        forward, across = _slew(speeds, v, shared), _slew(lateral, 0.0, shared)
        return forward, yaw, _slew(v_downs, 0.0, climb_step), across

    q = scenario.vpc.avoidance.edge_sidestep_speed_ratio * v  # the edge entry's side-step
    fastest = scenario.vpc.avoidance.lost_edge_speed_ratio * v  # flying on past a loss
    turning, climbing = bounds.yaw_rate_cmd_max * ones, -bounds.v_z_max * ones
    hardest = [
        flown(slowest * v * ones, turning, climbing),
        *(flown(slowest * v * ones, turning, climbing, side * q * ones) for side in (-1, 1)),
        *(flown(fastest * ones, turning, climbing, side * q * ones) for side in (-1, 1)),
    ]
    manoeuvres = [*hardest, flown(v * ones, turning, 0.0 * ones)]
    for k in range(80):
        manoeuvres.append(
            flown(
                _piecewise(rng, slowest * v, fastest, steps),
                _piecewise(rng, bounds.yaw_rate_cmd_min, bounds.yaw_rate_cmd_max, steps),
                _piecewise(rng, bounds.v_z_min, bounds.v_z_max, steps),
                None if k % 2 else _piecewise(rng, -q, q, steps),
            )
        )
    for speeds, yaw, vz, lateral in manoeuvres:
        horizontal, vertical = _deviation(v, speeds, yaw, vz, dt, lateral)
        assert np.all(horizontal <= across + 1e-3) and np.all(vertical <= up_down + 1e-3)
    bound = deviation_bound(scenario, times)
    assert np.array_equal(bound, np.hypot(across, up_down))
    # ... and it is not loose where it matters: the hardest comes close in the first 2 s
    reached = [np.hypot(*_deviation(v, *m[:3], dt, m[3])) for m in hardest]
    assert max(float(np.max(r[:400] / bound[:400])) for r in reached) > 0.95
    _, vertical = _deviation(v, *hardest[0][:3], dt)
    assert float(np.max(vertical[:400] / up_down[:400])) > 0.99


@pytest.mark.parametrize(
    ("overrides", "fastest"),
    [
        ({}, math.hypot(2.0, 1.5)),  # flown on at 2v with the side-step's 1.5v across
        ({"edge_sidestep_s": 0.0}, 2.0),  # no side-step
        ({"lost_edge_speed_ratio": 1.0}, math.hypot(1.0, 1.5)),  # flown on at cruise speed
        ({"edge_sidestep_s": 0.0, "lost_edge_speed_ratio": 1.0}, 1.0),  # as the virtual point
    ],
)
def test_the_forward_cameras_manoeuvres_widen_the_reach_only_where_they_are_flown(
    overrides, fastest
):
    """The side-step (an edge entry's) and the faster flight on (past an object lost at a
    side edge) are flown with a view limited in azimuth only: with a forward camera the
    bound's horizontal speed is, once the acceleration has got there, the fastest velocity
    plus v (``fastest`` × v + v) against the virtual point's 2v."""
    scenario, _ = draw_encounter(MODEL, "head_on", 0)
    times = np.linspace(0.05, 3.0, 60)
    virtual, _ = deviation_bounds(scenario, times)
    camera = _forward_camera(scenario)
    avoidance = dataclasses.replace(camera.vpc.avoidance, **overrides)
    camera = dataclasses.replace(camera, vpc=dataclasses.replace(camera.vpc, avoidance=avoidance))
    widened, _ = deviation_bounds(camera, times)
    assert np.all(widened >= virtual)
    gained = np.diff(widened - virtual)[-20:] / np.diff(times)[-20:]  # the speeds' difference
    assert gained == pytest.approx(0.2 * (fastest + 1.0) - 0.4, abs=1e-3)


def test_the_farthest_reachable_range_is_the_cylinders_farthest_point():
    """Independent oracle: the largest |r − d| over a dense sample of the cylinder of
    deviations |d_h| ≤ H, |d_v| ≤ V, for random r, H, V; never
    more than the ball's |r| + √(H² + V²), and less when r is not along (H, V)."""
    rng = np.random.default_rng(11)
    angles = np.linspace(0.0, 2.0 * math.pi, 721)
    heights = np.linspace(-1.0, 1.0, 201)
    for _ in range(25):
        r = rng.normal(size=3) * rng.uniform(0.1, 1.0)
        H, V = rng.uniform(0.0, 0.5, size=2)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * H
        # its side (the rims included: a convex function's maximum is on them)
        d = np.column_stack([np.repeat(ring, len(heights), 0), np.tile(heights * V, len(ring))])
        brute = float(np.max(np.linalg.norm(r - d, axis=1)))
        formula = float(farthest_reachable(r, np.array([H]), np.array([V]))[0])
        assert formula == pytest.approx(brute, abs=2e-3 * (H + V) + 1e-9)
        assert formula <= np.linalg.norm(r) + math.hypot(H, V) + 1e-12
    level = farthest_reachable(np.array([0.3, 0.0, 0.0]), np.array([0.1]), np.array([0.1]))
    assert float(level[0]) == pytest.approx(math.hypot(0.4, 0.1))  # not 0.3 + 0.1·√2


def test_an_escape_that_needs_its_reach_along_one_line_is_judged_on_that_line():
    """An object passing level, 0.27 m ahead of the straight path at its closest, 0.6 s
    after detection: the ball verdict (|r| + √(H² + V²) against R) calls it avoidable where
    climbing adds only √((0.27 + H)² + V²) − (0.27 + H) to the range; the split one does
    not. (Without the side-step, whose reach would keep the split verdict off the sphere.)"""
    close = _close_head_on(sidestep_ratio=0.0)
    v_rel = np.array([0.0, -1.0, 0.0])  # across, at 1 m/s
    detection = DetectionState(0.0, (0.27, 0.6, 0.0), (0.0, -1.0, 0.0), math.hypot(0.27, 0.6))
    taus = np.linspace(0.0, 1.2, 1201)
    positions = np.array(detection.relative_position) + np.outer(taus, v_rel)
    horizontal, vertical = deviation_bounds(close, taus)
    ball = np.linalg.norm(positions, axis=1) + np.hypot(horizontal, vertical)
    split = np.hypot(np.hypot(positions[:, 0], positions[:, 1]) + horizontal, vertical)
    assert np.min(ball) >= close.object.safety_radius_m > np.min(split)
    assert is_unavoidable(close, detection)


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


def _detected_at(distance: float, closing: float) -> DetectionState:
    """Straight ahead at ``distance``, closing at ``closing`` m/s, the sphere not yet broken."""
    return DetectionState(0.0, (distance, 0.0, 0.0), (-closing, 0.0, 0.0), distance)


def test_the_verdict_follows_the_first_detection():
    """None, a sphere broken before it, or a detection inside it: unavoidable. Head-on at
    0.8 m/s (faster than the aircraft can get off its path) the closest approach decides:
    avoidable iff detected at least the escape time before it."""
    close = _close_head_on()
    assert is_unavoidable(close, None)  # never seen
    assert is_unavoidable(close, DetectionState(0.0, (0.6, 0, 0), (-0.8, 0, 0), 0.45))
    # passed through the sphere before the first detection, drawing away now: still broken
    assert is_unavoidable(close, DetectionState(5.0, (0.8, 0, 0), (0.5, 0, 0), 0.3))
    assert not is_unavoidable(close, DetectionState(5.0, (0.8, 0, 0), (0.5, 0, 0), 0.8))
    assert is_unavoidable(close, _detected_at(0.45, 0.8))  # already inside
    needed = escape_time(close, 0.0)
    assert not is_unavoidable(close, _detected_at(0.8 * (needed + 0.01), 0.8))
    assert is_unavoidable(close, _detected_at(0.8 * (needed - 0.01), 0.8))


def test_a_slow_closer_detected_at_the_sphere_is_unavoidable_before_its_closest_approach():
    """A static object dead ahead, the aircraft at 0.2 m/s, speed held (no backing off, no
    side-step): the closest approach is 2.5 s away — over a second more than the escape
    time — but from a detection δ outside the sphere the object comes in at 0.2 m/s while
    the climb only starts at a_z: it is unavoidable unless √((δ − v τ + H(τ))² + V(τ)²) ≥ R
    at every τ, H and V written out (turn (4v/ω)(1 − cos(ωτ/2)), climb ramp); δ found by
    bisection."""
    held = _close_head_on(speed_ratio=1.0, sidestep_ratio=0.0)
    v, omega = 0.2, held.vpc.bounds.yaw_rate_cmd_max
    _, a_z = acceleration_limits(held)
    tau = np.linspace(0.0, 1.0, 100_001)
    across, up_down = (4 * v / omega) * (1 - np.cos(omega * tau / 2)), _ramp(0.4, a_z, tau)
    low, high = 0.5, 0.6
    for _ in range(40):
        delta = (low + high) / 2
        kept = np.min(np.hypot(delta - v * tau + across, up_down)) >= 0.5
        low, high = (low, delta) if kept else (delta, high)
    margin = high - 0.5  # ≈ 5 cm (the climb counts only across r: 1 cm if it counted along)
    assert 0.03 < margin < 0.08
    assert escape_time(held, 0.0) < 0.5 / v - 1.0  # by the closest approach: a second spare
    assert is_unavoidable(held, _detected_at(0.5 + margin - 0.003, v))
    assert not is_unavoidable(held, _detected_at(0.5 + margin + 0.003, v))


@pytest.mark.parametrize("name", ["head_on", "crossing_left", "static"])
def test_the_detection_range_is_the_distance_at_the_start(name):
    for seed in range(5):
        scenario, params = draw_encounter(MODEL, name, seed)
        offset = np.subtract(scenario.object.position_ned, scenario.aircraft.position_ned)
        assert params["detection_range_m"] == pytest.approx(float(np.linalg.norm(offset)))


def test_the_warning_is_the_straight_line_time_from_the_first_detection_to_the_sphere():
    """Written out: a crosser 0.3 m off the line of sight, 2 m out, closing at 0.5 m/s
    enters a 0.5 m sphere when its along-track distance is √(0.5² − 0.3²) = 0.4 m, after
    (2 − 0.4) / 0.5 = 3.2 s; one passing 0.6 m off never does; inside or broken before: 0."""
    close = _close_head_on()
    assert close.object.safety_radius_m == 0.5
    crossing = DetectionState(1.0, (2.0, 0.3, 0.0), (-0.5, 0.0, 0.0), 2.0)
    assert warning_time(close, crossing) == pytest.approx(3.2)
    passing = DetectionState(1.0, (2.0, 0.0, 0.6), (-0.5, 0.0, 0.0), 2.0)
    assert warning_time(close, passing) == math.inf
    assert warning_time(close, _detected_at(0.45, 0.8)) == 0.0
    assert warning_time(close, DetectionState(5.0, (0.8, 0, 0), (0.5, 0, 0), 0.3)) == 0.0
    assert math.isnan(warning_time(close, None))
