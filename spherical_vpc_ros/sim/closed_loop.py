"""The closed loop of fig. 3 around the simulated aircraft, object and sensors.

Ticks at the mocap rate; the controllers run every ``Ts`` and the camera at its own rate
(both must be integer multiples of the tick). Per control step: the newest feature whose
processing delay has elapsed → avoider (VPC) → lateral LQRIs → tilt feed-forward → plant.
The same core objects are what the ROS nodes wrap.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from spherical_vpc_ros.core.angles import angle_diff
from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.estimation import EstimatorSettings, MocapEstimator
from spherical_vpc_ros.core.lqri import LateralController, tilt_compensated_thrust
from spherical_vpc_ros.core.sphere import bearing_to_features
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.core.vpc.avoider import Mode, VpcAvoider
from spherical_vpc_ros.core.vpc.solver import VpcSolver
from spherical_vpc_ros.sim.plant import PlantCommand, PlantState
from spherical_vpc_ros.sim.scenario import Scenario
from spherical_vpc_ros.sim.sensors import avoider_settings
from spherical_vpc_ros.sim.world import World

#: Columns of the recorded time series (units in the README).
COLUMNS = (
    "t",
    "north",
    "east",
    "down",
    "yaw",
    "roll",
    "pitch",
    "v_forward_true",
    "v_lateral_true",
    "v_down_true",
    "yaw_rate_true",
    "v_forward_est",
    "v_lateral_est",
    "v_down_est",
    "yaw_rate_est",
    "object_north",
    "object_east",
    "object_down",
    "range",
    "sigma_true",
    "gamma_true",
    "sigma_meas",
    "gamma_meas",
    "sigma_ref",
    "gamma_ref",
    "yaw_ref",
    "mode",
    "cost",
    "thrust_cmd",
    "yaw_rate_cmd",
    "pitch_cmd",
    "roll_cmd",
    "solve_time_ms",
    "iterations",
    "solve_ok",
    "sigma_used",
    "gamma_used",
)
MODE_CODES = {Mode.CRUISE: 0, Mode.AVOID: 1, Mode.HOLD: 2, Mode.RESUME: 3}


@dataclass
class SimulationResult:
    """A finished run: time series (one row per control step), metrics, events."""

    scenario: Scenario
    series: dict[str, np.ndarray]
    metrics: dict[str, Any]
    events: list[tuple[float, str]] = field(default_factory=list)


def _ratio(period: float, tick: float, name: str) -> int:
    ratio = round(period / tick)
    if ratio < 1 or not math.isclose(ratio * tick, period, rel_tol=1e-6):
        raise ConfigError(
            f"{name} period {period} s must be a multiple of the mocap period {tick} s"
        )
    return ratio


def run_scenario(scenario: Scenario, *, solver: VpcSolver | None = None) -> SimulationResult:
    """Simulate one encounter and compute its metrics.

    ``realtime_factor`` = simulated time / wall time of the loop; the set-up before it
    (including the once-per-process loading of compiled kernels) is ``setup_time_s``.
    """
    setup_start = time.perf_counter()
    settings = avoider_settings(scenario)
    Ts = settings.solver.sample_time_s
    tick = 1.0 / scenario.mocap.rate_hz
    control_every = _ratio(Ts, tick, "controller")
    camera_every = _ratio(1.0 / scenario.sensor.rate_hz, tick, "camera")

    world = World(scenario)
    m = settings.model
    estimator = MocapEstimator(
        EstimatorSettings(
            position_noise_m=max(scenario.mocap.position_noise_m, 1e-4),
            yaw_noise_rad=max(scenario.mocap.yaw_noise_rad, 1e-4),
            yaw_damping=m.yaw_damping,
            mass_kg=m.mass_kg,
            gravity_mps2=m.gravity_mps2,
        )
    )
    avoider = VpcAvoider(settings, solver)
    lateral = LateralController(mass_kg=m.mass_kg, gravity_mps2=m.gravity_mps2)
    command = world.hover
    rows: list[list[float]] = []
    n_ticks = round(scenario.duration_s / tick)
    resume_at: float | None = None
    wall_start = time.perf_counter()
    for i in range(n_ticks + 1):
        t = world.time_s
        sample = world.sample_mocap()
        estimator.add_mocap(
            t,
            sample.position_ned,
            sample.yaw,
            roll=sample.roll,
            pitch=sample.pitch,
            yaw_rate_cmd=command.yaw_rate,
            thrust_n=command.thrust_n,
        )
        if i % camera_every == 0:
            world.capture_feature(sample.roll, sample.pitch)
        if i % control_every == 0:
            feature = world.ready_feature()
            est = estimator.state()
            if est.time_s != t:  # the last sample was rejected: the estimate is older
                est = replace(est, time_s=t)
            out = avoider.step(est, feature)
            pitch_cmd, roll_cmd = lateral.step(
                est.v_forward, est.v_lateral, out.forward_speed_ref, out.lateral_speed_ref
            )
            thrust = tilt_compensated_thrust(out.thrust_n, est.roll, est.pitch)
            command = PlantCommand(thrust, out.yaw_rate_cmd, pitch_cmd, roll_cmd)
            rows.append(_row(t, world.truth, est, world.object_position(), feature, out, command))
            if out.mode is Mode.RESUME and resume_at is None:
                resume_at = t
            if (
                resume_at is not None
                and scenario.stop_after_resume_s is not None
                and t - resume_at >= scenario.stop_after_resume_s
            ):
                break
        if i < n_ticks:
            world.advance(command, tick)
    wall = time.perf_counter() - wall_start
    series = dict(zip(COLUMNS, np.array(rows, dtype=np.float64).T, strict=True))
    _add_true_geometry(series)
    events = list(avoider.counters.events)
    metrics = compute_metrics(scenario, series, events, avoider, wall)
    metrics["setup_time_s"] = wall_start - setup_start
    metrics["camera_misses"] = world.camera.misses
    metrics["camera_out_of_view"] = world.camera.out_of_view
    return SimulationResult(scenario, series, metrics, events)


def first_detection_row(series: dict[str, np.ndarray]) -> int | None:
    """The control step at which the avoider first had a feature (None: never)."""
    seen = np.flatnonzero(np.isfinite(series["sigma_meas"]))
    return int(seen[0]) if len(seen) else None


def true_state_at(series: dict[str, np.ndarray], row: int) -> PlantState:
    """The aircraft's true state (world NED) at control step ``row`` of a run's series
    (velocities are recorded in the level frame: rotated back by the yaw)."""
    yaw = float(series["yaw"][row])
    c, n = math.cos(yaw), math.sin(yaw)
    forward, lateral = float(series["v_forward_true"][row]), float(series["v_lateral_true"][row])
    return PlantState(
        position=np.array([series[axis][row] for axis in ("north", "east", "down")], dtype=float),
        velocity=np.array(
            [c * forward - n * lateral, n * forward + c * lateral, series["v_down_true"][row]],
            dtype=float,
        ),
        yaw=yaw,
        yaw_rate=float(series["yaw_rate_true"][row]),
        roll=float(series["roll"][row]),
        pitch=float(series["pitch"][row]),
    )


def object_offsets(series: dict[str, np.ndarray], rows: Any = slice(None)) -> np.ndarray:
    """Object minus aircraft position (world NED, m) at the control steps ``rows``, (n, 3)."""
    return np.column_stack(
        [series[f"object_{axis}"][rows] - series[axis][rows] for axis in ("north", "east", "down")]
    )


def _add_true_geometry(series: dict[str, np.ndarray]) -> None:
    """True range and de-rotated features, for all rows at once.

    De-rotating the body bearing by the *true* roll and pitch gives the line of sight in the
    level frame, Rz(−ψ)·(p_object − p_aircraft), so that is computed directly.
    """
    los = object_offsets(series)
    cy, sy = np.cos(series["yaw"]), np.sin(series["yaw"])
    level = np.column_stack(
        [cy * los[:, 0] + sy * los[:, 1], -sy * los[:, 0] + cy * los[:, 1], los[:, 2]]
    )
    series["range"] = np.linalg.norm(los, axis=1)
    features = bearing_to_features(level)
    series["sigma_true"], series["gamma_true"] = features[:, 0].copy(), features[:, 1].copy()


def _row(
    t: float,
    truth: PlantState,
    est: AircraftState,
    object_ned: np.ndarray,
    feature: Any,
    out: Any,
    command: PlantCommand,
) -> list[float]:
    level = truth.level_velocity()
    ref = out.reference if out.reference is not None else np.full(5, np.nan)
    solve = out.solve
    return [
        t,
        *truth.position,
        truth.yaw,
        truth.roll,
        truth.pitch,
        *level,
        truth.yaw_rate,
        est.v_forward,
        est.v_lateral,
        est.v_down,
        est.yaw_rate,
        *object_ned,
        np.nan,  # range, σ and γ true: filled in by _add_true_geometry after the run
        np.nan,
        np.nan,
        feature.sigma if feature is not None else np.nan,
        feature.gamma if feature is not None else np.nan,
        ref[3],
        ref[4],
        ref[0],
        MODE_CODES[out.mode],
        out.cost,
        command.thrust_n,
        command.yaw_rate,
        command.pitch,
        command.roll,
        solve.solve_time_s * 1e3 if solve is not None else np.nan,
        solve.iterations if solve is not None else 0,
        1.0 if solve is not None and solve.ok else (0.0 if solve is not None else np.nan),
        *(out.feature_now if out.feature_now is not None else (np.nan, np.nan)),
    ]


def compute_metrics(
    scenario: Scenario,
    series: dict[str, np.ndarray],
    events: list[tuple[float, str]],
    avoider: VpcAvoider,
    wall_s: float,
) -> dict[str, Any]:
    """The per-run figures written to ``metrics.json``."""
    t = series["t"]
    min_index = int(np.argmin(series["range"]))
    stops = [(time_s, name) for time_s, name in events if name.startswith("stopped")]
    stop_time, stop_reason = stops[0] if stops else (None, None)
    avoiding = series["mode"] == MODE_CODES[Mode.AVOID]
    if np.any(avoiding):
        last = int(np.flatnonzero(avoiding)[-1])
        d_sigma = series["sigma_true"][last] - series["sigma_ref"][last]
        d_gamma = float(angle_diff(series["gamma_true"][last], series["gamma_ref"][last]))
        final_error = math.degrees(math.hypot(d_sigma, d_gamma))
    else:
        final_error = None
    solve_ms = series["solve_time_ms"][np.isfinite(series["solve_time_ms"])]
    duration = float(t[-1]) if len(t) else 0.0
    radius = scenario.object.safety_radius_m
    return {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "duration_s": duration,
        "min_range_m": float(series["range"][min_index]),
        "min_range_time_s": float(t[min_index]),
        "safety_radius_m": radius,
        "violated_safety": bool(series["range"][min_index] < radius),
        "stop_time_s": stop_time,
        "stop_reason": stop_reason,  # "stopped" (J_OPT ≤ ε), "stopped_timeout", …
        "expected_stop_time_s": scenario.expected_stop_time_s,
        "engaged_time_s": next((ts for ts, n in events if n == "engaged"), None),
        "final_feature_error_deg": final_error,
        "solver_ms_median": float(np.median(solve_ms)) if len(solve_ms) else None,
        "solver_ms_max": float(np.max(solve_ms)) if len(solve_ms) else None,
        "solver_steps": len(solve_ms),
        "solver_failures": int(avoider.solver.counters.failures),
        "rejected_features": avoider.counters.rejected_features,
        "predicted_features": avoider.counters.predicted_features,
        "realtime_factor": duration / wall_s if wall_s > 0 else None,
        "wall_time_s": wall_s,
    }
