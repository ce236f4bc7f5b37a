"""Validated, frozen settings of the VPC avoider, loadable from YAML.

Units: SI and radians in the object; the YAML may give angles in degrees where the key ends
in ``_deg``. Every field is checked at load and a bad value raises :class:`ConfigError`
naming the field and its allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import yaml

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.vehicle import (
    DEFAULT_GRAVITY_MPS2,
    DEFAULT_MASS_KG,
    hover_thrust_n,
)

#: State order of the process model (19): x = [ψ, v_z, ω_z, σ, γ].
STATE_NAMES = ("psi", "v_z", "omega_z", "sigma", "gamma")
#: Control order: u = [u_T, u_ω].
CONTROL_NAMES = ("thrust", "yaw_rate")
N_STATES = 5
N_CONTROLS = 2

SolverMode = Literal["converged", "rti"]
Globalization = Literal["line_search", "none"]
LostBehaviour = Literal["hold", "resume"]
ReferenceMode = Literal["first_detection", "fixed"]
SideSelection = Literal["position", "los_rate"]


def _require(condition: bool, name: str, allowed: str, value: object) -> None:
    if not condition:
        raise ConfigError(f"{name} = {value!r} is out of range: allowed {allowed}")


@dataclass(frozen=True)
class ModelSettings:
    """Process model (9)–(11), (16)–(17). v_z is positive down (body FRD)."""

    mass_kg: float = DEFAULT_MASS_KG
    gravity_mps2: float = DEFAULT_GRAVITY_MPS2
    yaw_damping: float = 5.9  # λ of eq. (10), 1/s
    reference_range_m: float = 2.0  # r*, used in place of the unknown range
    forward_speed_mps: float = 0.2  # v_x, passed as a parameter (eq. 19 note)

    def validate(self) -> None:
        _require(self.mass_kg > 0, "model.mass_kg", "> 0", self.mass_kg)
        _require(self.gravity_mps2 > 0, "model.gravity_mps2", "> 0", self.gravity_mps2)
        _require(self.yaw_damping > 0, "model.yaw_damping", "> 0", self.yaw_damping)
        _require(
            self.reference_range_m > 0, "model.reference_range_m", "> 0", self.reference_range_m
        )
        _require(
            0 <= self.forward_speed_mps <= 20,
            "model.forward_speed_mps",
            "[0, 20]",
            self.forward_speed_mps,
        )

    @property
    def hover_thrust_n(self) -> float:
        """Thrust that balances gravity, m·g (N)."""
        return hover_thrust_n(self.mass_kg, self.gravity_mps2)


@dataclass(frozen=True)
class CostSettings:
    """Diagonal weights of (22)–(23); thrust is penalised as deviation from hover."""

    q_diag: tuple[float, ...] = (0.5, 2.0, 0.1, 40.0, 40.0)
    r_diag: tuple[float, ...] = (2.0, 0.5)
    p_diag: tuple[float, ...] = (1.0, 4.0, 0.2, 80.0, 80.0)

    def validate(self) -> None:
        for name, values, n, strict in (
            ("cost.q_diag", self.q_diag, N_STATES, True),
            ("cost.r_diag", self.r_diag, N_CONTROLS, False),
            ("cost.p_diag", self.p_diag, N_STATES, False),
        ):
            _require(len(values) == n, name, f"{n} entries", values)
            ok = all(math.isfinite(v) and (v > 0 if strict else v >= 0) for v in values)
            _require(ok, name, "all > 0 (Q ≻ 0)" if strict else "all ≥ 0", values)


@dataclass(frozen=True)
class BoundSettings:
    """Constraint domain (24a–c)."""

    sigma_min: float = math.radians(20.0)
    sigma_max: float = math.radians(160.0)
    gamma_min: float = -math.inf
    gamma_max: float = math.inf
    # Thrust bounds as fractions of hover thrust m·g, so that they follow the mass.
    thrust_min_ratio: float = 0.8
    thrust_max_ratio: float = 1.2
    yaw_rate_cmd_min: float = -0.8
    yaw_rate_cmd_max: float = 0.8
    v_z_min: float = -0.4
    v_z_max: float = 0.4
    omega_z_min: float = -0.8
    omega_z_max: float = 0.8

    def validate(self) -> None:
        _require(
            0 < self.sigma_min < self.sigma_max < math.pi,
            "bounds.sigma_min/sigma_max",
            "0 < sigma_min < sigma_max < π",
            (self.sigma_min, self.sigma_max),
        )
        for lo, hi, name in (
            (self.gamma_min, self.gamma_max, "gamma"),
            (self.yaw_rate_cmd_min, self.yaw_rate_cmd_max, "yaw_rate_cmd"),
            (self.v_z_min, self.v_z_max, "v_z"),
            (self.omega_z_min, self.omega_z_max, "omega_z"),
        ):
            _require(
                lo < hi and not math.isnan(lo) and not math.isnan(hi),
                f"bounds.{name}_min/max",
                "min < max",
                (lo, hi),
            )
        _require(
            0 <= self.thrust_min_ratio < 1 < self.thrust_max_ratio <= 5,
            "bounds.thrust_min_ratio/thrust_max_ratio",
            "0 ≤ min < 1 < max ≤ 5 (fractions of hover thrust: they must bracket hover)",
            (self.thrust_min_ratio, self.thrust_max_ratio),
        )
        # Hover with no yaw rate and no vertical speed must stay admissible: the cruise and
        # hold loops command it, and a bound that excludes it pins the command off zero.
        for lo, hi, name in (
            (self.yaw_rate_cmd_min, self.yaw_rate_cmd_max, "yaw_rate_cmd"),
            (self.v_z_min, self.v_z_max, "v_z"),
            (self.omega_z_min, self.omega_z_max, "omega_z"),
        ):
            _require(lo < 0 < hi, f"bounds.{name}_min/max", "min < 0 < max", (lo, hi))


@dataclass(frozen=True)
class SolverSettings:
    """Discretisation and the Gauss–Newton SQP."""

    horizon: int = 10  # N, read-only at run time
    sample_time_s: float = 0.04  # Ts, read-only at run time
    rk4_substeps: int = 1
    mode: SolverMode = "converged"
    kkt_tolerance: float = 1e-6
    max_iterations: int = 15
    globalization: Globalization = "line_search"  # converged mode: backtracking on a merit

    def validate(self) -> None:
        _require(1 <= self.horizon <= 200, "solver.horizon", "1…200", self.horizon)
        _require(
            0 < self.sample_time_s <= 1.0, "solver.sample_time_s", "(0, 1] s", self.sample_time_s
        )
        _require(1 <= self.rk4_substeps <= 20, "solver.rk4_substeps", "1…20", self.rk4_substeps)
        _require(
            self.mode in ("converged", "rti"), "solver.mode", "'converged' or 'rti'", self.mode
        )
        _require(0 < self.kkt_tolerance < 1, "solver.kkt_tolerance", "(0, 1)", self.kkt_tolerance)
        _require(
            1 <= self.max_iterations <= 100, "solver.max_iterations", "1…100", self.max_iterations
        )
        _require(
            self.globalization in ("line_search", "none"),
            "solver.globalization",
            "'line_search' or 'none'",
            self.globalization,
        )


@dataclass(frozen=True)
class AvoidanceSettings:
    """Mode logic CRUISE → AVOID → RESUME and the choice of reference features."""

    reference_mode: ReferenceMode = "first_detection"
    sigma_ref: float = math.radians(80.0)  # σ*; mirrored to the object's side if automatic
    gamma_ref: float = math.radians(110.0)  # γ*; sign taken from the object's side if automatic
    side_selection: SideSelection = "los_rate"  # how the spiral's side is chosen
    engage_window_s: float = 0.4  # detections collected before engaging (LOS-rate estimate)
    los_rate_threshold: float = 0.01  # rad/s; slower LOS rotation falls back to position
    # On a collision course (LOS rate below the threshold) an object ahead at a bearing
    # |γ| above this is crossing faster than the aircraft: pass behind it (π/2 = never).
    pass_behind_bearing: float = math.radians(40.0)
    # On a collision course an object aft of this bearing |γ| (closing from behind) is put
    # on the other side: the turn goes through the tail, away from it, and changes the line
    # of sight's cross velocity by v(sin β₀ + sin β) instead of v|sin β₀ − sin β| (β: the
    # angle off "directly away"). π = never.
    mirror_aft_bearing: float = math.radians(120.0)
    # Within this of the nose (γ) or the horizon (σ), averaged over the engage window, the
    # side is a fixed preference (object left: turn right; object below: pass above).
    side_deadband: float = math.radians(3.0)
    # Never turn towards the object: |γ*| is at least its first bearing |γ₀| plus this margin
    # (an object seen aft, e.g. overtaking, is kept further aft), but at most max_gamma_ref.
    turn_away_margin: float = math.radians(40.0)
    max_gamma_ref: float = math.radians(150.0)
    # Likewise |σ* − π/2| is at least the object's first |σ₀ − π/2| less the allowance (the
    # paper's σ* brings a nearby object a little towards the horizon), up to the maximum.
    sigma_toward_allowance: float = math.radians(15.0)
    max_sigma_ref_offset: float = math.radians(60.0)
    # An object first seen aft of the beam cannot be out-turned: at least this |σ* − π/2|.
    aft_sigma_ref_offset: float = math.radians(30.0)
    # An object first seen at the edge of a view limited in azimuth (a forward camera) —
    # less than edge_entry_depth inside it, or beyond its margin — has just come in from the
    # side, often late and close, and the turn cannot out-run it: |σ* − π/2| is then at
    # least |σ₀ − π/2| plus this margin — the vertical escape, away from the object's side
    # of the horizon, instead of the allowance towards it.
    limited_view_sigma_margin: float = math.radians(30.0)
    edge_entry_depth: float = math.radians(5.0)
    # Such an edge entry is also escaped vertically, whatever the view lets σ* do: the
    # aircraft climbs (the object at or below the horizon) or descends at full rate until it
    # is this far from the altitude held before, stays at least that far while avoiding and
    # flies on there. Range is unknown: this is the separation wanted (≥ the safety
    # radius). 0: off.
    edge_escape_altitude_m: float = 0.6
    # The vertical-speed loop (1/s) of the escape and of the altitude guard: stiff, so that
    # the thrust bound, not the loop, sets how fast it reaches the v_z bound or brakes a
    # descent (the cruise loop's 2/s takes ~0.5 s: the guard overshot the floor by 4 cm).
    escape_vertical_speed_gain: float = 8.0
    # The forward speed during the escape, until the object is lost at the view's edge or
    # the stop, as a multiple of model.forward_speed_mps: −1 backs off at cruise speed (the
    # object came in ahead: backing off takes away the aircraft's share of the closing
    # speed and turns it into separation), 0 stops, 1 flies on. Also HOLD's after a loss
    # over the view's top or bottom edge while the object was forward of the beam.
    edge_escape_speed_ratio: float = -1.0
    # An edge entry at a side (azimuth) edge is close, late and still closing: for
    # edge_sidestep_s from its first detection the aircraft also steps sideways away from
    # it, at edge_sidestep_speed_ratio × model.forward_speed_mps × |sin γ₀| (the lateral
    # part of the direction straight away from the object). With the back-off, pitch and
    # roll both turn the closing speed into separation. 0: off.
    edge_sidestep_speed_ratio: float = 1.5
    edge_sidestep_s: float = 1.0
    # An object lost over the top or bottom edge of a limited view is above or below, out of
    # sight, and may still be closing (one descending onto the aircraft from above): HOLD
    # then flies this much further from it vertically than the altitude it would fly on at
    # (inside the altitude band). 0: off.
    lost_edge_escape_altitude_m: float = 0.6
    # An object lost at a side (azimuth) edge of a limited view is passing beside or behind,
    # out of sight, and may still be closing (a climber or crosser faster than the
    # aircraft): HOLD flies on past it, away from its last bearing, at this multiple of
    # model.forward_speed_mps (1: the cruise speed).
    lost_edge_speed_ratio: float = 2.0
    # An object first seen at least side_escape_bearing off the nose (|γ₀|) where the view
    # is not limited in azimuth (the virtual point, a rig seeing every azimuth) is escaped
    # vertically from its engagement on, as an edge entry is (edge_escape_altitude_m, away
    # from the object's side as σ*): vertical motion is across a near-horizontal line of
    # sight at once, whatever the range, where the spiral's turn takes seconds. Unless its
    # line of sight already turns aft (it passes behind), the aircraft also backs off
    # (edge_escape_speed_ratio) while the object is forward of the beam, for at most
    # side_escape_backoff_s; the constant-bearing watch starts again then. π: off.
    side_escape_bearing: float = math.radians(20.0)
    side_escape_backoff_s: float = 2.0
    # While avoiding, a line of sight turning slower than constant_bearing_rate (rad/s) over
    # constant_bearing_window_s, measured from constant_bearing_settle_s after engaging, is
    # a collision course: γ* changes side (once). J_OPT ≤ ε stops only after that verdict.
    constant_bearing_rate: float = 0.03
    constant_bearing_window_s: float = 2.0
    constant_bearing_settle_s: float = 2.0
    switch_side_on_constant_bearing: bool = True
    # With a view limited in azimuth the switch goes across the nose, so it is made only for
    # an object first seen at least this far off the nose (come in from the side: a crossing
    # object, whose collision bearing atan(k) is ≥ 25° from k ≈ 0.47 of the aircraft's
    # speed, passed behind); one first seen nearer the nose (head-on, climbing or descending
    # onto the aircraft) would be met in the turn, and the view is given up instead.
    limited_view_switch_bearing: float = math.radians(25.0)
    stop_threshold: float = 0.6  # ε on J_OPT
    min_avoid_time_s: float = 2.0  # J_OPT ≤ ε is only a stop after this long in AVOID
    lost_feature_timeout_s: float = 0.5  # predict the feature with the model this long
    on_feature_lost: LostBehaviour = "hold"
    max_hold_s: float = 5.0  # HOLD (feature lost) never lasts longer: stop and resume
    max_feature_losses: int = 3  # the next loss in one engagement stops (no chatter)
    # After a stop, ignore detections this long (not after stopped_passed_out_of_view: that
    # object was not seen for max_hold_s, and one seen again then has not passed).
    rearm_delay_s: float = 5.0
    # With a view limited in azimuth, an object lost at the view's edge and not seen again
    # (stopped_passed_out_of_view) need not have gone: a slower crosser turned away from is
    # still crossing the old course. After re-arming, CRUISE first looks: it turns to the
    # old heading plus return_look_angle towards the side of the old course the object's
    # last bearing was on (its world bearing, not its γ: RESUME turned away), holds that
    # return_look_s (the view sweeps where the object would now be; a detection engages as
    # any other), then flies the old heading. 0 (either): off. Detections that stopped at
    # the view's top edge before the engagement window completed: back off for
    # return_look_s at edge_escape_speed_ratio instead (the top-edge look; 0 s: off),
    # which pitches the view up; at its bottom edge, speed up to lost_edge_speed_ratio for
    # return_look_s (the bottom-edge look), which pitches it down.
    return_look_angle: float = math.radians(60.0)
    return_look_s: float = 2.0
    # While a look turns and holds its heading (the return look, and the look when
    # detections stop at a side edge before the engagement window completes, event
    # edge_look), the aircraft flies at this fraction of the held forward speed (0: turns
    # on the spot; 1: at cruise speed). Neither end is safer on the forward-camera draws:
    # slower keeps an object that closed from beside and behind out of view from being
    # flown into, faster keeps one dead astern from catching up (docs/math.md, "Stop").
    return_look_speed_ratio: float = 1.0
    # With a view limited in azimuth, J_OPT ≤ ε can come with the object still closing: on
    # a constant bearing inside the view, its σ brought to σ* by its own approach. RESUME
    # flies on at the altitude the engagement reached; after re-arming, CRUISE turns back to
    # the old heading at once but keeps that altitude altitude_return_delay_s longer before
    # returning to the old one — where the object, out of sight, may now be (0: at once).
    # The same after an object was lost at the view's edge for good, when it was last seen
    # below the horizon and the return would descend (not above and climbing: docs/math.md).
    altitude_return_delay_s: float = 5.0
    # After an engagement, an object aft of the beam drifting further aft (being left behind)
    # does not engage again; one closing, or seen forward of the beam, still does.
    ignore_passed_objects: bool = True
    max_avoid_time_s: float = 30.0  # AVOID/HOLD never lasts longer: stop and resume
    # Altitude envelope (m above the NED origin, −z) the avoider never leaves: outside it the
    # VPC's thrust is replaced by the altitude hold towards the nearest edge.
    min_altitude_m: float = 0.3
    max_altitude_m: float = 50.0
    max_altitude_excursion_m: float = 3.0  # nor further than this from the held altitude
    altitude_guard_lead_s: float = 1.0  # the guard acts on the altitude this far ahead too
    max_feature_lead_s: float = 0.5  # features stamped further ahead of the state: rejected
    # Image-delay compensation (core.vpc.delay): each new feature is predicted from its
    # image stamp to the control time with the model and the commands issued since.
    delay_compensation: bool = True
    max_compensated_delay_s: float = 0.5  # command history kept; older features: as they are
    # With it on, the VPC's initial ω_z is the compensator's too (the state part of the
    # Smith predictor): eq. (10) run on the commands issued plus the estimate's offset from
    # it, low-passed with this time constant, so the estimate's noise (its yaw
    # differentiated) does not reach every solve while a lasting offset (another yaw
    # damping, a yaw disturbance) still does. 0: the estimate as it is.
    yaw_rate_observer_s: float = 0.5
    # Evasion (core.vpc.object_motion, core.vpc.evasion): while engaged or resuming, the
    # object's position and velocity are estimated from the lines of sight of the last
    # evasion_window_s and the aircraft's own motion (bearings only). When that estimate is
    # good in range (observable only through the aircraft's own manoeuvre) to
    # evasion_max_range_error_ratio and in velocity to evasion_max_velocity_error_mps —
    # its errors no smaller than evasion_bearing_noise gives — and predicts
    # that, flying on as it flies now, the aircraft passes within evasion_guard_radius_m
    # in the next evasion_horizon_s, it flies the velocity predicted to keep the object
    # furthest away — at evasion_speed_ratio × cruise speed in one of 16 directions or
    # hovering, level, climbing or descending — until that closest approach has passed.
    evasion: bool = True
    evasion_guard_radius_m: float = 0.8
    evasion_horizon_s: float = 6.0
    evasion_window_s: float = 3.0
    evasion_max_range_error_ratio: float = 0.2  # the range's relative error (object_motion)
    evasion_max_velocity_error_mps: float = 0.1
    evasion_speed_ratio: float = 1.0
    evasion_response_s: float = 0.4  # the aircraft's velocity response the planner assumes
    evasion_bearing_noise: float = math.radians(0.15)  # 1σ, the least error a fit is given
    # Sensor coverage (24a): level-frame boxes [σ_min, σ_max, γ_min, γ_max] (rad, 4 numbers
    # per box, see core.coverage) the camera rig sees; the prediction's σ, γ are bounded to
    # the box that holds the feature and s* is kept inside it. The default box is the whole
    # sphere (the paper's virtual point): no view constraint.
    coverage: tuple[float, ...] = (0.0, math.pi, -math.pi, math.pi)
    # Cruise / resume: hold the pre-detection heading, altitude and forward speed.
    heading_gain: float = 1.0  # yaw-rate command per rad of heading error, 1/s
    altitude_gain: float = 1.0  # v_z reference per m of altitude error, 1/s
    vertical_speed_gain: float = 2.0  # acceleration per m/s of v_z error, 1/s

    def validate(self) -> None:
        _require(
            self.reference_mode in ("first_detection", "fixed"),
            "avoidance.reference_mode",
            "'first_detection' or 'fixed'",
            self.reference_mode,
        )
        _require(
            0 < self.sigma_ref < math.pi and not math.isclose(self.sigma_ref, math.pi / 2),
            "avoidance.sigma_ref",
            "(0, π), ≠ π/2 (divergent spiral)",
            self.sigma_ref,
        )
        _require(abs(self.gamma_ref) <= math.pi, "avoidance.gamma_ref", "[−π, π]", self.gamma_ref)
        _require(
            0 <= self.turn_away_margin <= math.pi,
            "avoidance.turn_away_margin",
            "[0, π] rad",
            self.turn_away_margin,
        )
        _require(
            abs(self.gamma_ref) <= self.max_gamma_ref <= math.pi,
            "avoidance.max_gamma_ref",
            "[|γ*|, π] rad",
            self.max_gamma_ref,
        )
        _require(
            self.max_altitude_excursion_m > 0,
            "avoidance.max_altitude_excursion_m",
            "> 0 m",
            self.max_altitude_excursion_m,
        )
        _require(
            self.altitude_guard_lead_s >= 0,
            "avoidance.altitude_guard_lead_s",
            "≥ 0 s",
            self.altitude_guard_lead_s,
        )
        _require(self.max_hold_s >= 0, "avoidance.max_hold_s", "≥ 0 s", self.max_hold_s)
        _require(
            0 < self.escape_vertical_speed_gain < math.inf,
            "avoidance.escape_vertical_speed_gain",
            "> 0 1/s",
            self.escape_vertical_speed_gain,
        )
        _require(
            -1.0 <= self.edge_escape_speed_ratio <= 1.0,
            "avoidance.edge_escape_speed_ratio",
            "[−1, 1] (a multiple of the cruise speed)",
            self.edge_escape_speed_ratio,
        )
        _require(
            0 <= self.return_look_angle <= math.pi,
            "avoidance.return_look_angle",
            "[0, π] rad (0: off)",
            self.return_look_angle,
        )
        _require(
            0 <= self.return_look_s < math.inf,
            "avoidance.return_look_s",
            "≥ 0 s (0: off)",
            self.return_look_s,
        )
        _require(
            0 <= self.return_look_speed_ratio <= 1.0,
            "avoidance.return_look_speed_ratio",
            "in [0, 1] (0: the look turns on the spot)",
            self.return_look_speed_ratio,
        )
        _require(
            0 <= self.altitude_return_delay_s < math.inf,
            "avoidance.altitude_return_delay_s",
            "≥ 0 s (0: at once)",
            self.altitude_return_delay_s,
        )
        _require(
            0 <= self.edge_sidestep_speed_ratio <= 2.0,
            "avoidance.edge_sidestep_speed_ratio",
            "[0, 2] (a multiple of the cruise speed; 0: off)",
            self.edge_sidestep_speed_ratio,
        )
        _require(
            0 <= self.edge_sidestep_s < math.inf,
            "avoidance.edge_sidestep_s",
            "≥ 0 s",
            self.edge_sidestep_s,
        )
        _require(
            0 <= self.side_escape_bearing <= math.pi,
            "avoidance.side_escape_bearing",
            "[0, π] rad (π: off)",
            self.side_escape_bearing,
        )
        _require(
            0 <= self.side_escape_backoff_s < math.inf,
            "avoidance.side_escape_backoff_s",
            "≥ 0 s",
            self.side_escape_backoff_s,
        )
        _require(
            0 <= self.edge_escape_altitude_m < math.inf,
            "avoidance.edge_escape_altitude_m",
            "≥ 0 m (0: off)",
            self.edge_escape_altitude_m,
        )
        _require(
            0 <= self.lost_edge_escape_altitude_m < math.inf,
            "avoidance.lost_edge_escape_altitude_m",
            "≥ 0 m",
            self.lost_edge_escape_altitude_m,
        )
        _require(
            1.0 <= self.lost_edge_speed_ratio <= 3.0,
            "avoidance.lost_edge_speed_ratio",
            "[1, 3] (a multiple of the cruise speed)",
            self.lost_edge_speed_ratio,
        )
        for name, low in (
            ("evasion_guard_radius_m", 0.0),
            ("evasion_horizon_s", 0.0),
            ("evasion_window_s", 0.0),
            ("evasion_max_velocity_error_mps", 0.0),
            ("evasion_max_range_error_ratio", 0.0),
        ):
            value = getattr(self, name)
            _require(low < value < math.inf, f"avoidance.{name}", "> 0, finite", value)
        _require(
            0 <= self.evasion_speed_ratio <= 3.0,
            "avoidance.evasion_speed_ratio",
            "[0, 3] (a multiple of the cruise speed)",
            self.evasion_speed_ratio,
        )
        _require(
            0 <= self.evasion_bearing_noise < math.pi,
            "avoidance.evasion_bearing_noise",
            "[0, π) rad",
            self.evasion_bearing_noise,
        )
        _require(
            0 <= self.evasion_response_s < math.inf,
            "avoidance.evasion_response_s",
            "≥ 0 s",
            self.evasion_response_s,
        )
        from spherical_vpc_ros.core.coverage import boxes_from_flat  # (imports the camera)

        try:
            boxes_from_flat(self.coverage)
        except ConfigError as error:
            raise ConfigError(f"avoidance.coverage = {self.coverage!r}: {error}") from None
        _require(
            self.max_feature_losses >= 0,
            "avoidance.max_feature_losses",
            "≥ 0",
            self.max_feature_losses,
        )
        _require(
            0 <= self.side_deadband <= math.pi / 4,
            "avoidance.side_deadband",
            "[0, π/4] rad",
            self.side_deadband,
        )
        for name in (
            "sigma_toward_allowance",
            "edge_entry_depth",
            "limited_view_sigma_margin",
            "limited_view_switch_bearing",
        ):
            value = getattr(self, name)
            _require(0 <= value <= math.pi / 2, f"avoidance.{name}", "[0, π/2] rad", value)
        _require(
            abs(math.pi / 2 - self.sigma_ref) <= self.max_sigma_ref_offset < math.pi / 2,
            "avoidance.max_sigma_ref_offset",
            "[|σ* − π/2|, π/2) rad",
            self.max_sigma_ref_offset,
        )
        _require(
            abs(math.pi / 2 - self.sigma_ref)
            <= self.aft_sigma_ref_offset
            <= self.max_sigma_ref_offset,
            "avoidance.aft_sigma_ref_offset",
            "[|σ* − π/2|, max_sigma_ref_offset] rad",
            self.aft_sigma_ref_offset,
        )
        for name in ("constant_bearing_rate", "constant_bearing_settle_s"):
            _require(getattr(self, name) >= 0, f"avoidance.{name}", "≥ 0", getattr(self, name))
        _require(
            self.constant_bearing_window_s > 0,
            "avoidance.constant_bearing_window_s",
            "> 0 s",
            self.constant_bearing_window_s,
        )
        _require(
            self.stop_threshold > 0, "avoidance.stop_threshold", "> 0 (ε)", self.stop_threshold
        )
        _require(
            self.side_selection in ("position", "los_rate"),
            "avoidance.side_selection",
            "'position' or 'los_rate'",
            self.side_selection,
        )
        _require(
            self.los_rate_threshold >= 0,
            "avoidance.los_rate_threshold",
            "≥ 0 rad/s",
            self.los_rate_threshold,
        )
        _require(
            0 <= self.pass_behind_bearing <= math.pi / 2,
            "avoidance.pass_behind_bearing",
            "[0, π/2] rad",
            self.pass_behind_bearing,
        )
        _require(
            math.pi / 2 <= self.mirror_aft_bearing <= math.pi,
            "avoidance.mirror_aft_bearing",
            "[π/2, π] rad",
            self.mirror_aft_bearing,
        )
        _require(
            self.max_avoid_time_s > 0, "avoidance.max_avoid_time_s", "> 0 s", self.max_avoid_time_s
        )
        _require(
            self.min_altitude_m < self.max_altitude_m,
            "avoidance.min_altitude_m",
            "< avoidance.max_altitude_m",
            self.min_altitude_m,
        )
        for name in (
            "min_avoid_time_s",
            "lost_feature_timeout_s",
            "rearm_delay_s",
            "engage_window_s",
            "max_feature_lead_s",
            "max_compensated_delay_s",
            "yaw_rate_observer_s",
        ):
            value = getattr(self, name)
            _require(value >= 0 and math.isfinite(value), f"avoidance.{name}", "≥ 0 s", value)
        _require(
            self.on_feature_lost in ("hold", "resume"),
            "avoidance.on_feature_lost",
            "'hold' or 'resume'",
            self.on_feature_lost,
        )
        for name in ("heading_gain", "altitude_gain", "vertical_speed_gain"):
            value = getattr(self, name)
            _require(value > 0, f"avoidance.{name}", "> 0", value)


@dataclass(frozen=True)
class VpcSettings:
    """Everything the VPC avoider needs, validated on construction."""

    model: ModelSettings = field(default_factory=ModelSettings)
    cost: CostSettings = field(default_factory=CostSettings)
    bounds: BoundSettings = field(default_factory=BoundSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    avoidance: AvoidanceSettings = field(default_factory=AvoidanceSettings)

    def __post_init__(self) -> None:
        for part in (self.model, self.cost, self.bounds, self.solver, self.avoidance):
            part.validate()

    @property
    def thrust_bounds_n(self) -> tuple[float, float]:
        """(u_T min, u_T max) of (24b) in N: the bound ratios times hover thrust."""
        hover = self.model.hover_thrust_n
        return self.bounds.thrust_min_ratio * hover, self.bounds.thrust_max_ratio * hover

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The nested mapping :meth:`from_dict` reads (tuples as lists): what parameter
        files and recorded provenance hold."""
        out: dict[str, dict[str, Any]] = {}
        for section in fields(self):
            part = getattr(self, section.name)
            values = {f.name: getattr(part, f.name) for f in fields(part)}
            out[section.name] = {
                k: list(v) if isinstance(v, tuple) else v for k, v in values.items()
            }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> VpcSettings:
        """Build from a nested mapping (YAML); keys ending in ``_deg`` are converted."""
        data = dict(data or {})
        sections = {f.name: f for f in fields(cls)}
        unknown = set(data) - set(sections)
        if unknown:
            raise ConfigError(
                f"unknown VPC settings sections {sorted(unknown)}; allowed {sorted(sections)}"
            )
        defaults = cls()
        built = {
            name: _section_from_dict(name, getattr(defaults, name), data.get(name) or {})
            for name in sections
        }
        return cls(**built)

    @classmethod
    def from_yaml(cls, path: str | Path) -> VpcSettings:
        """Load from a YAML file with the sections model, cost, bounds, solver, avoidance."""
        with open(path, encoding="utf-8") as stream:
            return cls.from_dict(yaml.safe_load(stream))

    def with_overrides(self, **sections: dict[str, Any]) -> VpcSettings:
        """A copy with some fields of some sections replaced (validated again)."""
        changed = {
            name: _section_from_dict(name, getattr(self, name), values)
            for name, values in sections.items()
        }
        return replace(self, **changed)


def _section_from_dict(section: str, default: Any, values: dict[str, Any]) -> Any:
    allowed = {f.name: f for f in fields(default)}
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        name = key[:-4] if key.endswith("_deg") else key
        if name not in allowed:
            raise ConfigError(f"unknown setting {section}.{key}; allowed {sorted(allowed)}")
        current = getattr(default, name)
        if key.endswith("_deg"):
            if isinstance(current, tuple):
                value = tuple(math.radians(float(v)) for v in value)
            else:
                value = math.radians(float(value))
        try:
            if isinstance(current, tuple):
                value = tuple(float(v) for v in value)
            elif isinstance(current, bool):
                value = bool(value)
            elif isinstance(current, int):
                if float(value) != int(value):
                    raise ValueError
                value = int(value)
            elif isinstance(current, float):
                value = float(value)
        except (TypeError, ValueError) as error:
            raise ConfigError(
                f"{section}.{key} = {value!r} has the wrong type; expected "
                f"{type(current).__name__}"
            ) from error
        kwargs[name] = value
    return replace(default, **kwargs)
