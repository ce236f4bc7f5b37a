"""The avoider: mode logic CRUISE → AVOID → RESUME around the VPC solver (paper §IV-A).

* CRUISE – no object: hold the flight condition (heading, altitude, forward speed) captured
  at the first state, or the one RESUME returned to; drift from it is corrected.
* AVOID – the object is seen: after ``engage_window_s`` of detections the references s* are
  chosen on one side (σ* ≠ π/2 mirrored to the object's vertical side, |γ*| ≥ π/2 for a
  divergent spiral), ψ* is the heading at detection, and the VPC flies the spiral. The
  lateral side is the object's side at first detection (``position``, the paper's rule) or,
  by default (``los_rate``), the sense in which the line of sight turns in the world during
  the window — the rule of the road: a line of sight turning right keeps the object on the
  right (turn left, pass behind it), one turning left keeps it on the left. For a static
  object both rules agree; for a crossing object ``position`` can turn the aircraft into
  the object's path. A line of sight turning slower than ``los_rate_threshold`` falls back
  to ``position``. Beyond the paper: s* never turns the aircraft towards the object
  (|γ*| ≥ |γ₀| + margin, σ* not much nearer the horizon than σ₀), and a constant world
  bearing on the first window after settling (a faster object keeping pace,
  :mod:`.bearing_monitor`) moves γ* to the other side once. It stops the first time
  J_OPT ≤ ε once avoidance has engaged for ``min_avoid_time_s``, J_OPT has been above ε
  (J starts large) and that window has been judged. Vertical escapes (beyond the paper):
  an object first seen at a limited view's edge (the *edge escape*) or, where every
  azimuth is seen, one first seen off the nose (the *side escape*) is climbed or descended
  away from at once — from that first detection (the side escape with a rig from its
  engagement) — and backed off from (the side escape from its engagement, while the
  object is forward of the beam); an edge entry at a side edge also steps sideways away
  from it for ``edge_sidestep_s``.
* HOLD – the feature has been lost for longer than ``lost_feature_timeout_s`` (after being
  predicted with the model until then) and ``on_feature_lost = hold``: stop forward motion,
  hold altitude and heading until it is seen again (then AVOID resumes) — for at most
  ``max_hold_s``, and at most ``max_feature_losses`` times an engagement; then RESUME.
* RESUME – after the stop: return to the flight condition held before detection; new
  detections are ignored for ``rearm_delay_s``, then CRUISE, where an object being left
  behind (aft and drifting aft, ``ignore_passed_objects``) does not engage again. After an
  object was lost at the edge of a view limited in azimuth for good, it is not ignored —
  seen again while RESUME flies on, it has not passed, and its window engages — and CRUISE
  first looks towards the side of the old course it was last on (the *return look*,
  ``return_look_angle``) before it flies the old heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import TypeGuard

import numpy as np

from spherical_vpc_ros.core.angles import wrap_scalar
from spherical_vpc_ros.core.coverage import CoverageBox, box_for, limited_coverage
from spherical_vpc_ros.core.sphere import reduced_feature_rates
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.bearing_monitor import BearingMonitor
from spherical_vpc_ros.core.vpc.delay import DelayCompensator
from spherical_vpc_ros.core.vpc.evasion import Evasion, EvasionGuard
from spherical_vpc_ros.core.vpc.reference_choice import (
    WindowSample,
    aft_drift,
    choose_references,
    line_of_sight_turns_aft,
    object_below,
)
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.core.vpc.solver import SolveResult, VpcSolver

#: A feature lost this close to (or beyond) its coverage box's edge has left the view (rad).
VIEW_EDGE = math.radians(6.0)
#: The stops after which the return look looks for the object in a view limited in
#: azimuth: lost at its edge and not seen again (a J_OPT stop or a time bound saw it last
#: inside the view; RESUME turns away from it then, and a look found it again on most
#: such runs for nothing: twice the median extra path).
LOOK_STOPS = ("stopped_passed_out_of_view",)
#: How near the return look's heading (rad) counts as looking along it.
LOOK_HEADING_TOLERANCE = math.radians(5.0)
#: How far the view bounds are widened around a feature that has drifted to their edge (rad).
VIEW_SLACK = math.radians(3.0)


#: Inside a limited view, s* must move the object at least this far away from the nose or
#: the horizon (rad); a view that allows less (the object already at its edge) is given up.
MIN_VIEW_ESCAPE = math.radians(15.0)


def _limited(view: CoverageBox | None) -> TypeGuard[CoverageBox]:
    """Is ``view`` a view limited in azimuth (e.g. a forward camera's)? None: no view."""
    return view is not None and not view.full_circle


def _turns_away(feature: FeatureMeasurement, reference: tuple[float, float]) -> bool:
    """Does s* = ``reference`` move the object ≥ MIN_VIEW_ESCAPE away from the nose (|γ|)
    or from the horizon (|σ − π/2|)?"""
    sigma_ref, gamma_ref = reference
    azimuth = abs(wrap_scalar(gamma_ref)) - abs(wrap_scalar(feature.gamma))
    vertical = abs(sigma_ref - math.pi / 2) - abs(feature.sigma - math.pi / 2)
    return max(azimuth, vertical) >= MIN_VIEW_ESCAPE


class Mode(str, Enum):
    """Avoider modes (published as their lower-case names)."""

    CRUISE = "cruise"
    AVOID = "avoid"
    HOLD = "hold"
    RESUME = "resume"


@dataclass(frozen=True)
class FlightCondition:
    """The flight condition to hold or resume: heading (rad, NED), altitude as NED z (m),
    forward speed (m/s)."""

    yaw: float
    down: float
    forward_speed: float


@dataclass(frozen=True)
class AvoiderOutput:
    """One step's command and diagnostics.

    ``thrust_n`` and ``yaw_rate_cmd`` are the VPC controls u = [u_T, u_ω];
    ``forward_speed_ref`` / ``lateral_speed_ref`` are the references of the lateral LQRIs.
    """

    time_s: float
    mode: Mode
    thrust_n: float
    yaw_rate_cmd: float
    forward_speed_ref: float
    lateral_speed_ref: float
    cost: float  # J_OPT (nan outside AVOID)
    reference: np.ndarray | None  # x* = [ψ*, v_z*, ω_z*, σ*, γ*] while avoiding
    solve: SolveResult | None
    feature_predicted: bool
    events: tuple[str, ...] = ()
    v_down_ref: float = 0.0  # vertical speed the command aims at (m/s, down): for
    # velocity-setpoint autopilots (predicted v_z in AVOID, altitude hold otherwise)
    feature_now: tuple[float, float] | None = None  # (σ, γ) the VPC started from: the
    # feature at the control time (delay-compensated, or propagated through a dropout)


@dataclass
class AvoiderCounters:
    """Counts for diagnostics."""

    steps: int = 0
    rejected_states: int = 0
    rejected_features: int = 0
    predicted_features: int = 0
    engagements: int = 0
    stops: int = 0
    altitude_guarded: int = 0  # control steps with the VPC thrust replaced at an envelope edge
    side_switches: int = 0  # γ* moved to the other side: the object held a constant bearing
    passed_ignored: int = 0  # engage windows not engaged: the object is being left behind
    view_given_up: int = 0  # engagements whose view left no escape (flown unconstrained)
    edge_escapes: int = 0  # vertical escapes begun at an edge entry's first detection
    side_escapes: int = 0  # vertical escapes begun at an engagement on an object off the nose
    return_looks: int = 0  # looks towards an object's side before flying the old heading
    brake_looks: int = 0  # back-offs that tilt a forward view up to an object lost over its top
    speed_up_looks: int = 0  # speed-ups that tilt it down to one lost below its bottom edge
    evasions: int = 0  # evasions begun: a predicted pass inside the guard radius (evasion)
    events: list[tuple[float, str]] = field(default_factory=list)


class VpcAvoider:
    """Call :meth:`step` at the control rate with the latest state and feature (or None)."""

    def __init__(self, settings: VpcSettings, solver: VpcSolver | None = None) -> None:
        self.settings = settings
        self.solver = solver if solver is not None else VpcSolver(settings)
        self.counters = AvoiderCounters()
        self.mode = Mode.CRUISE
        self.hold: FlightCondition | None = None
        self.reference: np.ndarray | None = None
        self._engaged_at = math.nan
        self._stopped_at = math.nan
        # What RESUME flies (None: the course held before the encounter).
        self._resume_target: FlightCondition | None = None
        self._mirrored = False  # γ* put on the other side of an object closing from behind
        self._first_bearing = 0.0  # |γ₀| of this engagement's object (rad)
        self._free_reference = (0.0, 0.0)  # (σ*, γ*) as chosen, before a view's bounds
        self._abandoned_view: CoverageBox | None = None  # the view this engagement let go
        # Altitude (NED down, m) a vertical escape from an edge entry climbs or descends to;
        # None: no escape in this engagement (see edge_escape_altitude_m).
        self._escape_down: float | None = None
        # This engagement's escape is a side escape (side_escape_bearing), which backs off
        # until _backoff_until (s) while the object is forward of the beam; the
        # constant-bearing watch starts again at _watch_again_at.
        self._side_escape = False
        # The vertical escape now flown was begun at the window's first detection of an object
        # off the nose (the side escape's climb, before its engagement decides the rest).
        self._early_side = False
        self._backoff_until = -math.inf
        self._watch_again_at: float | None = None
        # An edge entry's side-step (edge_sidestep_speed_ratio): the lateral speed reference
        # (m/s, right positive) flown until _sidestep_until (s).
        self._sidestep_speed = 0.0
        self._sidestep_until = -math.inf
        # The return look (return_look_angle): the side (±1, 0: none) of an object the last
        # engagement lost at a limited view's edge, and, once re-armed, the heading CRUISE
        # looks along, when it got there (None: turning) and when the look ends at the latest.
        self._look_side = 0.0
        self._look_yaw: float | None = None
        self._look_reached_at: float | None = None
        self._look_deadline = -math.inf
        # A top- or bottom-edge look (_look_for_a_lost_window) flies this forward speed
        # (m/s) until then.
        self._pitch_look_until = -math.inf
        self._pitch_look_speed = 0.0
        # After a J_OPT stop in a view limited in azimuth (altitude_return_delay_s): the
        # altitude CRUISE keeps once re-armed (None: the old one) and until when.
        self._kept_down: float | None = None
        self._kept_down_until = -math.inf
        self._started_at = math.nan  # time of the first step
        self._armed = False
        self._last_feature: FeatureMeasurement | None = None
        self._predicted: np.ndarray | None = None  # (σ, γ) propagated while the feature is lost
        self._last_time: float | None = None
        self._window: list[WindowSample] = []  # the detections before engaging
        a = settings.avoidance
        self._bearing_watch = BearingMonitor(
            a.constant_bearing_window_s, a.constant_bearing_settle_s, a.constant_bearing_rate
        )
        self._side_judged = False  # has this engagement's first window been judged?
        self._losses = 0  # feature losses (AVOID → HOLD) in this engagement
        self._passed_reported = False  # event passed_object_ignored sent since re-arming
        self._passed_memory = False  # the object last judged is being left behind
        self._coverage = limited_coverage(a.coverage)  # empty: the whole sphere is seen
        self._view: CoverageBox | None = None  # the coverage box this engagement flies in
        self._hold_target: FlightCondition | None = None  # what HOLD flies (see _lost_target)
        self.last_output: AvoiderOutput | None = None
        self._delay = DelayCompensator(
            settings.model, a.max_compensated_delay_s, a.yaw_rate_observer_s
        )
        self._deferred_check: tuple[AircraftState, bool, tuple[float, float]] | None = None
        self._evasion = EvasionGuard(
            a,
            settings.model.forward_speed_mps,
            max(-settings.bounds.v_z_min, settings.bounds.v_z_max),
        )

    # ----------------------------------------------------------------- public API
    def step(self, state: AircraftState, feature: FeatureMeasurement | None) -> AvoiderOutput:
        """Advance the mode logic and produce a command for ``state.time_s``.

        Call :meth:`finish_step` once the command is out: the work the command need not
        wait for (the evasion's motion fit) runs there, or else first thing in the next
        step — the same result either way, so a replay that never calls it agrees."""
        self.finish_step()
        self.counters.steps += 1
        if not state.is_finite():
            self.counters.rejected_states += 1
            return self._safe_repeat(state, "state_rejected")
        if feature is not None and (
            not feature.is_valid()
            or feature.time_s > state.time_s + self.settings.avoidance.max_feature_lead_s
        ):  # invalid, or stamped in the future: it would mask every later feature
            self.counters.rejected_features += 1
            feature = None
        if self.hold is None:
            self.hold = self._capture(state)
            self._started_at = state.time_s
        events: list[str] = []
        fresh = feature is not None and (
            self._last_feature is None or feature.time_s > self._last_feature.time_s
        )
        self._evasion.observe(state, feature if fresh else None)
        if (
            self.mode is Mode.RESUME
            and state.time_s - self._stopped_at >= self.settings.avoidance.rearm_delay_s
        ):
            self.mode = Mode.CRUISE
            self._passed_reported = False
            self._escape_down = None  # back to the old course
            if self._kept_down is not None:
                delay = self.settings.avoidance.altitude_return_delay_s
                self._kept_down_until = state.time_s + delay
            events.append("rearmed")
            side, self._look_side = self._look_side, 0.0
            self._start_look(state, events, side)
        if (
            (self.mode is Mode.CRUISE or self._watching_out_of_view())
            and fresh
            and feature is not None
            and self._window_complete(state, feature, events)
        ):
            if self._passed_before_engaging():
                self._window.clear()
                self._escape_down = None
                self._early_side = False
                self._end_sidestep()
                self.counters.passed_ignored += 1
                if not self._passed_reported:  # one event per re-arm, the count for all
                    events.append("passed_object_ignored")
                    self._passed_reported = True
            else:
                self._engage(state, feature, events)
                events.append("engaged")
        if self.mode in (Mode.AVOID, Mode.HOLD):
            output = self._avoid(state, feature if fresh else None, events)
        elif self.mode is Mode.RESUME:
            output = self._cruise_output(state, events, self._resume_target)
        else:
            output = self._cruise(state, events)
        output = self._with_evasion(state, self._with_sidestep(state, output))
        self._last_time = state.time_s
        self.last_output = output
        self._delay.record(state, output.thrust_n, output.yaw_rate_cmd)
        self.counters.evasions = self._evasion.count
        for event in output.events:
            self.counters.events.append((state.time_s, event))
        return output

    # ----------------------------------------------------------------- modes
    def _cruise(self, state: AircraftState, events: list[str]) -> AvoiderOutput:
        """CRUISE: the course held — or, from an edge entry's first detection, already its
        vertical escape; held ``max_hold_s`` past the last detection if the window never
        completes (the object may have gone out of the view's edge, still passing)."""
        a = self.settings.avoidance
        if self._escape_down is not None and (
            not self._window or state.time_s - self._window[-1][0] > a.max_hold_s
        ):
            self._escape_down = None
            self._end_sidestep()
            self._window.clear()  # (stale: no look either, _look_for_a_lost_window)
            escape = "side" if self._early_side else "edge"
            events.append(f"{escape}_escape_called_off")
            self._early_side = False
        if self.hold is None:
            return self._cruise_output(state, events)
        self._look_for_a_lost_window(state, events)
        heading = self._cruise_heading(state, events)
        if self._escape_down is None:
            pitching = state.time_s < self._pitch_look_until
            speed = self._pitch_look_speed if pitching else self.hold.forward_speed
            if self._look_yaw is not None and not pitching:  # look before flying on
                speed *= a.return_look_speed_ratio
            down = self._cruise_down(state)
            target = replace(self.hold, yaw=heading, down=down, forward_speed=speed)
            return self._cruise_output(state, events, target)
        target = FlightCondition(heading, self._escape_down, self._escape_speed(state))
        return self._cruise_output(
            state, events, target, vertical_speed_gain=a.escape_vertical_speed_gain
        )

    def _start_look(
        self, state: AircraftState, events: list[str], side: float, event: str = "return_look"
    ) -> None:
        """Re-armed after an engagement that lost the object at a limited view's edge for
        good (or an object lost at a side edge before its engagement window completed, see
        _look_for_a_lost_window): look towards its ``side`` (±1; 0: no look) before flying
        the old heading."""
        a = self.settings.avoidance
        if side == 0.0 or self.hold is None or 0.0 in (a.return_look_angle, a.return_look_s):
            return
        self._look_yaw = wrap_scalar(self.hold.yaw + side * a.return_look_angle)
        self._look_reached_at = None
        self._look_deadline = state.time_s + self._look_turn_time() + a.return_look_s
        self.counters.return_looks += 1
        events.append(event)

    def _look_for_a_lost_window(self, state: AircraftState, events: list[str]) -> None:
        """Detections that never completed an engagement window, the last at a side edge of
        a limited view and none for ``lost_feature_timeout_s``: the object is just outside
        the view, where its bearing may hold all the way in (a collision course) — look
        towards that side (the return look's turn, event ``edge_look``), so that it is seen
        again and engaged. Lost over the view's top edge, a turn shows nothing more: back
        off for ``return_look_s`` instead (``edge_escape_speed_ratio``, event
        ``top_edge_look``) — braking pitches the nose, and a forward view with it, up (a
        descender in the image's top corner from the start, seen in two frames: met at
        0.32 m without); lost below its bottom edge, speed up for ``return_look_s``
        (``lost_edge_speed_ratio``, event ``bottom_edge_look``), which pitches them down (a
        climber in the image's bottom corner from the start, just under the view all the
        way in: met at 0.14 m without). A rig that sees every azimuth but a band of σ (a
        fisheye pair) gets the bottom-edge look only (a climber seen at the start just
        inside the front camera's bottom edge: 0.22 m without). Not during a vertical
        escape, nor after one is called off (the object, last seen ``max_hold_s`` before,
        has passed as far as anything tells)."""
        if self._look_yaw is not None or self._escape_down is not None:
            return
        if not self._window_stale(state.time_s):
            return
        _, _, sigma, gamma = self._window[-1]
        view = box_for(self._coverage, sigma, gamma)
        self._window.clear()
        if view is None or view.depth(sigma, gamma) >= VIEW_EDGE:
            return
        above = sigma > 0.5 * (view.sigma_min + view.sigma_max)
        if not _limited(view) and above:  # (a rig limited in σ only: its bottom edge only)
            return
        side = view.azimuth_edge_side(sigma, gamma)  # (0 for a rig: every azimuth)
        if side != 0:
            self._start_look(state, events, float(side), "edge_look")
        elif above:
            self._start_pitch_look(state, self._back_off_speed())
            self.counters.brake_looks += 1
            events.append("top_edge_look")
        else:
            self._start_pitch_look(state, self._lost_edge_speed())
            self.counters.speed_up_looks += 1
            events.append("bottom_edge_look")

    def _start_pitch_look(self, state: AircraftState, speed: float) -> None:
        """Fly ``speed`` (m/s) forward for ``return_look_s``: the speed change pitches a
        forward view towards an object lost over its top edge (braking, nose up) or its
        bottom edge (speeding up, nose down)."""
        self._pitch_look_until = state.time_s + self.settings.avoidance.return_look_s
        self._pitch_look_speed = speed

    def _watching_out_of_view(self) -> bool:
        """RESUME after an object was lost at a limited view's edge for good (its side kept
        for the return look): it had not been seen for max_hold_s, so a window of it seen
        again is judged now, not after rearm_delay_s — passed (aft drift) it is ignored,
        closing it engages."""
        return self.mode is Mode.RESUME and self._look_side != 0.0

    def _window_stale(self, time_s: float) -> bool:
        """Has the engagement window's last detection been ``lost_feature_timeout_s`` or
        more ago at ``time_s`` (False for an empty window)?"""
        return bool(self._window) and (
            time_s - self._window[-1][0] > self.settings.avoidance.lost_feature_timeout_s
        )

    def _look_turn_time(self) -> float:
        """Time (s) the heading hold takes at most to come within the look's tolerance: a
        turn of up to π at the slower yaw-rate bound ω, then the loop's exponential
        settling from the error it saturates at, ω/k, to the tolerance (gain k)."""
        a, b = self.settings.avoidance, self.settings.bounds
        omega = min(abs(b.yaw_rate_cmd_min), b.yaw_rate_cmd_max)
        saturated_below = omega / a.heading_gain  # (rad of heading error)
        settle = math.log(max(saturated_below / LOOK_HEADING_TOLERANCE, 1.0)) / a.heading_gain
        return math.pi / omega + settle

    def _cruise_heading(self, state: AircraftState, events: list[str]) -> float:
        """The heading CRUISE holds: the return look's while it lasts, else the old one."""
        assert self.hold is not None
        if self._look_yaw is None:
            return self.hold.yaw
        if self._look_reached_at is None and abs(wrap_scalar(state.yaw - self._look_yaw)) < (
            LOOK_HEADING_TOLERANCE
        ):
            self._look_reached_at = state.time_s
        a = self.settings.avoidance
        reached = self._look_reached_at
        if state.time_s >= self._look_deadline or (
            reached is not None and state.time_s - reached >= a.return_look_s
        ):
            self._look_yaw = None
            events.append("return_look_done")
            return self.hold.yaw
        return self._look_yaw

    def _cruise_down(self, state: AircraftState) -> float:
        """The altitude (NED down) CRUISE holds: the old one — or, for
        ``altitude_return_delay_s`` after re-arming from a J_OPT stop in a view limited in
        azimuth, the one RESUME flew on at (the object may still be closing there)."""
        assert self.hold is not None
        if self._kept_down is not None and state.time_s < self._kept_down_until:
            return self._kept_down
        self._kept_down = None
        return self.hold.down

    def _passed_before_engaging(self) -> bool:
        """After an engagement, an object being left behind does not engage again: once its
        line of sight is seen drifting aft it is remembered as passed until a window shows
        it forward of the beam or moving forward (closing)."""
        if not self.settings.avoidance.ignore_passed_objects or self.counters.engagements == 0:
            return False
        drift = aft_drift(self._window)
        if self._passed_memory:
            self._passed_memory = drift is not None and drift >= 0.0
        else:
            self._passed_memory = drift is not None and drift > 0.0
        return self._passed_memory

    def _capture(self, state: AircraftState) -> FlightCondition:
        speed = self.settings.model.forward_speed_mps
        return FlightCondition(state.yaw, float(state.position_ned[2]), speed)

    def _window_complete(
        self, state: AircraftState, feature: FeatureMeasurement, events: list[str]
    ) -> bool:
        """Collect detections until they span ``engage_window_s``. An object first seen at
        the edge of a limited view (see _edge_entry) has come in from the side, often close:
        its vertical escape starts at once, not after the window (0.4 s can be a third of
        the time left); the side comes from its σ as in choose_references. One seen there
        within a window of the avoider's start did not come in — it was there, as far as
        anything tells — and gets none (escaped too, on 4600 forward-camera encounters, it
        kept a descender in the image's top corner, 0.32 → 2.2 m, but broke six distant
        obliques and crossers in its side corners, 1.4–2.4 → 0.20–0.43 m: the edge entry's
        s* and early stop suit a close newcomer). Where the whole sphere is seen (the
        virtual point), an object first seen off the nose (``side_escape_bearing``)
        likewise starts the side escape's climb (or descent) at once, the speed held: the
        engagement, a window later, decides its side from σ* and whether to back off (0.4 s
        of a few seconds' notice is an overtaker's whole margin); an object remembered as
        passed gets none. Not with a rig, which sees every azimuth but not every σ: a
        descent from an object seen once near the zenith took it out of a fisheye pair's
        view, and the call-off then climbed back towards it (met at 0.43 m, kept at 2.1 m
        with the climb from the engagement)."""
        if self._window_stale(feature.time_s):
            self._window.clear()  # a stale partial window says nothing about the LOS rate
        self._window.append(
            (feature.time_s, state.yaw + feature.gamma, feature.sigma, feature.gamma)
        )
        a = self.settings.avoidance
        came_in = feature.time_s - self._started_at >= a.engage_window_s
        if len(self._window) == 1 and came_in and self._edge_entry(feature):
            self._escape_down = self._escape_altitude(climb=object_below(a, feature.sigma))
            if self._escape_down is not None:
                self.counters.edge_escapes += 1
                events.append("edge_escape")
            self._start_sidestep(feature, events)
        elif (
            len(self._window) == 1
            and self._escape_down is None
            and not self._coverage  # (a rig's edge in σ: the climb can take it out of view)
            and not self._passed_memory
            and self._side_escape_applies(feature, None)
        ):
            self._escape_down = self._escape_altitude(climb=object_below(a, feature.sigma))
            if self._escape_down is not None:
                self._early_side = True
                events.append("side_escape_started")
        return feature.time_s - self._window[0][0] >= self.settings.avoidance.engage_window_s

    def finish_step(self) -> None:
        """The last step's deferred work, if not done yet: the evasion guard's check
        (core.vpc.evasion.EvasionGuard.check; 1–3 ms when due, every 0.2 s while engaged),
        whose evasion the next step begins."""
        if self._deferred_check is not None:
            check, self._deferred_check = self._deferred_check, None
            self._evasion.check(*check)

    def _with_evasion(self, state: AircraftState, output: AvoiderOutput) -> AvoiderOutput:
        """``output`` with the evasion's velocity and altitude while one is flown (begun
        only while engaged or resuming, core.vpc.evasion: RESUME's way back to the old
        altitude and course can cross an object still close); the mode's yaw-rate command
        is kept."""
        events: list[str] = []
        watching = self.mode in (Mode.AVOID, Mode.HOLD, Mode.RESUME)
        evasion = self._evasion.update(state, events)
        self._deferred_check = (state, watching, self._altitude_band())
        if evasion is None:
            return replace(output, events=output.events + tuple(events)) if events else output
        return self._evasion_output(state, output, evasion, events)

    def _evasion_output(
        self, state: AircraftState, output: AvoiderOutput, evasion: Evasion, events: list[str]
    ) -> AvoiderOutput:
        """The evasion's world velocity in the level frame, its altitude with the stiff
        vertical loop, and ``output``'s yaw-rate command."""
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        north, east = float(evasion.velocity[0]), float(evasion.velocity[1])
        vertical = self._stiff_altitude_hold(state, evasion.down)
        return replace(
            output,
            thrust_n=vertical.thrust_n,
            forward_speed_ref=c * north + s * east,
            lateral_speed_ref=-s * north + c * east,
            v_down_ref=vertical.v_down_ref,
            events=output.events + tuple(events),
        )

    def _start_sidestep(self, feature: FeatureMeasurement, events: list[str]) -> None:
        """An edge entry at a side edge: step sideways away from the object.

        Come in at a side edge, the object is close and its range still falls: the least
        range comes within a few tenths of a second, before any turn acts. The range rate
        grows fastest with the aircraft's velocity straight away from the line of sight,
        −(cos γ, sin γ) (forward, right): the back-off gives its forward part, the side-step
        its lateral part, −sin γ. (Of the 38 forward-camera escapes of 4000 encounters that
        came within 10 cm of the sphere, 33 changed, all outwards, by 0.3–6.7 cm.)"""
        a, m = self.settings.avoidance, self.settings.model
        view = box_for(self._coverage, feature.sigma, feature.gamma)
        side = 0 if view is None else view.azimuth_edge_side(feature.sigma, feature.gamma)
        if side == 0 or a.edge_sidestep_speed_ratio == 0.0 or a.edge_sidestep_s == 0.0:
            return
        away = -math.sin(feature.gamma)  # the lateral part of −(cos γ, sin γ)
        self._sidestep_speed = a.edge_sidestep_speed_ratio * m.forward_speed_mps * away
        self._sidestep_until = feature.time_s + a.edge_sidestep_s
        events.append("edge_sidestep")

    def _end_sidestep(self) -> None:
        self._sidestep_speed, self._sidestep_until = 0.0, -math.inf

    def _with_sidestep(self, state: AircraftState, output: AvoiderOutput) -> AvoiderOutput:
        """``output`` with the side-step's lateral speed while it lasts."""
        if state.time_s >= self._sidestep_until or self.mode is Mode.RESUME:
            return output
        return replace(output, lateral_speed_ref=self._sidestep_speed)

    def _side_escape_applies(self, feature: FeatureMeasurement, view: CoverageBox | None) -> bool:
        """Is ``feature`` escaped vertically at once (side_escape_bearing: off the nose, in a
        ``view`` that sees every azimuth, s* chosen per encounter)?"""
        a = self.settings.avoidance
        return (
            a.reference_mode != "fixed"  # (a given s* is flown as given)
            and not _limited(view)  # (a forward camera has the edge escape)
            and abs(wrap_scalar(feature.gamma)) >= a.side_escape_bearing
        )

    def _edge_entry(self, feature: FeatureMeasurement) -> bool:
        """Is ``feature`` less than ``edge_entry_depth`` inside (or beyond) the edge of a
        coverage box limited in azimuth (a forward camera's)?"""
        view = box_for(self._coverage, feature.sigma, feature.gamma)
        return _limited(view) and view.depth(feature.sigma, feature.gamma) < (
            self.settings.avoidance.edge_entry_depth
        )

    def _engage(
        self, state: AircraftState, feature: FeatureMeasurement, events: list[str]
    ) -> None:
        self._view = box_for(self._coverage, feature.sigma, feature.gamma)
        a = self.settings.avoidance
        # Just come in at the side of a limited view: possibly late and close (see
        # limited_view_sigma_margin); the box holds the feature to within its margin.
        edge_entry = self._edge_entry(feature)
        sigma_ref, gamma_ref = choose_references(a, self._window, feature, edge_entry=edge_entry)
        self._free_reference = (sigma_ref, gamma_ref)  # s* before the view's bounds
        # A vertical escape begun at the window's first detection (an edge escape, or a side
        # escape's climb) or a side escape beginning now: its side from σ* from here on.
        early, self._early_side = self._early_side, False
        edge = self._escape_down is not None and not early
        side = not edge and (early or self._side_escape_applies(feature, self._view))
        self._side_escape, self._backoff_until, self._watch_again_at = False, -math.inf, None
        if edge or side:
            self._escape_down = self._escape_altitude(climb=sigma_ref < math.pi / 2)
        if side and self._escape_down is not None:
            self._side_escape = True
            self.counters.side_escapes += 1
            events.append("side_escape")
            if not line_of_sight_turns_aft(self._window, feature):
                self._backoff_until = state.time_s + a.side_escape_backoff_s
                self._watch_again_at = self._backoff_until
        self._abandoned_view = None
        if self._view is not None:  # s* inside the rig's view: never lose it by design ...
            in_view = self._view.clip(sigma_ref, gamma_ref)
            if (
                self.settings.avoidance.reference_mode == "fixed"
                or self._view.full_circle  # (a rig that sees every azimuth can always turn)
                or _turns_away(feature, in_view)
            ):
                sigma_ref, gamma_ref = in_view
            else:  # ... unless the view leaves no escape: then escape, and let it go
                self._abandoned_view, self._view = self._view, None
                self.counters.view_given_up += 1
        self._window.clear()
        self._bearing_watch.restart(state.time_s)
        self._side_judged = False
        # An object closing from behind put on the other side at engagement has had the
        # switch the constant-bearing watch would make (it takes longer to show, the turn
        # going through the tail): the watch must not switch it back.
        gamma0 = wrap_scalar(feature.gamma)
        self._first_bearing = abs(gamma0)
        self._mirrored = (
            self._first_bearing > self.settings.avoidance.mirror_aft_bearing
            and gamma0 * gamma_ref < 0
        )
        self._losses = 0
        self._kept_down = None  # (a new engagement decides its own altitude)
        self._look_yaw = None  # (a look that found something has done its job)
        self._look_side = 0.0  # (nor is one due after an engagement from RESUME)
        self._pitch_look_until = -math.inf
        self.reference = np.array([state.yaw, 0.0, 0.0, sigma_ref, gamma_ref])
        self.mode = Mode.AVOID
        self._engaged_at = state.time_s
        self._armed = False
        self.solver.reset()
        self.counters.engagements += 1

    def _avoid(
        self, state: AircraftState, feature: FeatureMeasurement | None, events: list[str]
    ) -> AvoiderOutput:
        a = self.settings.avoidance
        predicted = False
        if self._watch_again_at is not None and state.time_s >= self._watch_again_at:
            # the back-off changed the line of sight's turn: judge it afresh from here
            self._bearing_watch.restart(state.time_s)
            self._watch_again_at = None
        if feature is not None:
            self._last_feature = feature
            self._predicted = self._feature_now(feature, state)
            self._watch_bearing(state, feature, events)
            if self.mode is Mode.HOLD:
                self.mode = Mode.AVOID
                events.append("reacquired")
        else:
            predicted = True
            self._propagate_feature(state)
            lost_for = state.time_s - (self._last_feature.time_s if self._last_feature else 0.0)
            if self.mode is Mode.AVOID and lost_for > a.lost_feature_timeout_s:
                events.append("feature_lost")
                self._losses += 1
                # Resume rather than chatter AVOID ↔ HOLD on a feature at the edge of view.
                if a.on_feature_lost == "resume" or self._losses > a.max_feature_losses:
                    return self._stop(state, events, "stopped_feature_lost")
                self.mode = Mode.HOLD
                self._hold_target = self._lost_target(state, events)
            elif self.mode is Mode.HOLD and lost_for > a.lost_feature_timeout_s + a.max_hold_s:
                # No endless hover; after an object passed out of a limited view, the
                # flight on past it ends here.
                passed = self._hold_target is not None and self._hold_target.forward_speed > 0
                reason = "stopped_passed_out_of_view" if passed else "stopped_hold_timeout"
                return self._stop(state, events, reason)
        if state.time_s - self._engaged_at >= a.max_avoid_time_s:
            return self._stop(state, events, "stopped_timeout")
        if self.mode is Mode.HOLD:
            return self._cruise_output(state, events, self._hold_target)
        assert self._predicted is not None and self.reference is not None
        if predicted:
            self.counters.predicted_features += 1
        yaw_rate = (
            self._delay.yaw_rate(state)  # the Smith predictor's state too (core.vpc.delay)
            if a.delay_compensation
            else state.yaw_rate
        )
        x0 = np.array([state.yaw, state.v_down, yaw_rate, *self._predicted])
        feature_now = (float(x0[3]), float(x0[4]))
        if self._view is not None and self.settings.avoidance.reference_mode != "fixed":
            self._let_pass(float(x0[3]), float(x0[4]))  # (a given s* is flown as given)
        self._bound_to_view(x0)
        result = self.solver.solve(x0, self.reference, forward_speed=state.v_forward)
        if result.ok and result.cost > a.stop_threshold:
            self._armed = True
        elapsed = state.time_s - self._engaged_at
        if (
            result.ok
            and self._armed
            and elapsed >= a.min_avoid_time_s
            and result.cost <= a.stop_threshold
            and self._side_judged  # J_OPT ≤ ε on a constant bearing is no escape
            and not self._first_seen_aft  # nor held at s* by an object overtaking
        ):
            return self._stop(state, events, "stopped", result)
        v_down_next = float(result.states[1, 1]) if len(result.states) > 1 else state.v_down
        thrust = float(result.command[0])
        if self._escape_down is not None:  # at least the escape's climb (or descent)
            escape = self._stiff_altitude_hold(state, self._escape_down)
            if self._escape_climbs() == (escape.thrust_n > thrust):
                thrust, v_down_next = escape.thrust_n, escape.v_down_ref
        altitude = -float(state.position_ned[2])
        floor, ceiling = self._altitude_band()
        # Where the aircraft will be in altitude_guard_lead_s at its present vertical speed:
        # the guard takes over early enough to stop at the edge rather than overshoot it.
        ahead = altitude - state.v_down * a.altitude_guard_lead_s
        if not (floor <= altitude <= ceiling and floor <= ahead <= ceiling):
            edge = min(max(altitude, floor), ceiling)
            guard = self._stiff_altitude_hold(state, -edge)
            thrust, v_down_next = guard.thrust_n, guard.v_down_ref
            self.counters.altitude_guarded += 1
        forward_speed = (
            self.settings.model.forward_speed_mps
            if self._escape_down is None
            else self._escape_speed(state)
        )
        return AvoiderOutput(
            state.time_s,
            self.mode,
            thrust,
            float(result.command[1]),
            forward_speed,
            0.0,
            result.cost,
            self._reported_reference(),
            result,
            predicted,
            tuple(events),
            v_down_next,
            feature_now,
        )

    def _watch_bearing(
        self, state: AircraftState, feature: FeatureMeasurement, events: list[str]
    ) -> None:
        """Flying s* with the object on a constant bearing is a collision course (a faster
        object keeps pace). Judged once, on the first full window after settling: then γ*
        moves to the other side, which reverses the aircraft's velocity across the line of
        sight. Later windows are not judged: far from a static object the line of sight
        turns slowly too, and bearings alone cannot tell the two apart."""
        if self.mode is not Mode.AVOID or self.reference is None or self._side_judged:
            return
        self._bearing_watch.add(feature.time_s, state.yaw + feature.gamma, feature.sigma)
        verdict = self._bearing_watch.collision_course()
        if verdict is None:
            return
        self._side_judged = True
        # With a limited view (a forward camera) the other side lies across the nose: the
        # switch turns through the object's bearing. Made for an object that came in from
        # the side (a crosser, passed behind; forward-camera campaign: 6 of 12 violations,
        # all first seen 34–40° off the nose, avoided); one first seen near the nose was met
        # in that turn (head-on, climbing, descending: 4 new ones), so there the view is
        # given up and the unconstrained s* flown, as at an engagement whose view leaves no
        # escape.
        a = self.settings.avoidance
        switch = a.switch_side_on_constant_bearing and not self._mirrored
        crosser = (
            switch
            and a.reference_mode != "fixed"  # (a given s* is flown as given)
            and self._first_bearing >= a.limited_view_switch_bearing
        )
        if verdict and self._limited_view() and not crosser:
            self._give_up_view()
            events.append("view_given_up")
            return
        if verdict and switch:
            self.reference[4] = -self.reference[4]
            if self._view is not None:
                self.reference[3:5] = self._view.clip(*self.reference[3:5])
            self.counters.side_switches += 1
            events.append("side_switched")

    def _give_up_view(self) -> None:
        """Fly the unconstrained s* from now on; the object may leave the view."""
        assert self.reference is not None
        self._abandoned_view, self._view = self._view, None
        self.solver.set_feature_bounds(None, None)
        self.reference[3:5] = self._free_reference
        self.counters.view_given_up += 1

    @property
    def _first_seen_aft(self) -> bool:
        """Was this engagement's object first seen aft of the beam (overtaking)?"""
        return self._first_bearing > math.pi / 2

    def _limited_view(self) -> bool:
        """Does this engagement fly in a view limited in azimuth (e.g. a forward camera)?"""
        return _limited(self._view)

    def _lost_target(self, state: AircraftState, events: list[str]) -> FlightCondition:
        """What HOLD flies. A feature lost inside the view (missed detections): stop, hold
        the heading at detection and the altitude held before (the paper's hover). One lost
        at the side edge of a limited view has left it — an object passing beside or behind:
        keep flying at the present altitude, on a heading away from where it was last seen,
        at ``lost_edge_speed_ratio`` × cruise speed (it may still be closing, out of sight);
        one lost over its top or bottom edge: the present heading, further from it
        vertically (``lost_edge_escape_altitude_m``) — backing off
        (``edge_escape_speed_ratio``) while it was forward of the beam."""
        # (A view given up still tells where the object left it.)
        view, last = self._view or self._abandoned_view, self._predicted
        if view is not None and last is not None and view.depth(*last) < VIEW_EDGE:
            events.append("lost_at_view_edge")
            m = self.settings.model
            speed = self._lost_edge_speed()  # (at a side edge)
            down, heading = self._flown_on_down(state), self._away_heading(state)
            if view.azimuth_edge_side(*last) == 0:  # over the top or bottom edge
                speed = m.forward_speed_mps
                # Above or below: away from it vertically, on the present heading — a turn
                # away from its bearing, which near the zenith or nadir says little of where
                # it goes, flew with one crossing overhead (docs/simulation.md).
                down = self._further_away_vertically(down, above=last[0] > math.pi / 2)
                heading = state.yaw
                if self._last_seen_forward_of_the_beam():
                    # Ahead and off the horizon, it may be closing on a steep line of
                    # sight (a climber or descender faster vertically than the aircraft,
                    # which the vertical step alone does not leave). Backing off at r·v
                    # moves across that line of sight at (1 − r)·v·sin δ (δ: its angle
                    # off the horizon) and turns it back towards the view; flying on
                    # closes along it (docs/math.md, "Stop").
                    speed = self._back_off_speed()
            return FlightCondition(heading, down, speed)
        return FlightCondition(
            self.reference[0] if self.reference is not None else state.yaw,
            self.hold.down if self.hold else 0.0,
            0.0,
        )

    def _away_heading(self, state: AircraftState) -> float:
        """The heading that puts the object's last bearing |γ_ref| (110°) off the nose,
        turning away from it; the present heading if it is already further aft. Flying on
        with the object still inside a forward view (at γ* ≈ 37°) passes it at only
        r·sin γ, and J_OPT ≤ ε or a loss at the view's edge comes at ranges the camera
        cannot tell."""
        if self._predicted is None:
            return state.yaw
        gamma = wrap_scalar(float(self._predicted[1]))
        side = gamma if abs(gamma) > 1e-3 or self.reference is None else self.reference[4]
        turn = max(0.0, abs(self.settings.avoidance.gamma_ref) - abs(gamma))
        return wrap_scalar(state.yaw - math.copysign(turn, side))

    def _further_away_vertically(self, down: float, *, above: bool) -> float:
        """``down`` (NED) moved ``lost_edge_escape_altitude_m`` away from an object lost
        ``above`` (σ > π/2) or below the view, inside the altitude band."""
        floor, ceiling = self._altitude_band()
        step = self.settings.avoidance.lost_edge_escape_altitude_m
        altitude = -down - step if above else -down + step
        return -min(max(altitude, floor), ceiling)

    def _stiff_altitude_hold(self, state: AircraftState, down: float) -> AvoiderOutput:
        """The altitude hold towards ``down`` (NED) with the stiff vertical-speed loop
        (``escape_vertical_speed_gain``): the vertical command of the escape and the guard."""
        return self._cruise_output(
            state,
            [],
            FlightCondition(state.yaw, down, 0.0),
            vertical_speed_gain=self.settings.avoidance.escape_vertical_speed_gain,
        )

    def _escape_altitude(self, *, climb: bool) -> float | None:
        """The altitude (NED down) of a vertical escape: ``edge_escape_altitude_m`` above
        (``climb``: the object at or below the horizon, σ* < π/2) or below the altitude
        held before, inside the altitude band; None when off or when the band leaves no
        room that way."""
        height = self.settings.avoidance.edge_escape_altitude_m
        if height <= 0.0 or self.hold is None:
            return None
        floor, ceiling = self._altitude_band()
        held = -self.hold.down
        wanted = held + height if climb else held - height
        altitude = min(max(wanted, floor), ceiling)
        return None if abs(altitude - held) < 1e-6 else -altitude

    def _escape_speed(self, state: AircraftState) -> float:
        """Forward speed (m/s) flown during a vertical escape: backing off (or as
        ``edge_escape_speed_ratio`` says) — a side escape only while it backs off."""
        # (a side escape's climb before its engagement: the climb only)
        if self._early_side or (self._side_escape and not self._side_escape_backs_off(state)):
            return self.settings.model.forward_speed_mps
        return self._back_off_speed()

    def _back_off_speed(self) -> float:
        """Forward speed (m/s) of a back-off: ``edge_escape_speed_ratio`` × cruise speed."""
        a, m = self.settings.avoidance, self.settings.model
        return a.edge_escape_speed_ratio * m.forward_speed_mps

    def _lost_edge_speed(self) -> float:
        """Forward speed (m/s) flown on past an object lost at a side edge, and of the
        bottom-edge look: ``lost_edge_speed_ratio`` × cruise speed."""
        a, m = self.settings.avoidance, self.settings.model
        return a.lost_edge_speed_ratio * m.forward_speed_mps

    def _side_escape_backs_off(self, state: AircraftState) -> bool:
        """Before ``_backoff_until``, with the object (as last seen or predicted) forward
        of the beam: backing off then adds 2v·|sin γ| across the line of sight and takes
        the aircraft's share of the closing speed away; aft of it, it would close."""
        return state.time_s < self._backoff_until and self._last_seen_forward_of_the_beam()

    def _last_seen_forward_of_the_beam(self) -> bool:
        """Is the object, as last seen or predicted, forward of the beam (|γ| < π/2)?
        True before any sighting."""
        if self._predicted is None:
            return True
        return abs(wrap_scalar(float(self._predicted[1]))) < math.pi / 2

    def _escape_climbs(self) -> bool:
        """Does this engagement's vertical escape climb (rather than descend)?"""
        return (
            self._escape_down is not None
            and self.hold is not None
            and self._escape_down < self.hold.down
        )

    def _flown_on_down(self, state: AircraftState) -> float:
        """The altitude (NED down) to fly on at past an object: the present one, or the
        vertical escape's if that is further from the object's side — inside the altitude
        band (a stop can come a few centimetres past the floor the guard stopped a descent
        at: flown on there, the floor would stay broken)."""
        floor, ceiling = self._altitude_band()
        down = min(max(float(state.position_ned[2]), -ceiling), -floor)
        if self._escape_down is None:
            return down
        return (
            min(down, self._escape_down) if self._escape_climbs() else max(down, self._escape_down)
        )

    def _return_descends_towards_last_seen(self, state: AircraftState) -> bool:
        """Would returning to the old altitude descend while the object was last seen below
        the horizon (σ < π/2)? Lost at a forward view's edge, it is out of sight under the
        aircraft, where the return descends (a crosser at 1.67× lost at a side edge 1.1 m
        below: met at 0.40 m as CRUISE descended back 1.2 m onto it). Not the other way
        round: one last seen above was a descender escaped downwards, and kept low at the
        floor the aircraft waits for it (two at 2.2×: 0.38 and 0.50 m)."""
        if self.hold is None or self._last_feature is None:
            return False
        return_descends = self.hold.down > float(state.position_ned[2])
        return return_descends and self._last_feature.sigma < math.pi / 2

    def _reported_reference(self) -> np.ndarray:
        """s* as reported (γ* wrapped to (−π, π], whatever arc it is flown on)."""
        assert self.reference is not None
        reference = self.reference.copy()
        reference[4] = wrap_scalar(reference[4])
        return reference

    def _bound_to_view(self, x0: np.ndarray) -> None:
        """Constraint (24a) on the coverage box of this engagement (the settings' σ bounds
        with the whole sphere): σ, γ of the prediction stay inside it, widened to hold the
        present feature, so the QP stays feasible when the object's own motion has carried
        it towards the edge — or, with the whole sphere, when it is already nearer a pole
        than the σ bounds allow (straight below a climbing object: every QP infeasible, the
        fallback hovering; s* then moves it away). x0's and s*'s γ are put on the box's
        arc, where the bounds apply (the cost wraps γ errors anyway)."""
        view = self._view
        if self.reference is None:
            return
        sigma, gamma = float(x0[3]), float(x0[4])
        slack, b = VIEW_SLACK, self.settings.bounds
        low = b.sigma_min if view is None else max(view.sigma_min, b.sigma_min)
        high = b.sigma_max if view is None else min(view.sigma_max, b.sigma_max)
        sigma_bounds = (min(low, sigma - slack), max(high, sigma + slack))
        if view is None or view.full_circle:
            self.solver.set_feature_bounds(sigma_bounds, None)
            return
        centre = 0.5 * (view.gamma_min + view.gamma_max)
        x0[4] = centre + wrap_scalar(gamma - centre)
        self.reference[4] = centre + wrap_scalar(self.reference[4] - centre)
        gamma_bounds = (min(view.gamma_min, x0[4] - slack), max(view.gamma_max, x0[4] + slack))
        self.solver.set_feature_bounds(sigma_bounds, gamma_bounds)

    def _let_pass(self, sigma: float, gamma: float) -> None:
        """With a limited view, never steer back towards a feature that has moved further
        from the nose or the horizon than s* on s*'s side: an object passing beside,
        above or below drifts outwards by itself, and holding it at s* would follow it
        (a constant bearing on an approaching object converges on it). s* moves out with
        the feature, and the view bounds with it (:meth:`_bound_to_view`, next), so a passing
        object leaves the view on its own: a decision, not a loss."""
        assert self.reference is not None and self._view is not None
        sigma_ref, gamma_ref = float(self.reference[3]), wrap_scalar(self.reference[4])
        gamma = wrap_scalar(gamma)
        # (γ: only for a view limited in azimuth; a rig that sees every azimuth keeps the
        # object wherever s* puts it, and an object aft of s* is overtaking, not passing.)
        if self._limited_view() and gamma * gamma_ref > 0 and abs(gamma) > abs(gamma_ref):
            gamma_ref = gamma
        below_ref, below = sigma_ref < math.pi / 2, sigma < math.pi / 2
        if below == below_ref and abs(sigma - math.pi / 2) > abs(sigma_ref - math.pi / 2):
            sigma_ref = sigma
        self.reference[3:5] = (sigma_ref, gamma_ref)

    def _altitude_band(self) -> tuple[float, float]:
        """[floor, ceiling] of altitude (−z, m) while avoiding: the envelope, and at most
        ``max_altitude_excursion_m`` from the altitude held before the encounter."""
        a = self.settings.avoidance
        held = -self.hold.down if self.hold is not None else math.nan
        if not math.isfinite(held):
            return a.min_altitude_m, a.max_altitude_m
        excursion = a.max_altitude_excursion_m
        return max(a.min_altitude_m, held - excursion), min(a.max_altitude_m, held + excursion)

    def _stop(
        self,
        state: AircraftState,
        events: list[str],
        event: str,
        result: SolveResult | None = None,
    ) -> AvoiderOutput:
        events.append(event)
        self._end_sidestep()
        # The object may still be closing when the engagement ends: with a view limited in
        # azimuth, J_OPT ≤ ε holds it near a constant bearing inside the view (also after
        # the view was given up: it left on a collision course); an object first seen aft
        # of the beam is faster than the aircraft and may still be overtaking it. Turning
        # and climbing or descending straight back to the old course would fly at it
        # again: RESUME then flies on at the present altitude until re-armed, on a heading
        # that puts the object's last bearing abeam or aft (see _away_heading), and CRUISE
        # returns to the old course after that.
        limited = _limited(self._view) or _limited(self._abandoned_view)
        still_closing = limited or self._first_seen_aft
        self._resume_target = (
            FlightCondition(
                self._away_heading(state), self._flown_on_down(state), self.hold.forward_speed
            )
            if still_closing and self.hold is not None
            else None
        )
        kept = limited and (
            event == "stopped"  # (J_OPT ≤ ε)
            or (event in LOOK_STOPS and self._return_descends_towards_last_seen(state))
        )
        self._kept_down = self._resume_target.down if kept and self._resume_target else None
        if limited and event in LOOK_STOPS and self._predicted is not None:
            # the side of the old course the object was last on: the look turns off that
            # course, and the heading flown then (turned away, perhaps half round) says
            # nothing of it
            old_yaw = self.hold.yaw if self.hold is not None else state.yaw
            bearing = wrap_scalar(state.yaw + float(self._predicted[1]) - old_yaw)
            self._look_side = math.copysign(1.0, bearing) if abs(bearing) > 1e-3 else 0.0
        if self._view is not None:
            self.solver.set_feature_bounds(None, None)
            self._view = None
        self.counters.stops += 1
        self.mode = Mode.RESUME
        self._stopped_at = state.time_s
        output = self._cruise_output(state, events, self._resume_target)
        if result is not None:  # keep the J_OPT that triggered the stop in the record
            output = AvoiderOutput(**{**output.__dict__, "cost": result.cost, "solve": result})
        return output

    def _feature_now(self, feature: FeatureMeasurement, state: AircraftState) -> np.ndarray:
        """(σ, γ) at the control time: the feature predicted over its image delay (the
        mode logic keeps the measured one, with its image stamp)."""
        if self.settings.avoidance.delay_compensation:
            feature = self._delay.predict(feature, state.time_s)
        return np.array([feature.sigma, feature.gamma])

    def _propagate_feature(self, state: AircraftState) -> None:
        """Predict (σ, γ) over the elapsed time with the process model (16)–(17)."""
        if self._predicted is None or self._last_time is None:
            return
        dt = max(0.0, state.time_s - self._last_time)
        m = self.settings.model
        sigma, gamma = self._predicted  # valid, then clipped to the σ bounds: off the poles
        sigma_dot, gamma_dot = reduced_feature_rates(
            sigma,
            gamma,
            v_x=state.v_forward,
            v_z=state.v_down,
            omega_z=state.yaw_rate,
            range_m=m.reference_range_m,
        )
        b = self.settings.bounds
        self._predicted = np.array(
            [
                float(np.clip(sigma + dt * sigma_dot, b.sigma_min, b.sigma_max)),
                wrap_scalar(gamma + dt * gamma_dot),
            ]
        )

    def _cruise_output(
        self,
        state: AircraftState,
        events: list[str],
        target: FlightCondition | None = None,
        *,
        vertical_speed_gain: float | None = None,
    ) -> AvoiderOutput:
        """Hold ``target`` (default: the captured flight condition) with P loops."""
        target = target or self.hold or self._capture(state)
        a, b, m = self.settings.avoidance, self.settings.bounds, self.settings.model
        yaw_rate = a.heading_gain * wrap_scalar(target.yaw - state.yaw)
        v_down_ref = np.clip(
            a.altitude_gain * (target.down - state.position_ned[2]), b.v_z_min, b.v_z_max
        )
        gain = a.vertical_speed_gain if vertical_speed_gain is None else vertical_speed_gain
        accel_down = gain * (v_down_ref - state.v_down)
        thrust = m.mass_kg * (m.gravity_mps2 - accel_down)  # eq. (9) inverted, z down
        return AvoiderOutput(
            state.time_s,
            self.mode,
            float(np.clip(thrust, *self.settings.thrust_bounds_n)),
            float(np.clip(yaw_rate, b.yaw_rate_cmd_min, b.yaw_rate_cmd_max)),
            target.forward_speed,
            0.0,
            math.nan,
            None,
            None,
            False,
            tuple(events),
            float(v_down_ref),
        )

    def _safe_repeat(self, state: AircraftState, event: str) -> AvoiderOutput:
        """On a rejected state: repeat the last command, or hover with no yaw rate."""
        m = self.settings.model
        last = self.last_output
        if last is None:
            return AvoiderOutput(
                state.time_s,
                self.mode,
                m.hover_thrust_n,
                0.0,
                0.0,
                0.0,
                math.nan,
                None,
                None,
                False,
                (event,),
            )
        return AvoiderOutput(**{**last.__dict__, "events": (event,)})
