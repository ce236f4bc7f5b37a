"""Was there an escape? The best constant full-effort escape from a run's first detection.

:func:`.encounters.is_unavoidable` bounds from above how far the aircraft could get off
its path (its horizontal and vertical reach, each at its limit at once): an encounter it
calls avoidable may still have no escape. This module searches from below. From the true
state at the avoider's first detection, with what the avoider never has — the object's
range and velocity, no sensing delay, attitude commanded straight to the plant — it flies
the simulated plant with each of a grid of constant commands held to the end: roll and
pitch tilting the thrust ``tilt`` (the plant's limit, half of it, or level) towards one of
``directions`` horizontal directions, the thrust at either bound or holding the height —
as the total thrust and as its vertical part (the lateral controller's tilt compensation,
which the avoider's chain flies). The
largest least range over the grid is a miss some manoeuvre reaches, so a violation whose
best escape still breaks the sphere is at the physical limit as far as this search tells;
one whose best escape keeps it is the avoider's to fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spherical_vpc_ros.core.lqri import tilt_compensated_thrust
from spherical_vpc_ros.sim.closed_loop import SimulationResult, first_detection_row, true_state_at
from spherical_vpc_ros.sim.encounters import closest_approach_time
from spherical_vpc_ros.sim.plant import PlantCommand, PlantParameters, PlantState, QuadrotorPlant
from spherical_vpc_ros.sim.scenario import Scenario
from spherical_vpc_ros.sim.world import plant_parameters

#: Integration step (s) between range checks: the plant's own step inside.
STEP_S = 0.01
#: Longest time (s) an escape is flown: the closest approach comes well before.
MAX_HORIZON_S = 8.0


@dataclass(frozen=True)
class Escape:
    """The best escape found: its least range (m) and the command that reached it —
    the direction (deg) of the horizontal acceleration from the nose (right positive),
    the tilt (deg) and the thrust (N)."""

    min_range_m: float
    direction_deg: float
    tilt_deg: float
    thrust_n: float


def escape_from_first_detection(result: SimulationResult) -> Escape | None:
    """:func:`best_constant_escape` from the run's true state at its first detection
    (None: the avoider never had one)."""
    row = first_detection_row(result.series)
    if row is None:
        return None
    time_s = float(result.series["t"][row])
    return best_constant_escape(result.scenario, true_state_at(result.series, row), time_s)


def escape_horizon(relative_position: np.ndarray, relative_velocity: np.ndarray) -> float:
    """Seconds to fly: 1 s past the closest approach of the unavoided relative motion
    (at least 1 s, at most MAX_HORIZON_S)."""
    return min(closest_approach_time(relative_position, relative_velocity) + 1.0, MAX_HORIZON_S)


def best_constant_escape(
    scenario: Scenario,
    start: PlantState,
    time_s: float,
    *,
    directions: int = 36,
    plant: PlantParameters | None = None,
) -> Escape:
    """The best of the constant commands (module docstring) flown from ``start`` at run
    time ``time_s``, the object flying straight on as in ``scenario``, in its mean wind."""
    params = plant or plant_parameters(scenario)
    low, high = scenario.vpc.thrust_bounds_n
    object_start = np.asarray(scenario.object.position_ned, dtype=float)
    object_velocity = np.asarray(scenario.object.velocity_ned, dtype=float)
    wind = np.asarray(scenario.wind.velocity_ned, dtype=float)
    relative = object_start + object_velocity * time_s - start.position
    horizon = escape_horizon(relative, object_velocity - start.velocity)
    steps = max(1, math.ceil(horizon / STEP_S))
    # The object's path, the same for every command: at the start, then every STEP_S.
    path = object_start + np.outer(time_s + STEP_S * np.arange(steps + 1), object_velocity)
    best = Escape(-math.inf, math.nan, math.nan, math.nan)
    for tilt in (params.max_tilt_rad, params.max_tilt_rad / 2.0, 0.0):
        for k in range(directions if tilt > 0.0 else 1):
            direction = 2.0 * math.pi * k / directions
            # Pitch up brakes (−sin θ forward), roll right goes right (plant.py).
            pitch, roll = -tilt * math.cos(direction), tilt * math.sin(direction)
            for thrust in _thrusts(params, low, high, pitch, roll):
                command = PlantCommand(thrust, 0.0, pitch, roll)
                least = _fly(params, start, command, path, wind, scenario.wind.drag_per_s)
                if least > best.min_range_m:
                    best = Escape(least, math.degrees(direction), math.degrees(tilt), thrust)
    return best


def _thrusts(
    params: PlantParameters, low: float, high: float, pitch: float, roll: float
) -> list[float]:
    """The thrusts (N) flown at ``pitch`` and ``roll``: the lower bound, the upper bound and
    the level hover's, each as the total thrust (the level hover's inside the bounds) and as
    the vertical part of it — tilt-compensated as the lateral controller compensates the
    VPC's thrust (core.lqri.tilt_compensated_thrust, with its cap), which the avoider's
    chain flies — in that order, without repeats."""
    hover = params.mass_kg * params.gravity_mps2
    level = hover / (math.cos(pitch) * math.cos(roll))
    total = (low, high, min(max(level, low), high))
    vertical = tuple(tilt_compensated_thrust(t, roll, pitch) for t in (low, high, hover))
    return list(dict.fromkeys(total + vertical))


def _fly(
    params: PlantParameters,
    start: PlantState,
    command: PlantCommand,
    path: np.ndarray,
    wind: np.ndarray,
    drag_per_s: float,
) -> float:
    """The least range (m) to the object's ``path`` (its position at the start, then
    every STEP_S) with ``command`` held from ``start``."""
    plant = QuadrotorPlant(params, start.copy())
    least = float(np.linalg.norm(path[0] - start.position))
    for here in path[1:]:
        plant.advance(command, STEP_S, wind, drag_per_s)
        least = min(least, float(np.linalg.norm(here - plant.state.position)))
    return least
