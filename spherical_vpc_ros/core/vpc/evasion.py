"""The evasion: which velocity keeps an estimated object furthest away?

Given the object's estimated motion (core.vpc.object_motion) the avoider can predict its
least range for any velocity it might fly. The aircraft is modelled as reaching a
commanded world velocity w with a first-order response from its present velocity v₀,
time constant T: its displacement after t is w·t + (v₀ − w)·T·(1 − e^{−t/T}). The object
flies straight on. Candidate velocities are a fan of horizontal directions at the evasion
speed (and hovering), each with a climb, a descent or neither; the planner keeps the one
whose predicted least range over the horizon is largest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.object_motion import ObjectMotionEstimator
from spherical_vpc_ros.core.vpc.settings import AvoidanceSettings

#: Time step (s) of the predicted ranges.
STEP_S = 0.05


#: An evasion is flown this long (s) past the closest approach it predicted.
RELEASE_AFTER_S = 0.5
#: Climb or descend only with at least this much (m) of the altitude band left that way.
BAND_ROOM_M = 0.2
#: How often (s) the guard fits the object's motion and checks for a pass (a fit costs
#: about 1.5 ms; the object's motion changes slowly).
CHECK_EVERY_S = 0.2


@dataclass(frozen=True)
class Evasion:
    """A chosen velocity (world NED, m/s), its predicted least range (m) and when (s,
    from now); while flown, the altitude (NED down, m) it climbs or descends to and the
    time (s) it ends."""

    velocity: np.ndarray
    miss_m: float
    closest_in_s: float
    down: float = math.nan
    until_s: float = math.nan


def predicted_ranges(
    relative_position: np.ndarray,
    object_velocity: np.ndarray,
    aircraft_velocity: np.ndarray,
    commanded_velocities: np.ndarray,
    response_s: float,
    horizon_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The least range (m) and its time (s) over ``horizon_s`` for each of
    ``commanded_velocities`` (k×3): object − aircraft now ``relative_position``, the
    object at ``object_velocity``, the aircraft from ``aircraft_velocity`` towards each
    with the first-order ``response_s`` (module docstring)."""
    t = np.arange(0.0, horizon_s + 1e-9, STEP_S)
    lag = response_s * (1.0 - np.exp(-t / response_s)) if response_s > 0 else np.zeros_like(t)
    w = np.atleast_2d(commanded_velocities)
    # aircraft displacement: k×n×3
    moved = (
        w[:, None, :] * t[None, :, None] + (aircraft_velocity - w)[:, None, :] * lag[None, :, None]
    )
    obj = relative_position + t[:, None] * object_velocity  # n×3
    ranges = np.linalg.norm(obj[None, :, :] - moved, axis=2)
    index = np.argmin(ranges, axis=1)
    return ranges[np.arange(len(w)), index], t[index]


def candidate_velocities(
    speed: float, vertical_speed: float, *, climb: bool, descend: bool, directions: int = 16
) -> np.ndarray:
    """World NED velocities: hovering or ``speed`` towards one of ``directions`` headings,
    each level, climbing (``climb``) or descending (``descend``) at ``vertical_speed``."""
    horizontal = [np.zeros(2)] + [
        speed * np.array([math.cos(a), math.sin(a)])
        for a in np.linspace(0.0, math.tau, directions, endpoint=False)
    ]
    verticals = (
        [0.0] + ([-vertical_speed] if climb else []) + ([vertical_speed] if descend else [])
    )
    return np.array([[h[0], h[1], z] for z in verticals for h in horizontal])


def best_evasion(
    relative_position: np.ndarray,
    object_velocity: np.ndarray,
    aircraft_velocity: np.ndarray,
    candidates: np.ndarray,
    response_s: float,
    horizon_s: float,
) -> Evasion:
    """The candidate with the largest predicted least range; of those within 1 cm of it,
    the one nearest the present velocity (the least change)."""
    miss, when = predicted_ranges(
        relative_position, object_velocity, aircraft_velocity, candidates, response_s, horizon_s
    )
    change = np.linalg.norm(candidates - aircraft_velocity, axis=1)
    near_best = miss >= float(np.max(miss)) - 0.01
    k = int(np.flatnonzero(near_best)[np.argmin(change[near_best])])
    return Evasion(np.array(candidates[k], dtype=float), float(miss[k]), float(when[k]))


def world_velocity(state: AircraftState) -> np.ndarray:
    """The aircraft's velocity (world NED, m/s) from its level-frame components."""
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    return np.array(
        [c * state.v_forward - s * state.v_lateral, s * state.v_forward + c * state.v_lateral,
         state.v_down]
    )  # fmt: skip


class EvasionGuard:
    """Watches the estimated object motion while the avoider is engaged or resuming and,
    on a predicted pass inside ``evasion_guard_radius_m``, holds an :class:`Evasion` until
    its closest approach has passed (AvoidanceSettings, "Evasion").

    Each step, :meth:`update` gives the evasion to fly, and :meth:`check`, called once the
    step's command is out, fits the object's motion when a check is due (CHECK_EVERY_S):
    the fit costs 1–3 ms, too much for the image-to-command path, and the evasion it
    finds is begun by the next step's :meth:`update`, one control period later. A pass
    predicted seconds ahead loses nothing by it; the checks are CHECK_EVERY_S apart anyway.
    """

    def __init__(self, settings: AvoidanceSettings, cruise_speed_mps: float, v_z_max: float):
        self.settings = settings
        self.speed = settings.evasion_speed_ratio * cruise_speed_mps
        self.vertical_speed = v_z_max
        self.motion = ObjectMotionEstimator(
            settings.evasion_window_s, settings.evasion_bearing_noise
        )
        self.active: Evasion | None = None
        self.count = 0  # evasions begun
        self._next_check_s = -math.inf
        self._found: Evasion | None = None  # by the last check, begun by the next update

    @property
    def found(self) -> Evasion | None:
        """The evasion the last :meth:`check` found, which the next :meth:`update` begins."""
        return self._found

    def observe(self, state: AircraftState, feature: FeatureMeasurement | None) -> None:
        """Every step: the aircraft's pose, and a fresh feature if there is one."""
        self.motion.record_pose(state.time_s, state.position_ned, state.yaw)
        if feature is not None:
            self.motion.add_feature(feature.time_s, feature.sigma, feature.gamma)

    def update(self, state: AircraftState, events: list[str]) -> Evasion | None:
        """The evasion to fly now (None: none): one ends RELEASE_AFTER_S past its
        predicted closest approach; one the last :meth:`check` found begins."""
        if self.active is not None and state.time_s >= self.active.until_s:
            self.active = None
            events.append("evasion_ended")
        if self._found is not None and self.active is None:
            self.active, self._found = self._found, None
            self.count += 1
            events.append("evasion")
        return self.active

    def check(self, state: AircraftState, watching: bool, band: tuple[float, float]) -> None:
        """After the step at ``state``: when a check is due, no evasion is flown and the
        avoider is ``watching`` (engaged or resuming), look for a pass inside the guard
        radius and the evasion from it, inside the altitude ``band`` [floor, ceiling] (m)."""
        due = state.time_s >= self._next_check_s
        if self.active is None and watching and self.settings.evasion and due:
            self._next_check_s = state.time_s + CHECK_EVERY_S
            self._found = self._plan(state, band)

    def _plan(self, state: AircraftState, band: tuple[float, float]) -> Evasion | None:
        a = self.settings
        motion = self.motion.estimate(state.time_s)
        if (
            motion is None
            or motion.velocity_error_mps > a.evasion_max_velocity_error_mps
            or motion.range_error_ratio > a.evasion_max_range_error_ratio
        ):
            return None
        relative = motion.position - state.position_ned
        own = world_velocity(state)
        flying_on, when = predicted_ranges(
            relative, motion.velocity, own, own[None, :], a.evasion_response_s,
            a.evasion_horizon_s,
        )  # fmt: skip
        if flying_on[0] >= a.evasion_guard_radius_m or when[0] <= 0.0:
            return None  # clear, or already past its closest approach
        altitude = -float(state.position_ned[2])
        floor, ceiling = band
        candidates = candidate_velocities(
            self.speed,
            self.vertical_speed,
            climb=ceiling - altitude > BAND_ROOM_M,
            descend=altitude - floor > BAND_ROOM_M,
        )
        best = best_evasion(
            relative, motion.velocity, own, candidates, a.evasion_response_s, a.evasion_horizon_s
        )
        if best.miss_m <= float(flying_on[0]):
            return None
        lasts = best.closest_in_s + RELEASE_AFTER_S
        target = min(max(altitude - best.velocity[2] * lasts, floor), ceiling)
        return Evasion(
            best.velocity, best.miss_m, best.closest_in_s, -target, state.time_s + lasts
        )
