"""Encounter model: named classes of randomized encounters, each on a collision course.

Construction (world NED): the aircraft starts at altitude ``altitude_m`` with heading ψ and
speed v_a. It would reach the collision point C = p_a + v_a·T·(cos ψ, sin ψ, 0) after the
time to collision T. The object's velocity v_o is drawn from its class (speed as a multiple
of v_a, direction relative to ψ, flight-path angle); it starts at C − v_o·T + m, where the
miss vector m ⟂ (v_o − v_a) has length ``miss_fraction`` × the safety radius. Without
avoidance the two would therefore pass within that distance (``cpa_no_avoid_m``, computed
from the straight-line motions and stored with every encounter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from spherical_vpc_ros.core.coverage import limited_coverage
from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.sim.plant import PlantParameters
from spherical_vpc_ros.sim.scenario import (
    AircraftInit,
    CameraSpec,
    ObjectSpec,
    Scenario,
    SensorSpec,
    check_target_snr,
    cruising_at,
    frames_to_confirm,
    scenario_from_dict,
)
from spherical_vpc_ros.sim.sensors import avoider_settings, camera_from_spec

Range = tuple[float, float]


def _range(value: Any, key: str) -> Range:
    try:
        lo, hi = (float(v) for v in (value if isinstance(value, list | tuple) else [value] * 2))
    except (TypeError, ValueError):
        raise ConfigError(f"{key} = {value!r}: expected a number or [lo, hi]") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ConfigError(f"{key} = {value!r}: expected finite lo ≤ hi")
    return lo, hi


@dataclass(frozen=True)
class EncounterClass:
    """The distributions of one class (angles in radians)."""

    name: str
    speed_ratio: Range = (0.0, 0.0)
    bearing: Range = (0.0, 0.0)
    mirror: bool = False
    climb: Range = (0.0, 0.0)


@dataclass(frozen=True)
class EncounterModel:
    """Everything an encounter is drawn from (see ``config/encounters.yaml``)."""

    classes: dict[str, EncounterClass]
    aircraft_speed_mps: float = 0.2
    altitude_m: float = 1.0
    safety_radius_m: float = 0.5
    duration_s: float = 40.0
    time_to_collision_s: Range = (10.0, 20.0)
    miss_fraction: Range = (0.0, 0.8)
    heading: Range = (-math.pi, math.pi)
    sensor_modes: tuple[str, ...] = ("virtual",)
    feature_noise: float = math.radians(0.1)
    delay_s: Range = (0.0, 0.1)
    miss_probability: Range = (0.0, 0.2)
    target_snr: float | None = 6.0  # a camera's target, for its track confirmation (SensorSpec)
    # Named camera rigs a sensor mode may name (besides 'virtual' and 'camera', the
    # scenario's default single camera).
    rigs: dict[str, tuple[CameraSpec, ...]] = field(default_factory=dict)

    @classmethod
    def from_yaml(cls, path: str | Path) -> EncounterModel:
        """Load and validate an encounter-model file; errors name the file and the key."""
        try:
            data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
            return cls.from_dict(data)
        except (ConfigError, yaml.YAMLError, OSError) as error:
            raise ConfigError(f"encounter model {path}: {error}") from None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EncounterModel:
        """Build from the YAML mapping."""
        known = {
            "aircraft_speed_mps", "altitude_m", "safety_radius_m", "duration_s",
            "time_to_collision_s", "miss_fraction", "heading_deg", "sensor", "classes",
        }  # fmt: skip
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"unknown keys {sorted(unknown)}; allowed {sorted(known)}")
        classes = {}
        for name, spec in (data.get("classes") or {}).items():
            spec = spec or {}
            extra = set(spec) - {"speed_ratio", "bearing_deg", "mirror", "climb_deg"}
            if extra:
                raise ConfigError(f"classes.{name}: unknown keys {sorted(extra)}")
            classes[name] = EncounterClass(
                name,
                _range(spec.get("speed_ratio", 0.0), f"classes.{name}.speed_ratio"),
                tuple(
                    np.radians(_range(spec.get("bearing_deg", 0.0), f"classes.{name}.bearing_deg"))
                ),
                bool(spec.get("mirror", False)),
                tuple(np.radians(_range(spec.get("climb_deg", 0.0), f"classes.{name}.climb_deg"))),
            )
        if not classes:
            raise ConfigError("classes: at least one encounter class is needed")
        sensor = data.get("sensor") or {}
        extra = set(sensor) - {
            "mode", "feature_noise_deg", "delay_s", "miss_probability", "target_snr", "rigs",
        }  # fmt: skip
        if extra:
            raise ConfigError(f"sensor: unknown keys {sorted(extra)}")
        rigs = _rigs(sensor.get("rigs") or {})
        modes = tuple(sensor.get("mode", ["virtual"]))
        allowed = ("virtual", "camera", *rigs)
        if not modes or any(m not in allowed for m in modes):
            raise ConfigError(f"sensor.mode = {modes!r}: allowed {list(allowed)}")
        model = cls(
            classes=classes,
            aircraft_speed_mps=float(data.get("aircraft_speed_mps", 0.2)),
            altitude_m=float(data.get("altitude_m", 1.0)),
            safety_radius_m=float(data.get("safety_radius_m", 0.5)),
            duration_s=float(data.get("duration_s", 40.0)),
            time_to_collision_s=_range(
                data.get("time_to_collision_s", [10, 20]), "time_to_collision_s"
            ),
            miss_fraction=_range(data.get("miss_fraction", [0.0, 0.8]), "miss_fraction"),
            heading=tuple(np.radians(_range(data.get("heading_deg", [-180, 180]), "heading_deg"))),
            sensor_modes=modes,
            feature_noise=math.radians(float(sensor.get("feature_noise_deg", 0.1))),
            delay_s=_range(sensor.get("delay_s", [0.0, 0.1]), "sensor.delay_s"),
            miss_probability=_range(
                sensor.get("miss_probability", [0.0, 0.2]), "sensor.miss_probability"
            ),
            target_snr=_optional_float(sensor.get("target_snr", 6.0), "sensor.target_snr"),
            rigs=rigs,
        )
        check_target_snr(model.target_snr)
        if not (model.miss_fraction[0] >= 0 and model.miss_fraction[1] < 1):
            raise ConfigError("miss_fraction must lie in [0, 1): every encounter is a collision")
        if not (model.aircraft_speed_mps > 0 and model.time_to_collision_s[0] > 0):
            raise ConfigError("aircraft_speed_mps and time_to_collision_s must be > 0")
        return model


def _optional_float(value: Any, key: str) -> float | None:
    if value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{key} = {value!r}: a number or null") from None


def _rigs(data: Any) -> dict[str, tuple[CameraSpec, ...]]:
    """sensor.rigs: name → list of cameras (the keys of a scenario's sensor.cameras)."""
    if not isinstance(data, dict):
        raise ConfigError(f"sensor.rigs must map rig names to camera lists, got {data!r}")
    rigs = {}
    for name, cameras in data.items():
        if name in ("virtual", "camera") or not isinstance(cameras, list) or not cameras:
            raise ConfigError(f"sensor.rigs.{name}: a non-empty list of cameras under a new name")
        sensor = scenario_from_dict({"sensor": {"mode": "camera", "cameras": cameras}}).sensor
        rigs[str(name)] = sensor.cameras
    return rigs


def as_triple(vector: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats (frozen dataclasses hold tuples)."""
    x, y, z = (float(v) for v in vector)
    return x, y, z


def _sensing_from(scenario: Scenario) -> float:
    """Run time (s) from which the sensor can first detect (``sensor.detect_after_s``)."""
    return max(0.0, scenario.sensor.detect_after_s)


def _straight_relative_motion(
    scenario: Scenario, *, from_detection: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(object − aircraft position, relative velocity) if both flew straight on; the
    position at t = 0, or at the first possible detection (``sensor.detect_after_s``)."""
    heading = scenario.aircraft.yaw
    v_a = scenario.aircraft.forward_speed_mps * np.array(
        [math.cos(heading), math.sin(heading), 0.0]
    )
    r0 = np.array(scenario.object.position_ned) - np.array(scenario.aircraft.position_ned)
    v_rel = np.array(scenario.object.velocity_ned) - v_a
    if from_detection:
        r0 = r0 + v_rel * _sensing_from(scenario)
    return r0, v_rel


def closest_approach_time(relative_position: np.ndarray, relative_velocity: np.ndarray) -> float:
    """Seconds from now to the closest approach of a straight relative motion, −r·v/|v|²
    (0 if it is already past, or for no relative motion)."""
    speed2 = float(relative_velocity @ relative_velocity)
    if speed2 == 0.0:
        return 0.0
    return max(0.0, -float(relative_position @ relative_velocity) / speed2)


def cpa_no_avoid(scenario: Scenario) -> tuple[float, float]:
    """(closest distance (m), its time (s)) if both flew straight on, within the run."""
    r0, v_rel = _straight_relative_motion(scenario)
    t = min(closest_approach_time(r0, v_rel), scenario.duration_s)
    return float(np.linalg.norm(r0 + v_rel * t)), t


def _sphere_crossing(
    r0: np.ndarray, v_rel: np.ndarray, radius: float
) -> tuple[float, float] | None:
    """For an object not inside the sphere (|r0| ≥ R), both flying straight on: the times
    it enters and leaves it (the roots of |r0 + v t|² = R², a t² + b t + c = 0); None if
    it never comes in."""
    a, b, c = float(v_rel @ v_rel), 2.0 * float(r0 @ v_rel), float(r0 @ r0) - radius**2
    disc = b * b - 4 * a * c
    if a == 0.0 or disc < 0.0 or b >= 0.0:
        return None
    root = math.sqrt(disc)
    return (-b - root) / (2 * a), (-b + root) / (2 * a)


def _time_to_enter(r0: np.ndarray, v_rel: np.ndarray, radius: float) -> float:
    """Seconds until an object at ``r0`` moving at ``v_rel`` (both flying straight on)
    comes inside the sphere: 0 if already inside, inf if it never does."""
    if float(r0 @ r0) <= radius**2:
        return 0.0
    crossing = _sphere_crossing(r0, v_rel, radius)
    return math.inf if crossing is None else crossing[0]


def time_to_sphere(scenario: Scenario) -> float:
    """Seconds from the first possible detection until the object, both flying straight
    on, comes inside the safety sphere (0 if already inside; inf if it never does)."""
    r0, v_rel = _straight_relative_motion(scenario, from_detection=True)
    return _time_to_enter(r0, v_rel, scenario.object.safety_radius_m)


def first_in_view(scenario: Scenario, until_s: float, step_s: float = 0.04) -> float:
    """Seconds from the first possible detection until the object, both flying straight on
    and the aircraft level, is first inside the field of view of a rig camera (0 for the
    virtual point, which sees the whole sphere; inf if not before ``until_s``)."""
    if scenario.sensor.mode == "virtual":
        return 0.0
    r0, v_rel = _straight_relative_motion(scenario, from_detection=True)
    times = np.arange(0.0, min(until_s, scenario.duration_s) + step_s / 2, step_s)
    if times.size == 0:
        return math.inf
    cy, sy = math.cos(scenario.aircraft.yaw), math.sin(scenario.aircraft.yaw)
    world_to_body = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
    rays = (r0 + np.outer(times, v_rel)) @ world_to_body.T  # level body FRD
    norms = np.linalg.norm(rays, axis=1)
    rays, times = rays[norms > 0], times[norms > 0]
    seen = np.zeros(len(times), dtype=bool)
    for spec in scenario.sensor.rig:
        seen |= camera_from_spec(spec).project_body(rays).valid
    return float(times[np.argmax(seen)]) if seen.any() else math.inf


#: Step (s) of the numerical integral in :func:`deviation_bounds`.
_BOUND_STEP_S = 0.002
#: Step (s) on which :func:`is_unavoidable` checks the straight-line range.
_VERDICT_STEP_S = 0.005


def _horizontal_thrust_per_tilt(tilt_rad: float | np.ndarray) -> np.ndarray:
    """|horizontal specific thrust| / (u_T/m) with pitch and roll both at ``tilt_rad``:
    √(tan²θ + tan²θ/cos²θ) (the lateral controller's tilt compensation keeps the vertical
    component at u_T, so the level-frame thrust is (u_T/m)(−tan θ, tan φ / cos θ))."""
    tan = np.tan(tilt_rad)
    return np.sqrt(tan**2 + (tan / np.cos(tilt_rad)) ** 2)


def _horizontal_acceleration(scenario: Scenario, tilt_rad: float | np.ndarray) -> np.ndarray:
    """The largest horizontal acceleration (m/s²) with pitch and roll at most ``tilt_rad``:
    the thrust bound tilted so, plus the drag at the largest air speed."""
    per_mass = scenario.vpc.thrust_bounds_n[1] / scenario.vpc.model.mass_kg
    return per_mass * _horizontal_thrust_per_tilt(tilt_rad) + _largest_drag(scenario)[0]


def _largest_drag(scenario: Scenario) -> tuple[float, float]:
    """The drag (m/s²) at the largest (horizontal, vertical) air speed: cruise speed both
    ways across (or v_z max vertically), the wind and 3σ gusts."""
    vpc = scenario.vpc
    v = scenario.aircraft.forward_speed_mps
    v_z = max(abs(vpc.bounds.v_z_min), abs(vpc.bounds.v_z_max))
    wind = float(np.linalg.norm(scenario.wind.velocity_ned)) + 3.0 * scenario.wind.gust_std_mps
    drag = scenario.wind.drag_per_s
    return drag * (2.0 * v + wind), drag * (v_z + wind)


def acceleration_limits(scenario: Scenario) -> tuple[float, float]:
    """Upper bounds (m/s²) on the aircraft's (horizontal, vertical) acceleration.

    Vertically the avoider's thrust bounds about hover, max |g − u_T/m| (the lateral
    controller's tilt compensation keeps the vertical component at u_T). Horizontally the
    largest thrust tilted to the plant's tilt limit θ in pitch and roll at once,
    (u_T,max/m)·√(tan²θ + tan²θ/cos²θ). Both plus the drag at the largest air speed
    (cruise speed both ways, the wind and 3σ gusts), so no flyable command beats them.
    :func:`horizontal_acceleration_bound` adds the attitude's lag to the horizontal one."""
    m, vpc = scenario.vpc.model, scenario.vpc
    low, high = vpc.thrust_bounds_n
    horizontal = float(_horizontal_acceleration(scenario, PlantParameters.max_tilt_rad))
    vertical = max(m.gravity_mps2 - low / m.mass_kg, high / m.mass_kg - m.gravity_mps2)
    return horizontal, vertical + _largest_drag(scenario)[1]


def cruise_tilt_bound(scenario: Scenario) -> float:
    """The largest roll or pitch (rad) of steady cruise: the tilt that holds the largest
    horizontal drag, atan(drag / g) — the initial tilt assumed without a measured one."""
    return math.atan(_largest_drag(scenario)[0] / scenario.vpc.model.gravity_mps2)


def horizontal_acceleration_bound(
    scenario: Scenario, seconds: np.ndarray, initial_tilt_rad: float
) -> np.ndarray:
    """An upper bound (m/s²) on the horizontal acceleration ``seconds`` after a manoeuvre
    starts from roll and pitch at most ``initial_tilt_rad`` in size. Attitude follows its
    command with the plant's first-order lag τ, so |θ(t)| ≤ θ̄(t) = θ_max − (θ_max − θ₀)e^{−t/τ}
    for any command inside ±θ_max; the thrust at that tilt as in :func:`acceleration_limits`,
    plus the same drag. It rises with t to the steady limit of :func:`acceleration_limits`."""
    limit = PlantParameters.max_tilt_rad
    start = min(max(initial_tilt_rad, 0.0), limit)
    lag = PlantParameters.attitude_time_constant_s
    tilt = limit - (limit - start) * np.exp(-np.asarray(seconds, dtype=float) / lag)
    return _horizontal_acceleration(scenario, tilt)


def _limited_in_azimuth(scenario: Scenario) -> bool:
    """Does the avoider fly with a view limited in azimuth (a forward camera's)? Only then
    does it side-step from an edge entry (``edge_sidestep_speed_ratio``) and fly on faster
    past an object lost at a side edge (``lost_edge_speed_ratio``)."""
    avoidance = avoider_settings(scenario).avoidance
    return any(not box.full_circle for box in limited_coverage(avoidance.coverage))


def deviation_bounds(
    scenario: Scenario, seconds: float | np.ndarray, *, initial_tilt_rad: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds (m) on how far the aircraft can be from its straight path ``seconds``
    after it starts to manoeuvre from straight, level cruise inside the avoider's envelope,
    (horizontally, vertically): speed between r·v and k·v (r = ``edge_escape_speed_ratio``:
    −1 backs off; k = ``lost_edge_speed_ratio`` with a view limited in azimuth, else 1), a
    side-step across the nose at up to q·v (q = ``edge_sidestep_speed_ratio`` with a view
    limited in azimuth, else 0), heading turned at most ω_max (the yaw-rate bound), an
    evasion at up to e·v in any direction (e = ``evasion_speed_ratio``, if on),
    vertical speed at most max |v_z|, the vertical acceleration a_z of
    :func:`acceleration_limits` and the horizontal one of
    :func:`horizontal_acceleration_bound` (which the attitude's lag holds back at first),
    from roll and pitch at most ``initial_tilt_rad`` (default :func:`cruise_tilt_bound`).

    The velocity's difference from the straight flight's, u·e(ψ) + l·e(ψ + π/2) − v·e(0),
    is at most |u − v| + |l| + v·|e(ψ) − e(0)| ≤ (max(1 − r, k − 1) + q)·v +
    2v·sin(min(ω_max s, π)/2) (or (e + 1)·v evading), at most the largest speed plus v,
    max(√(max(1, r², k²) + q²) + 1, e + 1)·v, and at most ∫₀ˢ a_h;
    vertically at most min(a_z·s, max |v_z|). Each integrated over time (right Riemann
    sums: the integrands never decrease, so the sums are upper bounds)."""
    times = np.atleast_1d(np.asarray(seconds, dtype=float))
    horizon = float(np.max(times, initial=0.0))
    if horizon <= 0.0:
        return np.zeros_like(times), np.zeros_like(times)
    if initial_tilt_rad is None:
        initial_tilt_rad = cruise_tilt_bound(scenario)
    bounds, avoidance = scenario.vpc.bounds, scenario.vpc.avoidance
    v = scenario.aircraft.forward_speed_mps
    slowest = avoidance.edge_escape_speed_ratio if avoidance.edge_escape_altitude_m > 0 else 1.0
    limited = _limited_in_azimuth(scenario)
    flies_sidestep = limited and avoidance.edge_sidestep_s > 0.0
    sidestep = avoidance.edge_sidestep_speed_ratio if flies_sidestep else 0.0
    quickest = avoidance.lost_edge_speed_ratio if limited else 1.0
    # an evasion flies up to e·v in any direction at once: up to (e + 1)·v off the cruise
    evading = (avoidance.evasion_speed_ratio + 1.0) * v if avoidance.evasion else 0.0
    fastest = max(v * (math.hypot(max(1.0, abs(slowest), quickest), sidestep) + 1.0), evading)
    omega = max(abs(bounds.yaw_rate_cmd_min), abs(bounds.yaw_rate_cmd_max))
    v_z = max(abs(bounds.v_z_min), abs(bounds.v_z_max))
    _, a_z = acceleration_limits(scenario)
    s = _BOUND_STEP_S * np.arange(1, math.ceil(horizon / _BOUND_STEP_S) + 2)
    speed_change = np.cumsum(horizontal_acceleration_bound(scenario, s, initial_tilt_rad))
    turned = 2.0 * v * np.sin(np.minimum(omega * s, math.pi) / 2.0)
    horizontal_speed = np.minimum.reduce(
        [
            speed_change * _BOUND_STEP_S,
            np.full_like(s, fastest),
            np.maximum((max(1.0 - slowest, quickest - 1.0) + sidestep) * v + turned, evading),
        ]
    )
    vertical_speed = np.minimum(a_z * s, v_z)
    horizontal = np.concatenate(([0.0], np.cumsum(horizontal_speed) * _BOUND_STEP_S))
    vertical = np.concatenate(([0.0], np.cumsum(vertical_speed) * _BOUND_STEP_S))
    # at the next grid time or later: never under the integral at ``times``
    index = np.minimum(np.ceil(times / _BOUND_STEP_S - 1e-9).astype(int), len(horizontal) - 1)
    index = np.maximum(index, 0)
    moved = times > 0.0
    return np.where(moved, horizontal[index], 0.0), np.where(moved, vertical[index], 0.0)


def deviation_bound(
    scenario: Scenario, seconds: float | np.ndarray, *, initial_tilt_rad: float | None = None
) -> np.ndarray:
    """An upper bound (m) on the aircraft's whole distance from its straight path: the two
    of :func:`deviation_bounds` (orthogonal) combined."""
    horizontal, vertical = deviation_bounds(scenario, seconds, initial_tilt_rad=initial_tilt_rad)
    return np.hypot(horizontal, vertical)


def farthest_reachable(
    relative_position: np.ndarray, horizontal: np.ndarray, vertical: np.ndarray
) -> np.ndarray:
    """The largest range (m) from the object the aircraft can reach at each instant, for
    object − straight-path positions ``relative_position`` (n×3, NED) and deviations at
    most ``horizontal`` across and ``vertical`` up or down (:func:`deviation_bounds`):
    max |r − d| over |d_h| ≤ H, |d_v| ≤ V is √((|r_h| + H)² + (|r_v| + V)²), d straight
    away from the object in each part. Tighter than |r| + √(H² + V²) (the two equal only
    when r points along (H, V)): the escape cannot spend its horizontal and vertical
    reach both along r."""
    r = np.atleast_2d(relative_position)
    across = np.hypot(r[:, 0], r[:, 1]) + horizontal
    up_down = np.abs(r[:, 2]) + vertical
    return np.hypot(across, up_down)


def escape_time(scenario: Scenario, cpa_m: float) -> float:
    """A lower bound on the time the aircraft needs, from the moment it can first react, to
    be far enough off its straight path at the closest approach: the least time after
    which ``deviation_bound`` reaches the gap R − CPA (|r_cpa − d| ≥ R needs
    |d| ≥ R − |r_cpa|). :func:`is_unavoidable` asks the same at every instant."""
    gap = max(0.0, scenario.object.safety_radius_m - cpa_m)
    if gap == 0.0:
        return 0.0
    hi = 1.0
    while float(deviation_bound(scenario, hi)[0]) < gap:
        hi *= 2.0
    times = np.arange(0.0, hi + _BOUND_STEP_S, _BOUND_STEP_S)
    reached = np.flatnonzero(deviation_bound(scenario, times) >= gap)
    return float(times[reached[0]])


@dataclass(frozen=True)
class DetectionState:
    """The encounter when the avoider first had a detection: object − aircraft position
    (m) and velocity (m/s), world NED, the least range before it (m) and the aircraft's
    larger of |roll| and |pitch| then (rad; None: at most :func:`cruise_tilt_bound`)."""

    time_s: float
    relative_position: tuple[float, float, float]
    relative_velocity: tuple[float, float, float]
    closest_before_m: float
    tilt_rad: float | None = None

    def motion(self) -> tuple[np.ndarray, np.ndarray]:
        """Object − aircraft position and velocity at the detection, as arrays."""
        return np.array(self.relative_position), np.array(self.relative_velocity)


def straight_detection_state(scenario: Scenario, time_s: float) -> DetectionState | None:
    """The :class:`DetectionState` at run time ``time_s`` if both had flown straight on
    from the start (None for no detection: ``time_s`` infinite)."""
    if not math.isfinite(time_s):
        return None
    r0, v_rel = _straight_relative_motion(scenario)
    start = min(_sensing_from(scenario), time_s)
    times = np.append(np.arange(start, time_s, _VERDICT_STEP_S), time_s)
    closest = float(np.min(np.linalg.norm(r0 + np.outer(times, v_rel), axis=1)))
    return DetectionState(time_s, as_triple(r0 + v_rel * time_s), as_triple(v_rel), closest)


def warning_time(scenario: Scenario, detection: DetectionState | None) -> float:
    """Seconds from the avoider's first detection until the object, both flying straight on
    from the true state then, comes inside the safety sphere: the warning the sensor gave
    (0 if inside already or broken before; inf if it never comes in; nan: no detection)."""
    if detection is None:
        return math.nan
    radius = scenario.object.safety_radius_m
    if detection.closest_before_m < radius:
        return 0.0
    r0, v_rel = detection.motion()
    return _time_to_enter(r0, v_rel, radius)


def is_unavoidable(scenario: Scenario, detection: DetectionState | None) -> bool:
    """Does physics leave no escape from the avoider's first detection on? Yes if there was
    none, if the sphere was broken before it, or if at some instant τ after it the object,
    both flying straight on, would be inside R however far the aircraft got off its
    straight path by then (:func:`deviation_bounds` from its attitude at the detection,
    which lags any command, across and up or down): :func:`farthest_reachable` < R.
    Until its first detection every avoider flies the same cruise,
    so this depends on the encounter and the sensor (coverage, delay, missed detections),
    not on the avoidance."""
    if detection is None:
        return True
    radius = scenario.object.safety_radius_m
    if detection.closest_before_m < radius:
        return True
    r0, v_rel = detection.motion()
    crossing = _sphere_crossing(r0, v_rel, radius)  # (|r0| ≥ closest before ≥ R)
    if crossing is None:
        return False  # it never comes in
    enter, leave = crossing
    taus = np.append(np.arange(max(0.0, enter), leave, _VERDICT_STEP_S), leave)
    horizontal, vertical = deviation_bounds(scenario, taus, initial_tilt_rad=detection.tilt_rad)
    farthest = farthest_reachable(r0 + np.outer(taus, v_rel), horizontal, vertical)
    return bool(np.any(farthest < radius))


def draw_encounter(
    model: EncounterModel, class_name: str, seed: int, *, base: Scenario | None = None
) -> tuple[Scenario, dict[str, Any]]:
    """One encounter of ``class_name`` from ``seed``: the scenario and its drawn parameters.

    The same (model, class, seed) always gives the same encounter.
    """
    spec = model.classes[class_name]
    rng = np.random.default_rng([seed, sum(class_name.encode())])
    heading = rng.uniform(*model.heading)
    v_a = model.aircraft_speed_mps
    T = rng.uniform(*model.time_to_collision_s)
    forward = np.array([math.cos(heading), math.sin(heading), 0.0])
    start = np.array([0.0, 0.0, -model.altitude_m])
    collision = start + v_a * T * forward
    speed = v_a * rng.uniform(*spec.speed_ratio)
    bearing = rng.uniform(*spec.bearing) * (rng.choice([-1.0, 1.0]) if spec.mirror else 1.0)
    climb = rng.uniform(*spec.climb)
    direction = heading + bearing
    v_o = speed * np.array(
        [
            math.cos(climb) * math.cos(direction),
            math.cos(climb) * math.sin(direction),
            -math.sin(climb),
        ]
    )
    # A miss vector perpendicular to the relative velocity: the straight-line CPA is exact.
    v_rel = v_o - v_a * forward
    normal = rng.normal(size=3)
    normal -= (normal @ v_rel) / max(float(v_rel @ v_rel), 1e-12) * v_rel
    normal /= np.linalg.norm(normal)
    miss = rng.uniform(*model.miss_fraction) * model.safety_radius_m
    object_start = collision - v_o * T + miss * normal
    mode = str(rng.choice(model.sensor_modes))
    delay = rng.uniform(*model.delay_s)
    p_miss = rng.uniform(*model.miss_probability)
    base = base or Scenario()
    # The avoider cruises at its model's v_x: the encounter's speed, or the collision course
    # drawn would not be the one flown.
    scenario = replace(
        cruising_at(base, v_a),
        name=f"{class_name}_{seed}",
        seed=seed,
        duration_s=model.duration_s,
        # The whole duration: a run ended 4 s after RESUME (the scenario default) would not
        # see an object still closing then — on the return to the old course, or after.
        stop_after_resume_s=None,
        aircraft=AircraftInit(as_triple(start), float(heading), v_a),
        object=replace(
            ObjectSpec(),
            position_ned=as_triple(object_start),
            velocity_ned=as_triple(v_o),
            safety_radius_m=model.safety_radius_m,
        ),
        sensor=replace(
            SensorSpec(),
            mode="virtual" if mode == "virtual" else "camera",
            cameras=model.rigs.get(mode, ()),
            feature_noise=model.feature_noise,
            delay_s=round(delay / 0.04) * 0.04,  # whole camera periods (25 Hz)
            miss_probability=p_miss,
            target_snr=model.target_snr,
        ),
    )
    cpa, cpa_time = cpa_no_avoid(scenario)
    to_sphere, needed = time_to_sphere(scenario), escape_time(scenario, cpa)
    sensing_from = _sensing_from(scenario)
    to_closest = max(0.0, cpa_time - sensing_from)
    seen = first_in_view(scenario, to_closest)
    params = {
        "class": class_name,
        "seed": seed,
        "heading_deg": math.degrees(heading),
        "time_to_collision_s": T,
        "object_speed_mps": speed,
        "speed_ratio": speed / v_a,
        "bearing_deg": math.degrees(bearing),
        "climb_deg": math.degrees(climb),
        "detection_range_m": float(np.linalg.norm(object_start - start)),
        "miss_target_m": miss,
        "sensor_mode": mode,
        "delay_s": scenario.sensor.delay_s,
        "miss_probability": p_miss,
        "cpa_no_avoid_m": cpa,
        "cpa_no_avoid_time_s": cpa_time,
        "time_to_sphere_s": to_sphere,
        "time_to_closest_s": to_closest,
        "escape_time_s": needed,
        # Expected from the geometry (straight, level flight; the first image reaching the
        # avoider a delay after the object enters the view): the run replaces both with
        # its first detection (sim.montecarlo), which attitude and missed detections move.
        "first_in_view_s": seen,
        "outside_coverage": bool(math.isinf(seen)),
    }
    first_image = sensing_from + seen + scenario.sensor.delay_s
    snr = scenario.sensor.target_snr
    if scenario.sensor.mode == "camera" and snr is not None:  # the frame that confirms it
        first_image += (frames_to_confirm(snr) - 1) / scenario.sensor.rate_hz
    params["unavoidable"] = is_unavoidable(
        scenario, straight_detection_state(scenario, first_image)
    )
    return scenario, params
