"""Mode logic of the avoider: one test per transition, lost features, bad inputs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.avoider import Mode, VpcAvoider
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.scenario import load_scenario, scenario_from_dict


def _state(t: float, **kw) -> AircraftState:
    return AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, -1.0]), **kw)


def _feature(t: float, sigma_deg: float = 75.0, gamma_deg: float = 8.0) -> FeatureMeasurement:
    return FeatureMeasurement(t, math.radians(sigma_deg), math.radians(gamma_deg))


@pytest.fixture(scope="module")
def fig5_run():
    scenario = scenario_from_dict(
        {
            "name": "fig5_like",
            "duration_s": 40.0,
            "stop_after_resume_s": 6.0,
            "vpc": {
                "avoidance": {
                    "gamma_ref_deg": 110,
                    "sigma_ref_deg": 80,
                    "stop_threshold": 0.6,
                    "rearm_delay_s": 3.0,
                }
            },
        }
    )
    return run_scenario(scenario)


def test_cruise_to_avoid_engages_after_the_window_with_side_references():
    settings = VpcSettings().with_overrides(avoidance={"engage_window_s": 0.2})
    avoider = VpcAvoider(settings)
    out = avoider.step(_state(0.0), None)
    assert out.mode is Mode.CRUISE and math.isnan(out.cost)
    t = 0.04
    while avoider.mode is Mode.CRUISE:
        out = avoider.step(_state(t), _feature(t))
        t += 0.04
        assert t < 1.0
    assert out.mode is Mode.AVOID and "engaged" in out.events
    assert t - 0.04 >= 0.2 - 1e-9
    sigma_ref, gamma_ref = out.reference[3], out.reference[4]
    assert sigma_ref == pytest.approx(math.radians(80))  # object below: σ* < 90°
    assert gamma_ref == pytest.approx(math.radians(110))  # object right: γ* > 0
    assert out.solve is not None and out.solve.ok


def test_object_above_and_left_mirrors_the_references():
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "side_selection": "position"}
    )
    avoider = VpcAvoider(settings)
    out = avoider.step(_state(0.0), _feature(0.0, sigma_deg=104, gamma_deg=-6))
    assert out.mode is Mode.AVOID
    assert out.reference[3] == pytest.approx(math.radians(100))
    assert out.reference[4] == pytest.approx(math.radians(-110))


def test_los_rate_picks_the_side_the_line_of_sight_turns_to():
    settings = VpcSettings().with_overrides(avoidance={"engage_window_s": 0.4})
    avoider = VpcAvoider(settings)
    # Object on the right (γ > 0) but its line of sight turns left fast: keep it on the left.
    t, out = 0.0, None
    while avoider.mode is Mode.CRUISE:
        out = avoider.step(_state(t), _feature(t, gamma_deg=8.0 - 10.0 * t))
        t += 0.04
    assert out.reference[4] == pytest.approx(math.radians(-110))


def test_avoid_to_resume_fires_when_cost_falls_below_epsilon(fig5_run):
    events = [name for _, name in fig5_run.events]
    assert events[:2] == ["engaged", "stopped"]
    m = fig5_run.metrics
    assert m["stop_time_s"] is not None and m["stop_time_s"] > 2.0
    t, series = fig5_run.series["t"], fig5_run.series
    stop = int(np.searchsorted(t, m["stop_time_s"]))
    assert series["cost"][stop] <= 0.6
    assert np.nanmax(series["cost"][:stop]) > 0.6  # J started large
    assert series["mode"][stop - 1] == 1 and series["mode"][stop] == 3
    # At the stop the spiral has brought the heading back towards ψ* and s* is reached.
    assert abs(series["yaw"][stop] - series["yaw_ref"][stop - 1]) < math.radians(25)
    assert m["final_feature_error_deg"] < 2.0


def test_resume_returns_to_the_held_flight_condition_then_rearms(fig5_run):
    series = fig5_run.series
    resumed = series["mode"] == 3
    assert resumed.any()
    last = int(np.flatnonzero(resumed)[-1])
    assert abs(series["yaw"][last]) < math.radians(5)  # heading before detection was 0
    assert abs(series["down"][last] - (-1.0)) < 0.1  # altitude held
    assert abs(series["v_forward_true"][last] - 0.2) < 0.05
    events = [name for _, name in fig5_run.events]
    assert "rearmed" in events and events.index("rearmed") > events.index("stopped")


def test_lost_feature_is_predicted_then_holds_then_reacquires():
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "lost_feature_timeout_s": 0.2}
    )
    avoider = VpcAvoider(settings)
    avoider.step(_state(0.0), _feature(0.0))
    out = avoider.step(_state(0.04), None)
    assert out.mode is Mode.AVOID and out.feature_predicted and out.solve is not None
    t = 0.08
    while avoider.mode is Mode.AVOID:
        out = avoider.step(_state(t), None)
        t += 0.04
    assert out.mode is Mode.HOLD and "feature_lost" in out.events
    assert out.forward_speed_ref == 0.0
    assert 0.2 < t < 0.4
    out = avoider.step(_state(t), _feature(t))
    assert out.mode is Mode.AVOID and "reacquired" in out.events


def test_lost_feature_with_resume_policy_stops_avoidance():
    settings = VpcSettings().with_overrides(
        avoidance={
            "engage_window_s": 0.0,
            "lost_feature_timeout_s": 0.1,
            "on_feature_lost": "resume",
        }
    )
    avoider = VpcAvoider(settings)
    avoider.step(_state(0.0), _feature(0.0))
    for k in range(1, 6):
        out = avoider.step(_state(0.04 * k), None)
    assert out.mode is Mode.RESUME
    assert "stopped_feature_lost" in [e for _, e in avoider.counters.events]


def test_bad_inputs_are_counted_not_raised():
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.0}))
    out = avoider.step(_state(0.0, yaw=float("nan")), None)
    assert avoider.counters.rejected_states == 1 and "state_rejected" in out.events
    assert out.thrust_n == pytest.approx(avoider.settings.model.hover_thrust_n)
    out = avoider.step(_state(0.04), FeatureMeasurement(0.04, float("nan"), 0.1))
    assert avoider.counters.rejected_features == 1 and out.mode is Mode.CRUISE
    out = avoider.step(_state(0.08), FeatureMeasurement(0.08, 0.0, 0.1))  # on the pole
    assert avoider.counters.rejected_features == 2


@pytest.mark.parametrize(
    ("gamma_deg", "expected_side"),
    [
        (60.0, -1.0),
        (-60.0, 1.0),
        (20.0, 1.0),
        (-20.0, -1.0),
        (100.0, 1.0),
        (150.0, -1.0),
        (-170.0, 1.0),
    ],
)
def test_constant_bearing_passes_behind_a_fast_crosser_and_away_from_a_slow_one(
    gamma_deg, expected_side
):
    """Collision course (bearing constant): beyond pass_behind_bearing (40°) ahead, the
    object is crossing faster than the aircraft: γ* takes the other side (pass behind it);
    closer to the nose, or just aft of the beam, the side where it appears; aft of
    mirror_aft_bearing (120°: overtaking) the other side, turning through the tail."""
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.4}))
    t, out = 0.0, None
    while avoider.mode is Mode.CRUISE:
        out = avoider.step(_state(t), _feature(t, sigma_deg=85.0, gamma_deg=gamma_deg))
        t += 0.04
    assert math.copysign(1.0, out.reference[4]) == expected_side


def test_a_feature_nearer_a_pole_than_the_bounds_is_solved_not_held():
    """An object straight below (σ = 5°, inside σ_min = 20°): (24a) widened around it keeps
    the QP feasible, so the VPC flies (no fallback hover) and moves σ away from the pole."""
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.0}))
    outs = [avoider.step(_state(0.04 * k), _feature(0.04 * k, 5.0, -30.0)) for k in range(10)]
    assert all(o.mode is Mode.AVOID for o in outs)
    assert avoider.solver.counters.failures == 0
    assert all(o.solve is not None and o.solve.ok for o in outs)
    sigma_path = outs[-1].solve.states[:, 3]
    assert sigma_path[-1] > sigma_path[0]  # the plan moves the object off the pole


def test_avoidance_ends_after_max_avoid_time():
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "max_avoid_time_s": 1.0, "stop_threshold": 1e-9}
    )
    avoider = VpcAvoider(settings)
    t, stopped_at = 0.0, None
    while t < 3.0 and stopped_at is None:
        out = avoider.step(_state(t), _feature(t))
        if "stopped_timeout" in out.events:
            stopped_at = t
        t += 0.04
    assert stopped_at == pytest.approx(1.0, abs=0.041)
    assert avoider.mode is Mode.RESUME


def test_below_the_altitude_floor_the_vpc_thrust_is_replaced_by_a_climb():
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "min_altitude_m": 1.5}
    )
    avoider = VpcAvoider(settings)
    hover = settings.model.hover_thrust_n
    out = avoider.step(_state(0.0), _feature(0.0))  # at 1.0 m, below the 1.5 m floor
    assert out.mode is Mode.AVOID
    assert out.thrust_n > hover and out.v_down_ref < 0  # climbing back
    assert avoider.counters.altitude_guarded == 1
    inside = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.0}))
    inside.step(_state(0.0), _feature(0.0))
    assert inside.counters.altitude_guarded == 0


def _engage(avoider: VpcAvoider, sigma_deg: float, gamma_deg: float) -> tuple[float, object]:
    t, out = 0.0, None
    while avoider.mode is Mode.CRUISE:
        out = avoider.step(_state(t), _feature(t, sigma_deg=sigma_deg, gamma_deg=gamma_deg))
        t += 0.04
    return t, out


@pytest.mark.parametrize(
    ("sigma_deg", "gamma_deg", "sigma_ref_deg", "gamma_ref_deg"),
    [
        (75.0, 8.0, 80.0, 110.0),  # near the nose: the paper's s*
        (75.0, 100.0, 60.0, 140.0),  # aft of the beam: 40° further aft, σ* 30° off
        (75.0, -170.0, 60.0, -150.0),  # overtaking from behind: at most 150°
        (30.0, 8.0, 45.0, 110.0),  # far below: σ* no more than 15° towards the horizon
        (170.0, 8.0, 150.0, 110.0),  # far above: the offset is capped at 60°
    ],
)
def test_references_never_turn_the_aircraft_towards_the_object(
    sigma_deg, gamma_deg, sigma_ref_deg, gamma_ref_deg
):
    avoider = VpcAvoider(
        VpcSettings().with_overrides(
            avoidance={"engage_window_s": 0.2, "side_selection": "position"}
        )
    )
    _, out = _engage(avoider, sigma_deg, gamma_deg)
    assert math.degrees(out.reference[3]) == pytest.approx(sigma_ref_deg)
    assert math.degrees(out.reference[4]) == pytest.approx(gamma_ref_deg)


def _avoid_with_world_bearing(
    avoider: VpcAvoider,
    yaw_rate: float,
    until: float,
    gamma_deg: float = -60.0,
    sigma_deg: float = 80.0,
) -> list[tuple[float, str]]:
    """Avoid with the object's *world* bearing turning at ``yaw_rate`` (the aircraft yaws at
    that rate and sees the object at a fixed γ): 0 is a constant bearing."""
    t, events = 0.0, []
    while t < until:
        out = avoider.step(_state(t, yaw=yaw_rate * t), _feature(t, sigma_deg, gamma_deg))
        events += [(round(t, 2), e) for e in out.events]
        t += 0.04
    return events


@pytest.mark.parametrize("side_escape", [False, True])
def test_a_constant_bearing_while_avoiding_moves_gamma_ref_to_the_other_side_once(side_escape):
    """Judged once, after settling; with a side escape (the object 60° off the nose) the
    watch starts again when its 2 s back-off ends, which changed the line of sight's turn."""
    off = {} if side_escape else {"side_escape_bearing": math.pi}
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.4, **off}))
    events = _avoid_with_world_bearing(avoider, 0.0, 12.0)
    assert [e for _, e in events].count("side_switched") == 1
    assert avoider.counters.side_switches == 1
    assert avoider.counters.side_escapes == int(side_escape)
    switched_at = next(t for t, e in events if e == "side_switched")
    # engaged at 0.4 s, (the back-off's 2 s,) 2 s to settle, then a 2 s window (≥ 90 %
    # of it sampled)
    start = 0.4 + (2.0 if side_escape else 0.0) + 2.0
    assert start + 1.8 <= switched_at <= start + 2.1
    # γ = −60° on a constant bearing: passed behind first (γ* = +110°), then the other side
    assert avoider.reference is not None
    assert math.degrees(avoider.reference[4]) == pytest.approx(-110.0)


def test_j_opt_below_epsilon_on_a_constant_bearing_is_not_a_stop():
    """The feature sits on s* (J_OPT ≤ ε) but its world bearing does not turn: a faster
    object keeping pace, not an escape. The paper's rule alone would stop after 2 s."""
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "side_selection": "position", "stop_threshold": 5.0}
    )
    avoider = VpcAvoider(settings)
    avoider.step(_state(0.0), _feature(0.0, 80.0, 40.0))  # engage; J_OPT large: armed
    assert avoider.mode is Mode.AVOID and avoider.last_output.cost > 5.0
    # From 2 s (min_avoid_time_s) the paper's rule would stop; the first full window of the
    # bearing watch ends at 2 s settle + 1.8 s.
    events = _avoid_with_world_bearing(avoider, 0.0, 3.7, gamma_deg=110.0)
    assert avoider.last_output.cost <= 5.0  # on s*
    assert "stopped" not in [e for _, e in events] and avoider.mode is Mode.AVOID


def test_a_turning_line_of_sight_keeps_the_side():
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.4}))
    events = _avoid_with_world_bearing(avoider, 0.1, 8.0)
    assert "side_switched" not in [e for _, e in events]
    off = VpcAvoider(
        VpcSettings().with_overrides(
            avoidance={"engage_window_s": 0.4, "switch_side_on_constant_bearing": False}
        )
    )
    assert "side_switched" not in [e for _, e in _avoid_with_world_bearing(off, 0.0, 8.0)]


@pytest.mark.parametrize("seed", range(6))
def test_an_object_dead_ahead_gets_the_same_side_whatever_the_noise(seed):
    """σ ≈ 90°, γ ≈ 0 with 1° noise: the documented preference (object left and below:
    turn right, pass above), not the sign of the last noisy sample."""
    rng = np.random.default_rng(seed)
    avoider = VpcAvoider(VpcSettings())
    t, out = 0.0, None
    while avoider.mode is Mode.CRUISE:
        sigma, gamma = 90.0 + rng.normal(0, 1.0), rng.normal(0, 1.0)
        out = avoider.step(_state(t), _feature(t, sigma_deg=sigma, gamma_deg=gamma))
        t += 0.04
    assert math.degrees(out.reference[3]) == pytest.approx(80.0)
    assert math.degrees(out.reference[4]) == pytest.approx(-110.0)


def test_outside_the_deadband_the_side_follows_the_object():
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"side_selection": "position"}))
    t, out = 0.0, None
    while avoider.mode is Mode.CRUISE:
        out = avoider.step(_state(t), _feature(t, sigma_deg=95.0, gamma_deg=5.0))
        t += 0.04
    assert math.degrees(out.reference[3]) == pytest.approx(100.0)  # above: σ* > 90°
    assert math.degrees(out.reference[4]) == pytest.approx(110.0)  # right: γ* > 0


def test_hold_is_bounded_and_then_resumes():
    settings = VpcSettings().with_overrides(avoidance={"engage_window_s": 0.0, "max_hold_s": 2.0})
    avoider = VpcAvoider(settings)
    avoider.step(_state(0.0), _feature(0.0))
    t, modes, stopped_at = 0.04, set(), None
    while t < 10.0 and stopped_at is None:
        out = avoider.step(_state(t), None)
        modes.add(out.mode)
        if "stopped_hold_timeout" in out.events:
            stopped_at = t
        t += 0.04
    assert Mode.HOLD in modes
    # last feature at 0 s, predicted for lost_feature_timeout_s = 0.5 s, then 2 s of HOLD
    assert stopped_at == pytest.approx(2.5, abs=0.05)
    assert avoider.mode is Mode.RESUME


def test_a_feature_lost_again_and_again_resumes_instead_of_chattering():
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "max_feature_losses": 2, "max_hold_s": 100.0}
    )
    avoider = VpcAvoider(settings)
    t, names = 0.0, []
    while t < 20.0 and avoider.mode is not Mode.RESUME:
        seen = (t % 2.0) < 0.6  # 0.6 s seen, 1.4 s lost: a feature at the edge of view
        out = avoider.step(_state(t), _feature(t) if seen else None)
        names += list(out.events)
        t += 0.04
    assert names.count("feature_lost") == 3 and names.count("reacquired") == 2
    assert names[-1] == "stopped_feature_lost" and avoider.mode is Mode.RESUME


def test_the_altitude_stays_within_the_excursion_of_the_held_altitude():
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "max_altitude_excursion_m": 0.5}
    )
    avoider = VpcAvoider(settings)
    hover = settings.model.hover_thrust_n
    avoider.step(_state(0.0), _feature(0.0))  # holds 1.0 m: band [0.5, 1.5] m
    high = AircraftState(time_s=0.04, position_ned=np.array([0.0, 0.0, -1.8]))
    out = avoider.step(high, _feature(0.04))
    assert out.thrust_n < hover and out.v_down_ref > 0  # descending back into the band
    assert avoider.counters.altitude_guarded == 1
    inside = AircraftState(time_s=0.08, position_ned=np.array([0.0, 0.0, -1.4]))
    avoider.step(inside, _feature(0.08))
    assert avoider.counters.altitude_guarded == 1


def _after_one_engagement() -> tuple[VpcAvoider, float]:
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.4, "max_avoid_time_s": 1.0, "rearm_delay_s": 0.5}
    )
    avoider = VpcAvoider(settings)
    t = 0.0
    while avoider.mode is not Mode.RESUME:
        avoider.step(_state(t), _feature(t))
        t += 0.04
    while avoider.mode is not Mode.CRUISE:
        avoider.step(_state(t), None)
        t += 0.04
    return avoider, t


def test_an_object_left_behind_does_not_engage_again_but_a_new_one_ahead_does():
    avoider, t = _after_one_engagement()
    start = t
    while t < start + 3.0:  # aft and drifting aft at 0.1 rad/s: being left behind
        gamma = 120.0 + math.degrees(0.1 * (t - start))
        avoider.step(_state(t), _feature(t, gamma_deg=gamma))
        t += 0.04
    assert avoider.mode is Mode.CRUISE and avoider.counters.engagements == 1
    assert avoider.counters.passed_ignored >= 5
    assert [e for _, e in avoider.counters.events].count("passed_object_ignored") == 1
    while avoider.mode is Mode.CRUISE and t < start + 5.0:  # something ahead now
        avoider.step(_state(t), _feature(t, gamma_deg=10.0))
        t += 0.04
    assert avoider.mode is Mode.AVOID and avoider.counters.engagements == 2


def test_an_object_closing_from_behind_still_engages():
    avoider, t = _after_one_engagement()
    start = t
    while avoider.mode is Mode.CRUISE and t < start + 3.0:  # aft, moving forward
        gamma = 160.0 - math.degrees(0.1 * (t - start))
        avoider.step(_state(t), _feature(t, gamma_deg=gamma))
        t += 0.04
    assert avoider.mode is Mode.AVOID and avoider.counters.passed_ignored == 0


def test_a_long_flight_past_a_static_object_engages_once():
    """Fig. 5 flown on for 90 s: before, it engaged again each time re-arming (3 times)."""
    scenario = load_scenario(Path(__file__).resolve().parents[1] / "config/scenarios/fig5.yaml")
    scenario = dataclasses.replace(scenario, duration_s=90.0, stop_after_resume_s=None)
    result = run_scenario(scenario)
    names = [e for _, e in result.events]
    assert names.count("engaged") == 1 and "passed_object_ignored" in names
    assert not result.metrics["violated_safety"]


@pytest.mark.parametrize(("lead_s", "guarded"), [(1.0, True), (0.0, False)])
def test_the_altitude_guard_acts_before_a_descent_reaches_the_floor(lead_s, guarded):
    settings = VpcSettings().with_overrides(
        avoidance={"engage_window_s": 0.0, "altitude_guard_lead_s": lead_s}
    )
    avoider = VpcAvoider(settings)
    avoider.step(_state(0.0), _feature(0.0))
    # 0.5 m up, 0.2 m above the 0.3 m floor, descending at 0.4 m/s: there in 0.5 s
    sinking = AircraftState(time_s=0.04, position_ned=np.array([0.0, 0.0, -0.5]), v_down=0.4)
    out = avoider.step(sinking, _feature(0.04))
    assert (avoider.counters.altitude_guarded == 1) is guarded
    if guarded:  # braking the descent at the present altitude, with the thrust bound (the
        # stiff loop: the cruise loop's 2/s would leave 1.08 × hover and overshoot the floor)
        assert out.thrust_n == pytest.approx(settings.thrust_bounds_n[1])
        assert out.v_down_ref == 0.0


FORWARD_VIEW_DEG = (70.0, 110.0, -37.0, 37.0)  # a 90° forward camera's box, 8° margin


def _forward_view_avoider(**avoidance) -> VpcAvoider:
    settings = VpcSettings().with_overrides(
        avoidance={"coverage_deg": list(FORWARD_VIEW_DEG), **avoidance}
    )
    return VpcAvoider(settings)


@pytest.mark.parametrize(
    ("sigma_deg", "edge_entry", "sigma_ref_deg"),
    [
        (81.0, False, 80.0),  # full view: the paper's 10° (9° − 15° allowance is less)
        (81.0, True, 51.0),  # at a limited view's edge: 9° + 30° below the horizon
        (114.0, True, 144.0),  # above: 24° + 30° above it
        (114.0, False, 100.0),  # full view: 24° − 15° < 10°
        (40.0, True, 30.0),  # 50° + 30° is capped at 60°
    ],
)
def test_a_limited_view_takes_sigma_star_away_from_the_objects_altitude(
    sigma_deg, edge_entry, sigma_ref_deg
):
    """|σ* − 90°| = |σ₀ − 90°| + 30° for an object at a limited view's edge, written out:
    the vertical escape away from the object (a forward camera sees it late and close)."""
    from spherical_vpc_ros.core.vpc.reference_choice import choose_references

    settings = VpcSettings().with_overrides(avoidance={"side_selection": "position"})
    feature = _feature(0.0, sigma_deg, 20.0)
    sigma_ref, _ = choose_references(settings.avoidance, [], feature, edge_entry=edge_entry)
    assert math.degrees(sigma_ref) == pytest.approx(sigma_ref_deg)


def test_an_object_entering_at_a_forward_views_edge_gets_sigma_star_away_from_it():
    """First seen 2° inside the box's side (just come in): σ* 9° + 30° below the horizon
    (the view, which leaves it no escape, given up); first seen well inside it (17°): the
    paper's 80°."""
    edge = _forward_view_avoider(engage_window_s=0.2, side_selection="position")
    _, out = _engage(edge, 81.0, 35.0)
    assert edge.counters.view_given_up == 1
    assert math.degrees(out.reference[3]) == pytest.approx(51.0)
    inside = _forward_view_avoider(engage_window_s=0.2, side_selection="position")
    _, out = _engage(inside, 81.0, 20.0)
    assert math.degrees(out.reference[3]) == pytest.approx(80.0)


def test_with_a_forward_view_s_star_and_the_prediction_stay_in_view():
    def fly(avoider: VpcAvoider) -> tuple[object, float]:
        t, out = _engage(avoider, 80.0, 21.0)
        worst = 0.0
        for _ in range(25):  # turning at 0.8 rad/s: the object swings out towards the edge
            out = avoider.step(_state(t, yaw_rate=-0.8), _feature(t, 80.0, 21.0))
            assert out.solve is not None and out.solve.ok
            worst = max(worst, float(np.max(np.abs(out.solve.states[1:, 4]))))
            t += 0.04
        return out, math.degrees(worst)

    free, free_worst = fly(VpcAvoider(VpcSettings()))
    assert math.degrees(free.reference[4]) == pytest.approx(110.0)  # the paper's γ*
    assert free_worst > 38.5  # the plan takes the object out of a forward camera's view
    viewed, viewed_worst = fly(_forward_view_avoider())
    assert math.degrees(viewed.reference[4]) == pytest.approx(37.0)  # the box's edge
    assert math.degrees(viewed.reference[3]) == pytest.approx(80.0)
    assert viewed_worst <= 37.0 + 1e-6  # (24a) on the view: the prediction stays inside


def test_a_feature_drifting_out_of_view_is_let_pass_not_chased():
    avoider = _forward_view_avoider()
    t, out = _engage(avoider, 75.0, 20.0)
    assert math.degrees(out.reference[4]) == pytest.approx(37.0)
    for gamma in np.linspace(30.0, 44.0, 15):  # the object passes: γ grows by itself
        out = avoider.step(_state(t), _feature(t, 75.0, float(gamma)))
        t += 0.04
    assert math.degrees(out.reference[4]) == pytest.approx(44.0)  # s* follows it out
    # Lost there, at the edge of the view: keep flying on, do not hover next to it — at
    # lost_edge_speed_ratio (2) × the cruise speed: it may still be closing, out of sight.
    lost = [avoider.step(_state(t + 0.04 * k), None) for k in range(1, 20)]
    hold = [o for o in lost if o.mode is Mode.HOLD]
    assert any("lost_at_view_edge" in o.events for o in lost)
    assert hold and all(o.forward_speed_ref == pytest.approx(0.4) for o in hold)
    # ... turning away from it (left: it was on the right) to put it at 110°
    assert all(o.yaw_rate_cmd < -0.1 for o in hold[:5])


def _drifted_out_past_the_edge(avoider: VpcAvoider, gamma_deg: float) -> float:
    """Engage an object at ``gamma_deg`` and let it drift out past the view's edge: the
    time of the next step."""
    t, _ = _engage(avoider, 75.0, gamma_deg)
    for gamma in np.linspace(abs(gamma_deg), 44.0, 10):
        avoider.step(_state(t), _feature(t, 75.0, math.copysign(float(gamma), gamma_deg)))
        t += 0.04
    return t


def _lost_at_the_edge_and_rearmed(avoider: VpcAvoider, gamma_deg: float) -> tuple[float, object]:
    """Engage an object at ``gamma_deg``, let it drift out past the view's edge, fly the
    HOLD and RESUME out; the time and output of the re-arming step."""
    t = _drifted_out_past_the_edge(avoider, gamma_deg)
    while True:
        out = avoider.step(_state(t), None)
        if "rearmed" in out.events:
            return t, out
        assert t < 60.0
        t += 0.04


@pytest.mark.parametrize("gamma_deg", [25.0, -25.0])
def test_after_losing_an_object_at_the_edge_the_return_looks_towards_its_side(gamma_deg):
    """Lost at the right (left) edge: once re-armed, CRUISE turns to the old heading + 30°
    (− 30°), holds it 2 s from reaching it, then turns back to the old heading."""
    avoider = _forward_view_avoider()
    a = avoider.settings.avoidance
    t, out = _lost_at_the_edge_and_rearmed(avoider, gamma_deg)
    assert "return_look" in out.events and avoider.counters.return_looks == 1
    side = math.copysign(1.0, gamma_deg)
    look = side * a.return_look_angle
    b = avoider.settings.bounds  # (flying yaw 0; 60° at the heading gain: at the bound)
    turn = float(np.clip(a.heading_gain * look, b.yaw_rate_cmd_min, b.yaw_rate_cmd_max))
    assert out.yaw_rate_cmd == pytest.approx(turn) and abs(turn) > 0.1
    t += 0.04
    reached_at = t
    while t < reached_at + a.return_look_s - 0.05:  # along the look's heading: held
        out = avoider.step(_state(t, yaw=look), None)
        assert abs(out.yaw_rate_cmd) < 1e-9 and out.mode is Mode.CRUISE
        t += 0.04
    out = avoider.step(_state(reached_at + a.return_look_s + 0.01, yaw=look), None)
    assert out.events == ("return_look_done",)
    assert out.yaw_rate_cmd == pytest.approx(-turn)  # back to the old one


@pytest.mark.parametrize("ratio", [0.0, 0.5, 1.0])
def test_the_return_look_flies_at_its_speed_ratio_and_then_at_the_held_speed(ratio):
    """While the look turns and holds its heading the forward speed is
    return_look_speed_ratio × the held one (0: it turns on the spot); once it is done, the
    held speed again."""
    avoider = _forward_view_avoider(return_look_speed_ratio=ratio)
    a = avoider.settings.avoidance
    t, out = _lost_at_the_edge_and_rearmed(avoider, 25.0)
    held = avoider.hold.forward_speed
    assert "return_look" in out.events and held > 0.1
    assert out.forward_speed_ref == pytest.approx(ratio * held)
    look, t = a.return_look_angle, t + 0.04
    reached_at = t
    while t < reached_at + a.return_look_s - 0.05:
        out = avoider.step(_state(t, yaw=look), None)
        assert out.forward_speed_ref == pytest.approx(ratio * held)
        t += 0.04
    out = avoider.step(_state(reached_at + a.return_look_s + 0.01, yaw=look), None)
    assert out.events == ("return_look_done",)
    assert out.forward_speed_ref == pytest.approx(held)


@pytest.mark.parametrize(("yaw_at_loss", "side"), [(0.0, 1.0), (2.6, -1.0), (-2.6, -1.0)])
def test_the_return_look_turns_to_the_side_of_the_old_course_the_object_was_last_on(
    yaw_at_loss, side
):
    """The look turns off the *old* course (yaw 0): lost at the right edge (γ = 44°) while
    flying yaw 2.6 rad, the object's last bearing, 2.6 + 0.77 rad, is 167° to the *left* of
    that course (its γ alone said right); at −2.6 rad, 106° to the left."""
    avoider = _forward_view_avoider()
    a = avoider.settings.avoidance
    t, _ = _engage(avoider, 75.0, 25.0)
    for gamma in np.linspace(25.0, 44.0, 10):
        avoider.step(_state(t, yaw=yaw_at_loss), _feature(t, 75.0, float(gamma)))
        t += 0.04
    out = None
    while out is None or "rearmed" not in out.events:
        out = avoider.step(_state(t, yaw=yaw_at_loss), None)
        assert t < 60.0
        t += 0.04
    assert "return_look" in out.events
    look = side * a.return_look_angle
    held = avoider.step(_state(t, yaw=look), None)  # along the look's heading: held
    assert held.mode is Mode.CRUISE and abs(held.yaw_rate_cmd) < 1e-9
    other = avoider.step(_state(t + 0.04, yaw=-look), None)  # not the other side's
    assert abs(other.yaw_rate_cmd) > 0.1


def _lost_at_the_edge_for_good(avoider: VpcAvoider, gamma_deg: float) -> float:
    """Engage an object at ``gamma_deg``, let it drift out past the view's edge and fly
    the HOLD out: the time of the stop (stopped_passed_out_of_view)."""
    t = _drifted_out_past_the_edge(avoider, gamma_deg)
    while avoider.mode is not Mode.RESUME:
        out = avoider.step(_state(t), None)
        assert t < 30.0
        t += 0.04
    assert "stopped_passed_out_of_view" in out.events
    return t - 0.04


@pytest.mark.parametrize("gamma_deg", [25.0, -25.0])
def test_an_object_lost_out_of_view_and_seen_again_in_resume_engages_at_once(gamma_deg):
    """Lost at the view's edge and not seen for max_hold_s: seen again while RESUME flies
    on (before rearm_delay_s), it has not passed — a window of it engages (a descender
    back in view 1.7 s after such a stop, ignored for 5 s: met at 0.30 m); the return
    look due at the re-arm is dropped with it."""
    avoider = _forward_view_avoider()
    a = avoider.settings.avoidance
    stopped = _lost_at_the_edge_for_good(avoider, gamma_deg)
    t = stopped + 1.0
    while avoider.mode is Mode.RESUME:
        avoider.step(_state(t), _feature(t, 80.0, gamma_deg * 0.8))
        assert t < stopped + a.rearm_delay_s - 1.0  # long before the re-arm
        t += 0.04
    assert avoider.mode is Mode.AVOID and avoider.counters.engagements == 2
    assert t - (stopped + 1.0) == pytest.approx(a.engage_window_s, abs=0.09)
    assert avoider._look_side == 0.0  # no return look due any more


def test_after_a_stop_that_saw_the_object_last_in_view_resume_ignores_detections():
    """A time-bound (or J_OPT) stop saw the object last inside the view: RESUME turns
    away from it and ignores detections until rearm_delay_s, as before."""
    avoider = _forward_view_avoider(max_avoid_time_s=0.5)
    a = avoider.settings.avoidance
    t, _ = _engage(avoider, 80.0, 20.0)
    while avoider.mode is Mode.AVOID:
        avoider.step(_state(t), _feature(t, 80.0, 20.0))
        t += 0.04
    stopped = t - 0.04
    assert avoider.mode is Mode.RESUME
    while t < stopped + a.rearm_delay_s - 0.05:
        out = avoider.step(_state(t), _feature(t, 80.0, 20.0))
        assert out.mode is Mode.RESUME
        t += 0.04
    assert avoider.counters.engagements == 1


def test_a_return_look_that_never_gets_there_ends_at_its_deadline():
    avoider = _forward_view_avoider()
    a, b = avoider.settings.avoidance, avoider.settings.bounds
    t, _ = _lost_at_the_edge_and_rearmed(avoider, 25.0)
    # a half turn at 0.8 rad/s, then settling at 1/s from 0.8 rad of error to 5°
    turn = math.pi / b.yaw_rate_cmd_max + math.log(0.8 / math.radians(5.0)) / a.heading_gain
    deadline = t + turn + a.return_look_s
    assert avoider.step(_state(deadline - 0.05), None).yaw_rate_cmd > 0.1
    out = avoider.step(_state(deadline + 0.01), None)
    assert out.events == ("return_look_done",) and abs(out.yaw_rate_cmd) < 1e-9


@pytest.mark.parametrize(
    "avoider",
    [
        VpcAvoider(VpcSettings()),  # the whole sphere seen
        _forward_view_avoider(return_look_angle=0.0),  # off
        _forward_view_avoider(return_look_s=0.0),  # off
    ],
    ids=["full-coverage", "angle-off", "time-off"],
)
def test_no_return_look_with_the_whole_sphere_seen_or_when_off(avoider):
    _, out = _lost_at_the_edge_and_rearmed(avoider, 25.0)
    assert "return_look" not in out.events and avoider.counters.return_looks == 0
    assert abs(out.yaw_rate_cmd) < 1e-9 or not _limited_view_of(avoider)


def test_a_detection_during_the_return_look_engages_and_ends_the_look():
    avoider = _forward_view_avoider()
    t, _ = _lost_at_the_edge_and_rearmed(avoider, 25.0)
    give_up = t + 2.0
    while avoider.mode is Mode.CRUISE:
        t += 0.04
        out = avoider.step(_state(t), _feature(t, 80.0, 10.0))
        assert t < give_up
    assert out.mode is Mode.AVOID and "engaged" in out.events
    assert avoider._look_yaw is None


@pytest.mark.parametrize(
    ("limited", "gamma_deg", "flies_on"),
    # 35°: at the view's edge, the view is given up at once — and still flown on after
    [(True, 20.0, True), (True, 35.0, True), (False, 20.0, False)],
)
def test_after_a_stop_in_a_limited_view_resume_flies_on_before_turning_back(
    limited, gamma_deg, flies_on
):
    """A stop with a forward camera (its view kept or given up): the object may still be
    ahead and closing, so RESUME holds the altitude of the stop until re-armed, on the
    heading that puts the object's last bearing at |γ_ref| = 110°, turning away from it
    (flying on with it at γ passes it at only r·sin γ); under full coverage RESUME returns
    to the course held before, as in the paper."""
    avoidance = {"max_avoid_time_s": 0.5, "rearm_delay_s": 2.0}
    if limited:
        avoider = _forward_view_avoider(**avoidance)
    else:
        avoider = VpcAvoider(VpcSettings().with_overrides(avoidance=avoidance))
    t, _ = _engage(avoider, 80.0, gamma_deg)
    turned = AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, -1.6]), yaw=0.5)
    events: list[str] = []
    for k in range(40):  # until the engagement ends (here on the time bound)
        turned = dataclasses.replace(turned, time_s=t + 0.04 * k)
        out = avoider.step(turned, _feature(turned.time_s, 80.0, gamma_deg))
        events += out.events
        if avoider.mode is Mode.RESUME:
            break
    assert "stopped_timeout" in events
    resume = [
        avoider.step(dataclasses.replace(turned, time_s=turned.time_s + 0.04 * k), None)
        for k in range(1, 10)
    ]
    assert all(o.mode is Mode.RESUME for o in resume)
    if flies_on:  # at 1.6 m, turning left: the object (right, at γ) goes to 110°
        assert all(o.yaw_rate_cmd < -0.1 and abs(o.v_down_ref) < 1e-9 for o in resume)
        away = 0.5 - math.radians(110.0 - gamma_deg)
        there = avoider.step(
            dataclasses.replace(turned, time_s=turned.time_s + 0.4, yaw=away), None
        )
        assert there.mode is Mode.RESUME and abs(there.yaw_rate_cmd) < 0.02
    else:  # back towards yaw 0 and 1.0 m: turn left, descend
        assert all(o.yaw_rate_cmd < -0.1 and o.v_down_ref > 0.1 for o in resume)
    # Re-armed: the object was last seen inside the view, so no return look (LOOK_STOPS)
    rearmed = avoider.step(dataclasses.replace(turned, time_s=turned.time_s + 2.1), None)
    assert "rearmed" in rearmed.events and "return_look" not in rearmed.events


def test_a_crosser_on_a_constant_bearing_in_a_forward_view_is_passed_behind():
    """First seen 35° off the nose (come in from the side) and held there on a constant
    world bearing: the switch across the nose is made inside the view (γ* −37° → +37°,
    turning towards where it comes from), the view kept; a constant bearing first seen
    near the nose gives the view up instead (next test)."""
    avoider = _forward_view_avoider(engage_window_s=0.4)
    names, gamma_refs = [], []
    for k in range(150):  # 6 s at a constant bearing (the aircraft does not yaw)
        out = avoider.step(_state(0.04 * k), _feature(0.04 * k, 92.0, -35.0))
        names += out.events
        if out.reference is not None:
            gamma_refs.append(round(math.degrees(out.reference[4]), 3))
    assert gamma_refs[0] == pytest.approx(-37.0)  # kept on its side first
    assert names.count("side_switched") == 1 and "view_given_up" not in names
    assert avoider.counters.view_given_up == 0 and avoider.counters.side_switches == 1
    assert math.degrees(avoider.reference[4]) == pytest.approx(37.0)
    # the bound: from 25° (limited_view_switch_bearing) off the nose, not nearer
    nearer = _forward_view_avoider(engage_window_s=0.4, limited_view_switch_bearing_deg=36.0)
    events = _avoid_with_world_bearing(nearer, 0.0, 6.0, gamma_deg=-35.0, sigma_deg=92.0)
    names = [e for _, e in events]
    assert "view_given_up" in names and "side_switched" not in names
    # a given s* (reference_mode: fixed, fig. 4's spiral tracking) is flown as given
    fixed = _forward_view_avoider(engage_window_s=0.4, reference_mode="fixed")
    events = _avoid_with_world_bearing(fixed, 0.0, 6.0, gamma_deg=-35.0, sigma_deg=92.0)
    assert "side_switched" not in [e for _, e in events]


def test_a_constant_bearing_inside_a_forward_view_gives_the_view_up():
    """Held inside a forward camera's view on a constant world bearing (a collision course
    the view leaves no escape from): the watch lets the view go and s* becomes the
    unconstrained one; a loss after that, at the view's edge, flies on (no hover)."""
    avoider = _forward_view_avoider(engage_window_s=0.4)
    events = _avoid_with_world_bearing(avoider, 0.0, 6.0, gamma_deg=-15.0)
    names = [e for _, e in events]
    assert names.count("view_given_up") == 1 and "side_switched" not in names
    assert avoider.counters.view_given_up == 1
    assert avoider.reference is not None
    assert abs(math.degrees(avoider.reference[4])) == pytest.approx(110.0)  # the paper's γ*
    t = 6.0
    for gamma in np.linspace(-34.0, -44.0, 10):  # it leaves the view at the side
        avoider.step(_state(t), _feature(t, 80.0, float(gamma)))
        t += 0.04
    lost = [avoider.step(_state(t + 0.04 * k), None) for k in range(1, 20)]
    assert any("lost_at_view_edge" in o.events for o in lost)
    assert all(o.forward_speed_ref == pytest.approx(0.4) for o in lost if o.mode is Mode.HOLD)
    # A static object's line of sight turns in the world: the view is kept.
    turning = _forward_view_avoider(engage_window_s=0.4)
    kept = [e for _, e in _avoid_with_world_bearing(turning, 0.1, 6.0, gamma_deg=-15.0)]
    assert "view_given_up" not in kept


def test_a_feature_lost_inside_the_view_still_holds_as_in_the_paper():
    avoider = _forward_view_avoider()
    t, _ = _engage(avoider, 80.0, 5.0)
    lost = [avoider.step(_state(t + 0.04 * k), None) for k in range(1, 20)]
    hold = [o for o in lost if o.mode is Mode.HOLD]
    assert hold and all(o.forward_speed_ref == 0.0 for o in hold)
    assert not any("lost_at_view_edge" in o.events for o in lost)


def test_coverage_settings_are_validated():
    with pytest.raises(ConfigError):
        VpcSettings().with_overrides(avoidance={"coverage_deg": [70.0, 110.0, -37.0]})


def test_a_view_that_leaves_no_escape_is_given_up_for_the_escape():
    """The object already at the corner of a forward camera's view, on a collision course:
    s* inside the view would be where it is (no avoidance at all), so s* is the unclipped
    one and the object is let go out of view."""
    avoider = _forward_view_avoider()
    _, out = _engage(avoider, 120.0, -36.0)
    assert avoider.counters.view_given_up == 1
    assert math.degrees(out.reference[4]) == pytest.approx(-110.0)  # the paper's, not −37°
    # at the view's edge: 30° + 30° further from the horizon than σ₀ (the cap, 60°)
    assert math.degrees(out.reference[3]) == pytest.approx(150.0)
    inside = _forward_view_avoider()
    _, out = _engage(inside, 80.0, 5.0)
    assert inside.counters.view_given_up == 0
    assert math.degrees(out.reference[4]) == pytest.approx(37.0)


def test_the_view_bound_holds_a_feature_pushed_towards_the_edge():
    """Tracking s* at the edge of a ±30° view while yawing at 0.8 rad/s the wrong way: the
    cost alone lets the plan overshoot the edge by ~1°; (24a) on the view does not."""
    avoider = VpcAvoider(
        VpcSettings().with_overrides(avoidance={"coverage_deg": [70.0, 110.0, -30.0, 30.0]})
    )
    t, out = _engage(avoider, 80.0, 10.0)
    assert math.degrees(out.reference[4]) == pytest.approx(30.0)
    worst = 0.0
    for _ in range(25):
        out = avoider.step(_state(t, yaw_rate=-0.8), _feature(t, 80.0, 27.0))
        assert out.solve is not None and out.solve.ok
        worst = max(worst, float(np.max(np.abs(out.solve.states[1:, 4]))))
        t += 0.04
    assert math.degrees(worst) <= 30.0 + 1e-6


@pytest.mark.parametrize(
    ("gamma0_deg", "on_s_star_deg", "stops"),
    [
        (60.0, (80.0, 110.0), True),  # forward of the beam: the paper's stop
        (-150.0, (60.0, -150.0), False),  # aft of it: an object overtaking
    ],
)
def test_an_object_first_seen_aft_is_not_let_go_on_j_opt_below_epsilon(
    gamma0_deg, on_s_star_deg, stops
):
    """J_OPT ≤ ε with the line of sight turning is the paper's stop; but an object first
    seen aft of the beam on a collision course is faster than the aircraft, and held at s*
    it can still close (fisheye campaign: both J_OPT stops of 500 overtaking encounters
    were met after it, 0.47 and 0.20 m). It ends on the time bound, and RESUME flies on."""
    settings = VpcSettings().with_overrides(
        avoidance={
            "engage_window_s": 0.0,
            "side_selection": "position",
            "stop_threshold": 5.0,
            "max_avoid_time_s": 8.0,
            "side_escape_bearing": math.pi,  # (its fly-on altitude: tested on its own)
        }
    )
    avoider = VpcAvoider(settings)
    avoider.step(_state(0.0), _feature(0.0, 80.0, gamma0_deg))
    assert avoider.mode is Mode.AVOID and avoider.last_output.cost > 5.0
    assert [round(math.degrees(r)) for r in avoider.reference[3:5]] == list(on_s_star_deg)
    events, t = [], 0.04
    while t < 7.9 and avoider.mode is Mode.AVOID:  # the line of sight turns at 0.08 rad/s
        state = AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, -1.4]), yaw=0.08 * t)
        events += avoider.step(state, _feature(t, *on_s_star_deg)).events
        t += 0.04
    assert avoider.last_output.cost <= 5.0 or not stops
    assert ("stopped" in events) is stops
    if not stops:
        assert avoider.mode is Mode.AVOID
        state = AircraftState(time_s=8.1, position_ned=np.array([0.0, 0.0, -1.4]), yaw=0.648)
        out = avoider.step(state, _feature(8.1, *on_s_star_deg))
        assert "stopped_timeout" in out.events and out.mode is Mode.RESUME
        # flies on at the stop's heading and altitude (not back to yaw 0 and 1.0 m)
        assert abs(out.yaw_rate_cmd) < 1e-9 and abs(out.v_down_ref) < 1e-9


def _looking(avoider: VpcAvoider, down: float = -1.0, seconds: float = 1.0) -> float:
    """Cruise ``seconds`` with nothing in view (at NED down ``down``); the time reached."""
    t = 0.0
    while t < seconds:
        avoider.step(dataclasses.replace(_state(t), position_ned=np.array([0.0, 0.0, down])), None)
        t += 0.04
    return t


@pytest.mark.parametrize(("sigma_deg", "climbs"), [(85.0, True), (100.0, False)])
def test_an_edge_entry_escapes_vertically_and_backs_off_from_its_first_detection(
    sigma_deg, climbs
):
    """An object coming in at a forward view's edge (35°, 2° inside the box) after 1 s of
    looking: from its first detection — before the engage window is full — the aircraft
    backs off at cruise speed and climbs (object at or below the horizon) or descends at
    the v_z bound, with the thrust at its bound; then AVOID keeps both. Seen well inside
    the view: cruise."""
    avoider = _forward_view_avoider()
    hover = avoider.settings.model.hover_thrust_n
    lo, hi = avoider.settings.thrust_bounds_n
    t = _looking(avoider)
    first = avoider.step(_state(t), _feature(t, sigma_deg, 35.0))
    assert first.mode is Mode.CRUISE  # the window (0.4 s) has only begun
    assert first.events == ("edge_escape", "edge_sidestep")
    assert avoider.counters.edge_escapes == 1
    assert first.forward_speed_ref == pytest.approx(-0.2)
    assert first.v_down_ref == pytest.approx(-0.4 if climbs else 0.4)
    assert first.thrust_n == pytest.approx(hi if climbs else lo)
    while avoider.mode is Mode.CRUISE:
        t += 0.04
        out = avoider.step(_state(t), _feature(t, sigma_deg, 35.0))
    for _ in range(5):
        t += 0.04
        out = avoider.step(_state(t), _feature(t, sigma_deg, 35.0))
        assert out.mode is Mode.AVOID and out.forward_speed_ref == pytest.approx(-0.2)
        assert (out.thrust_n > 1.1 * hover) if climbs else (out.thrust_n < 0.9 * hover)
    inside = _forward_view_avoider()
    t = _looking(inside)
    out = inside.step(_state(t), _feature(t, sigma_deg, 10.0))
    assert out.forward_speed_ref == pytest.approx(0.2) and abs(out.v_down_ref) < 1e-9


@pytest.mark.parametrize("gamma_deg", [35.0, -36.0])
def test_an_edge_entry_at_a_side_edge_steps_away_from_the_object(gamma_deg):
    """Come in at a side edge: for edge_sidestep_s from its first detection (CRUISE, then
    AVOID) the lateral reference is ratio·v·(−sin γ₀) — away from the object, the
    direction that takes the range rate up first; then 0 again."""
    avoider = _forward_view_avoider()
    a, v = avoider.settings.avoidance, avoider.settings.model.forward_speed_mps
    expected = -a.edge_sidestep_speed_ratio * v * math.sin(math.radians(gamma_deg))
    assert abs(expected) > 0.1 and math.copysign(1.0, expected) == -math.copysign(1.0, gamma_deg)
    t = first_t = _looking(avoider)
    modes = set()
    while t < first_t + a.edge_sidestep_s - 0.02:
        out = avoider.step(_state(t), _feature(t, 88.0, gamma_deg))
        assert out.lateral_speed_ref == pytest.approx(expected)
        modes.add(out.mode)
        t += 0.04
    assert modes == {Mode.CRUISE, Mode.AVOID}
    while t < first_t + a.edge_sidestep_s + 0.2:
        out = avoider.step(_state(t), _feature(t, 88.0, gamma_deg))
        t += 0.04
    assert out.mode is Mode.AVOID and out.lateral_speed_ref == 0.0
    assert [e for _, e in avoider.counters.events].count("edge_sidestep") == 1


@pytest.mark.parametrize(
    ("avoidance", "sigma_deg", "gamma_deg"),
    [
        ({}, 72.0, 20.0),  # at the σ edge (2° inside): the vertical escape only
        ({"edge_sidestep_speed_ratio": 0.0}, 88.0, 35.0),  # off
        ({"edge_sidestep_s": 0.0}, 88.0, 35.0),  # off
    ],
)
def test_no_sidestep_at_a_sigma_edge_or_when_off(avoidance, sigma_deg, gamma_deg):
    avoider = _forward_view_avoider(**avoidance)
    t = _looking(avoider)
    out = avoider.step(_state(t), _feature(t, sigma_deg, gamma_deg))
    assert "edge_escape" in out.events and "edge_sidestep" not in out.events
    assert out.lateral_speed_ref == 0.0


def test_a_called_off_edge_escape_ends_its_sidestep():
    """A glimpse at the side edge, then nothing for longer than max_hold_s while the
    side-step would still last: the call-off ends both."""
    avoider = _forward_view_avoider(edge_sidestep_s=10.0)
    t = _looking(avoider)
    assert avoider.step(_state(t), _feature(t, 88.0, 35.0)).lateral_speed_ref < -0.1
    hold_s = avoider.settings.avoidance.max_hold_s
    assert avoider.step(_state(t + hold_s - 0.1), None).lateral_speed_ref < -0.1
    after = avoider.step(_state(t + hold_s + 0.1), None)
    assert after.events == ("edge_escape_called_off",) and after.lateral_speed_ref == 0.0


def test_an_object_at_the_edge_from_the_first_frames_did_not_come_in():
    """Seen at the edge within an engage window of the avoider's start (as an encounter
    that begins with a distant object there): no escape, the usual engagement."""
    avoider = _forward_view_avoider()
    t, out = 0.0, None
    while avoider.mode is Mode.CRUISE:
        out = avoider.step(_state(t), _feature(t, 85.0, 35.0))
        assert out.forward_speed_ref == pytest.approx(0.2)
        assert out.mode is Mode.AVOID or abs(out.v_down_ref) < 1e-9
        t += 0.04
    out = avoider.step(_state(t), _feature(t, 85.0, 35.0))
    assert out.mode is Mode.AVOID and out.forward_speed_ref == pytest.approx(0.2)


@pytest.mark.parametrize(
    "avoider",
    [
        VpcAvoider(VpcSettings()),  # the whole sphere seen: no edge
        _forward_view_avoider(edge_escape_altitude_m=0.0),  # off
    ],
    ids=["full-coverage", "off"],
)
def test_no_edge_escape_without_a_limited_view_or_when_off(avoider):
    """No edge escape; the whole sphere seen, the side escape's climb is what starts (its
    own tests below), never a back-off before the engagement."""
    t = _looking(avoider)
    out = avoider.step(_state(t), _feature(t, 85.0, 35.0))
    assert out.forward_speed_ref == pytest.approx(0.2)
    assert avoider.counters.edge_escapes == 0 and "edge_escape" not in out.events
    assert ("side_escape_started" in out.events) is (not _limited_view_of(avoider))
    if _limited_view_of(avoider):
        assert abs(out.v_down_ref) < 1e-9


def test_an_edge_escape_without_an_engagement_is_held_then_called_off():
    """One detection at the edge, then nothing (it went out of the view again, or was a
    glint): the escape holds for max_hold_s past it, then the aircraft cruises back."""
    avoider = _forward_view_avoider()
    t = _looking(avoider)
    avoider.step(_state(t), _feature(t, 85.0, 35.0))
    hold_s = avoider.settings.avoidance.max_hold_s
    climbed = dataclasses.replace(
        _state(t + hold_s - 0.1), position_ned=np.array([0.0, 0.0, -1.6])
    )
    during = avoider.step(climbed, None)
    assert during.forward_speed_ref == pytest.approx(-0.2)
    assert abs(during.v_down_ref) < 1e-9  # at the escape's 1.0 + 0.6 m
    after = avoider.step(dataclasses.replace(climbed, time_s=t + hold_s + 0.1), None)
    assert after.mode is Mode.CRUISE and after.forward_speed_ref == pytest.approx(0.2)
    assert after.events == ("edge_escape_called_off",)
    assert after.v_down_ref == pytest.approx(0.4)  # back down to the held 1.0 m


def test_an_edge_escape_stays_inside_the_altitude_envelope():
    """Held 0.5 m above the 0.3 m floor, an object above at the edge: the descent stops at
    the floor, not 0.6 m down; with no room at all there is no vertical escape."""
    avoider = _forward_view_avoider()
    t = _looking(avoider, down=-0.8)
    low = dataclasses.replace(_state(t), position_ned=np.array([0.0, 0.0, -0.8]))
    assert avoider.step(low, _feature(t, 100.0, 35.0)).v_down_ref > 0.3  # descends
    at_floor = dataclasses.replace(low, time_s=t + 0.04, position_ned=np.array([0.0, 0.0, -0.3]))
    assert abs(avoider.step(at_floor, None).v_down_ref) < 1e-9
    floor = _forward_view_avoider()
    t = _looking(floor, down=-0.3)
    at = dataclasses.replace(_state(t), position_ned=np.array([0.0, 0.0, -0.3]))
    assert abs(floor.step(at, _feature(t, 100.0, 35.0)).v_down_ref) < 1e-9


def test_after_an_edge_escape_resume_flies_on_at_least_as_far_from_the_object():
    """Stopped (here on the time bound) before the escape's altitude was reached: RESUME
    flies on climbing to it, not level at the altitude of the stop."""
    avoider = _forward_view_avoider(max_avoid_time_s=0.5)
    t = _looking(avoider)
    while avoider.mode is not Mode.RESUME:
        out = avoider.step(_state(t), _feature(t, 85.0, 35.0))
        t += 0.04
    out = avoider.step(_state(t), None)
    assert out.mode is Mode.RESUME and out.v_down_ref == pytest.approx(-0.4)
    there = dataclasses.replace(_state(t + 0.04), position_ned=np.array([0.0, 0.0, -1.6]))
    assert abs(avoider.step(there, None).v_down_ref) < 1e-9  # at 1.0 + 0.6 m: level


def test_a_stop_just_below_the_floor_flies_on_at_the_floor_not_below_it():
    """The guard stops a descent at the floor to within centimetres; a stop there (a
    limited view: RESUME flies on at the present altitude) climbs back to the floor."""
    avoider = _forward_view_avoider(max_avoid_time_s=0.5)
    t, _ = _engage(avoider, 80.0, 20.0)
    low = np.array([0.0, 0.0, -0.27])
    while avoider.mode is not Mode.RESUME:
        avoider.step(dataclasses.replace(_state(t), position_ned=low), _feature(t, 80.0, 20.0))
        t += 0.04
    out = avoider.step(dataclasses.replace(_state(t), position_ned=low), None)
    assert out.mode is Mode.RESUME
    assert out.v_down_ref == pytest.approx(-0.03)  # 1/s × the 3 cm up to 0.3 m


def _limited_view_of(avoider: VpcAvoider) -> bool:
    return bool(avoider._coverage)  # (empty: the whole sphere is seen)


def test_a_side_escape_climbs_from_the_first_detection_and_decides_at_the_engagement():
    """The whole sphere seen, an object 60° off the nose: the climb starts with its first
    detection (v_z bound, speed held: no back-off before the window is judged), reported
    once; the engagement a window later counts the side escape and starts the back-off."""
    avoider = VpcAvoider(VpcSettings())
    t = _looking(avoider)
    first = avoider.step(_state(t), _feature(t, 85.0, 60.0))
    assert first.mode is Mode.CRUISE and "side_escape_started" in first.events
    assert first.forward_speed_ref == pytest.approx(0.2)
    assert first.v_down_ref == pytest.approx(-0.4)
    assert avoider.counters.side_escapes == 0
    outputs = [first]
    while avoider.mode is Mode.CRUISE:
        t += 0.04
        outputs.append(avoider.step(_state(t), _feature(t, 85.0, 60.0)))
    assert sum("side_escape_started" in o.events for o in outputs) == 1
    assert all(o.v_down_ref < -0.3 for o in outputs)
    assert all(o.forward_speed_ref == pytest.approx(0.2) for o in outputs[:-1])
    engaged = outputs[-1]
    assert "engaged" in engaged.events and "side_escape" in engaged.events
    assert engaged.forward_speed_ref == pytest.approx(-0.2)
    assert avoider.counters.side_escapes == 1


def test_with_a_rig_the_side_escape_climbs_from_the_engagement_only():
    """A rig that sees every azimuth but a band of σ (a fisheye pair's, 42–138°): no climb
    before the engagement (it can take an object near the band's edge out of view); the
    engagement still escapes vertically and backs off."""
    avoider = VpcAvoider(
        VpcSettings().with_overrides(avoidance={"coverage_deg": [42.0, 138.0, -180.0, 180.0]})
    )
    t, outputs = _looking(avoider), []
    while avoider.mode is Mode.CRUISE:
        outputs.append(avoider.step(_state(t), _feature(t, 85.0, 60.0)))
        t += 0.04
    assert all("side_escape_started" not in o.events for o in outputs)
    assert all(abs(o.v_down_ref) < 1e-9 for o in outputs[:-1])
    assert "side_escape" in outputs[-1].events and outputs[-1].v_down_ref == pytest.approx(-0.4)


def test_a_side_escape_climb_is_called_off_when_the_window_never_completes():
    """Seen once off the nose, then nothing: climbing until ``max_hold_s`` past that
    detection, then back to the held altitude (called off, reported once)."""
    avoider = VpcAvoider(VpcSettings())
    t = _looking(avoider)
    avoider.step(_state(t), _feature(t, 85.0, 60.0))
    hold = avoider.settings.avoidance.max_hold_s
    seen_at, outputs = t, []
    while t < seen_at + hold + 0.5:
        t += 0.04
        outputs.append(avoider.step(_state(t), None))
    during = [o for o in outputs if o.time_s < seen_at + hold - 1e-9]
    after = [o for o in outputs if o.time_s > seen_at + hold + 0.05]
    assert all(o.v_down_ref < -0.3 for o in during)
    assert all(abs(o.v_down_ref) < 1e-9 for o in after)
    assert sum("side_escape_called_off" in o.events for o in outputs) == 1
    assert avoider.mode is Mode.CRUISE and avoider.counters.engagements == 0


def test_no_side_escape_climb_near_the_nose_or_for_an_object_remembered_as_passed():
    """Near the nose (10°): no climb before the engagement. Off the nose but remembered as
    passed (after an engagement, its line of sight drifting aft): none either."""
    near = VpcAvoider(VpcSettings())
    t = _looking(near)
    out = near.step(_state(t), _feature(t, 85.0, 10.0))
    assert "side_escape_started" not in out.events and abs(out.v_down_ref) < 1e-9
    passed = VpcAvoider(VpcSettings())
    t = _looking(passed)
    passed.counters.engagements = 1  # (an engagement before)
    passed._passed_memory = True  # its window showed the object drifting aft
    out = passed.step(_state(t), _feature(t, 85.0, 120.0))
    assert "side_escape_started" not in out.events and abs(out.v_down_ref) < 1e-9


def _side_escape_run(avoider: VpcAvoider, gammas, yaw_rate: float = 0.0, until: float = 4.0):
    """Engage on an object 5° below the horizon at body bearing ``gammas(t)`` (deg), the
    aircraft yawing at ``yaw_rate``; the outputs from the engagement on."""
    t, outputs = 0.0, []
    while t < until:
        out = avoider.step(_state(t, yaw=yaw_rate * t), _feature(t, 85.0, gammas(t)))
        if out.mode is not Mode.CRUISE:
            outputs.append(out)
        t += 0.04
    return outputs


def test_a_side_escape_climbs_and_backs_off_from_an_engagement_off_the_nose():
    """The whole sphere seen, an object 60° off the nose on a constant bearing: from the
    engagement (after the 0.4 s window) the aircraft climbs at the v_z bound (object below)
    at the thrust bound and backs off at cruise speed for 2 s, then flies on while still
    climbing to the escape's altitude; counted and reported once."""
    avoider = VpcAvoider(VpcSettings())
    hi = avoider.settings.thrust_bounds_n[1]
    outputs = _side_escape_run(avoider, lambda t: 60.0)
    engaged = outputs[0]
    assert "engaged" in engaged.events and "side_escape" in engaged.events
    assert avoider.counters.side_escapes == 1 and avoider.counters.edge_escapes == 0
    assert sum("side_escape" in o.events for o in outputs) == 1
    backing = [o for o in outputs if o.time_s - engaged.time_s < 2.0 - 1e-9]
    after = [o for o in outputs if o.time_s - engaged.time_s > 2.0 + 1e-9]
    assert backing and after
    assert all(o.forward_speed_ref == pytest.approx(-0.2) for o in backing)
    assert all(o.forward_speed_ref == pytest.approx(0.2) for o in after)
    assert engaged.thrust_n == pytest.approx(hi) and engaged.v_down_ref == pytest.approx(-0.4)
    assert all(o.v_down_ref < -0.3 for o in outputs)  # (held at 1.0 m: 0.6 m to climb)


def test_a_side_escape_backs_off_only_while_the_object_is_forward_of_the_beam():
    """Its line of sight turning aft already (passing behind, 0.1 rad/s): the climb and no
    back-off; gone aft of the beam during the back-off: flying on from then."""
    passing = VpcAvoider(VpcSettings())
    # world bearing ψ + γ turning right with the object on the right: aft
    outputs = _side_escape_run(passing, lambda t: 60.0, yaw_rate=0.1, until=1.5)
    assert "side_escape" in outputs[0].events
    assert all(o.forward_speed_ref == pytest.approx(0.2) for o in outputs)
    assert all(o.v_down_ref < -0.3 for o in outputs)
    closing = VpcAvoider(VpcSettings())
    outputs = _side_escape_run(closing, lambda t: 60.0 if t < 1.0 else 100.0, until=1.8)
    assert [o.forward_speed_ref for o in outputs if o.time_s < 1.0] == pytest.approx(
        [-0.2] * sum(o.time_s < 1.0 for o in outputs)
    )
    assert all(o.forward_speed_ref == pytest.approx(0.2) for o in outputs if o.time_s > 1.1)


@pytest.mark.parametrize(
    ("avoider", "gamma_deg"),
    [
        (VpcAvoider(VpcSettings()), 10.0),  # near the nose: the paper's spiral
        (
            VpcAvoider(VpcSettings().with_overrides(avoidance={"side_escape_bearing": math.pi})),
            60.0,
        ),
        (
            VpcAvoider(
                VpcSettings().with_overrides(
                    avoidance={"reference_mode": "fixed", "gamma_ref_deg": 120.0}
                )
            ),
            60.0,
        ),  # a given s* flown as given (fig. 4)
        (_forward_view_avoider(), 30.0),  # a forward camera: the edge escape's business
    ],
    ids=["near-the-nose", "off", "fixed-references", "limited-view"],
)
def test_no_side_escape_near_the_nose_when_off_or_for_given_references(avoider, gamma_deg):
    outputs = _side_escape_run(avoider, lambda t: gamma_deg, until=1.0)
    assert outputs and avoider.counters.side_escapes == 0
    assert all(o.forward_speed_ref == pytest.approx(0.2) for o in outputs)
    assert all("side_escape" not in o.events for o in outputs)


@pytest.mark.parametrize("side_escape", [False, True])
def test_an_object_closing_from_behind_put_on_the_other_side_is_not_switched_back(side_escape):
    """First seen 150° off the nose on a constant bearing (overtaking): mirrored at the
    engagement (γ* on the other side of it, the turn through the tail); the constant-
    bearing watch, which would make that switch, must not undo it."""
    off = {} if side_escape else {"side_escape_bearing": math.pi}
    avoider = VpcAvoider(VpcSettings().with_overrides(avoidance={"engage_window_s": 0.4, **off}))
    events = _avoid_with_world_bearing(avoider, 0.0, 12.0, gamma_deg=150.0)
    assert "engaged" in [e for _, e in events]
    assert avoider.reference is not None and avoider.reference[4] < 0  # mirrored: left
    assert [e for _, e in events].count("side_switched") == 0


@pytest.mark.parametrize(
    ("overrides", "uses_estimate"),
    [
        ({}, False),  # compensation on: the Smith predictor's ω_z
        ({"yaw_rate_observer_s": 0.0}, True),
        ({"delay_compensation": False}, True),
    ],
    ids=["compensated", "observer-off", "compensation-off"],
)
def test_the_vpc_starts_from_the_compensators_yaw_rate_only_when_compensating(
    overrides, uses_estimate
):
    """While avoiding, an estimate of ω_z that jumps ±0.3 rad/s reaches the solver's x0
    as it is only with the compensation (or its yaw-rate observer) off; otherwise x0's ω_z
    is the compensator's, which keeps the jumps out (core.vpc.delay, tested there)."""
    settings = VpcSettings().with_overrides(avoidance={"engage_window_s": 0.2, **overrides})
    avoider = VpcAvoider(settings)
    started_from: list[float] = []
    solve = avoider.solver.solve

    def recording_solve(x0, *args, **kwargs):
        started_from.append(float(x0[2]))
        return solve(x0, *args, **kwargs)

    avoider.solver.solve = recording_solve  # type: ignore[method-assign]
    rng = np.random.default_rng(2)
    estimates: list[float] = []
    for k in range(60):
        t = 0.04 * k
        state = _state(t, yaw_rate=0.3 * float(rng.choice([-1.0, 1.0])))
        calls = len(started_from)
        avoider.step(state, _feature(t))
        if len(started_from) > calls:
            estimates.append(state.yaw_rate)
    assert len(started_from) >= 40 and len(started_from) == len(estimates)
    if uses_estimate:
        assert started_from == estimates
    else:
        # step to step it moves with the commands, not by the estimate's jumps (0.3 mean)
        jumps = np.abs(np.diff(started_from))
        assert float(np.mean(jumps)) < 0.05, jumps


@pytest.mark.parametrize(
    ("path_deg", "overrides", "held_altitude_m"),
    [
        ((100.0, 10.0, 116.0, 10.0), {}, 0.4),  # out over the top: it is above, descend
        ((80.0, 10.0, 64.0, 10.0), {}, 1.6),  # out under the bottom: it is below, climb
        ((80.0, 20.0, 80.0, 44.0), {}, 1.0),  # out at the side: fly on at the altitude
        ((100.0, 10.0, 116.0, 10.0), {"lost_edge_escape_altitude_m": 0.0}, 1.0),  # off
        ((80.0, 10.0, 64.0, 10.0), {"max_altitude_m": 1.3}, 1.3),  # the band's ceiling
        ((80.0, 20.0, 80.0, 44.0), {"lost_edge_speed_ratio": 1.0}, 1.0),  # at cruise speed
        ((80.0, 10.0, 64.0, 10.0), {"edge_escape_speed_ratio": 0.5}, 1.6),  # slower, on
        # under a fisheye pair's band aft of the beam: its side escape's 0.6 m climb, 0.6 more
        ((50.0, 120.0, 34.0, 120.0), {"coverage_deg": [42.0, 138.0, -180.0, 180.0]}, 2.2),
    ],
    ids=["top", "bottom", "side", "off", "ceiling", "side-cruise-speed", "ratio", "aft"],
)
def test_an_object_lost_over_the_top_or_bottom_edge_is_left_vertically(
    path_deg, overrides, held_altitude_m
):
    """Engaged inside a forward view at 1 m (or a fisheye pair's σ band), the object drifts
    out of it along ``path_deg`` (σ, γ from → to) and is lost: HOLD flies on,
    lost_edge_escape_altitude_m (0.6 m) further from it vertically when it went over the
    top or bottom edge — backing off at edge_escape_speed_ratio (−1) × cruise speed while
    forward of the beam (it may be closing on a steep line of sight), at cruise speed aft
    of it; turned away at a side edge."""
    sigma0, gamma0, sigma1, gamma1 = path_deg
    avoider = _forward_view_avoider(**overrides)
    t, _ = _engage(avoider, sigma0, gamma0)
    for sigma, gamma in zip(
        np.linspace(sigma0, sigma1, 12), np.linspace(gamma0, gamma1, 12), strict=True
    ):
        avoider.step(_state(t), _feature(t, float(sigma), float(gamma)))
        t += 0.04
    lost = [avoider.step(_state(t + 0.04 * k), None) for k in range(1, 20)]
    assert any("lost_at_view_edge" in o.events for o in lost)
    assert avoider.mode is Mode.HOLD and avoider._hold_target is not None
    assert -avoider._hold_target.down == pytest.approx(held_altitude_m)
    # over the top or bottom: on the present heading (0), backing off forward of the beam;
    # at the side: turned away, at lost_edge_speed_ratio × cruise speed
    over_an_edge = path_deg[1] == path_deg[3]
    assert (avoider._hold_target.yaw == pytest.approx(0.0)) is over_an_edge
    if not over_an_edge:
        ratio = overrides.get("lost_edge_speed_ratio", 2.0)
    elif abs(path_deg[3]) < 90.0:
        ratio = overrides.get("edge_escape_speed_ratio", -1.0)
    else:
        ratio = 1.0
    assert avoider._hold_target.forward_speed == pytest.approx(0.2 * ratio)


RIG_BAND_DEG = (42.0, 138.0, -180.0, 180.0)  # a fisheye pair's: every azimuth, a σ band


@pytest.mark.parametrize(
    ("coverage_deg", "first_deg", "last_deg", "look"),
    [
        (FORWARD_VIEW_DEG, (100.0, 10.0), (113.0, 10.0), "top"),  # over the top: back off
        (FORWARD_VIEW_DEG, (100.0, -20.0), (108.0, -20.0), "top"),  # at the top, inside
        (FORWARD_VIEW_DEG, (80.0, 10.0), (67.0, 10.0), "bottom"),  # under the bottom: speed up
        (FORWARD_VIEW_DEG, (85.0, -20.0), (71.0, -20.0), "bottom"),  # at the bottom, inside
        (FORWARD_VIEW_DEG, (95.0, 10.0), (95.0, 10.0), None),  # lost inside the view
        (RIG_BAND_DEG, (50.0, -70.0), (30.0, -70.0), "bottom"),  # under a rig's band
        (RIG_BAND_DEG, (130.0, 60.0), (150.0, 60.0), None),  # over it: nothing
        (RIG_BAND_DEG, (90.0, 120.0), (90.0, 120.0), None),  # lost inside the band
    ],
)
def test_an_object_lost_over_a_views_top_or_bottom_edge_is_looked_for_by_pitching(
    coverage_deg, first_deg, last_deg, look
):
    """A detection inside the view, one at or over its top (bottom) edge, then none: after
    lost_feature_timeout_s CRUISE backs off (edge_escape_speed_ratio × cruise speed; speeds
    up to lost_edge_speed_ratio × cruise speed) for return_look_s on its heading and
    altitude (top_edge_look; bottom_edge_look), then flies on; lost inside the view it
    flies on throughout. A rig that sees every azimuth but a σ band looks for one lost
    under the band only (a fisheye pair's climber seen at the start just above the front
    camera's bottom edge was met at 0.22 m); over it, nothing is done."""
    avoider = VpcAvoider(
        VpcSettings().with_overrides(avoidance={"coverage_deg": list(coverage_deg)})
    )
    a = avoider.settings.avoidance
    avoider.step(_state(0.0), _feature(0.0, *first_deg))
    avoider.step(_state(0.04), _feature(0.04, *last_deg))
    outs, t = [], 0.08
    while t < 0.04 + a.lost_feature_timeout_s + a.return_look_s + 0.4:
        outs.append(avoider.step(_state(t), None))
        t += 0.04
    tops = [o for o in outs if "top_edge_look" in o.events]
    bottoms = [o for o in outs if "bottom_edge_look" in o.events]
    assert len(tops) == avoider.counters.brake_looks == (1 if look == "top" else 0)
    assert len(bottoms) == avoider.counters.speed_up_looks == (1 if look == "bottom" else 0)
    assert avoider.mode is Mode.CRUISE and avoider.counters.edge_escapes == 0
    looks = tops + bottoms
    start = looks[0].time_s if looks else math.inf
    assert start > 0.04 + a.lost_feature_timeout_s
    look_speed = {"top": -1.0 * 0.2, "bottom": a.lost_edge_speed_ratio * 0.2, None: 0.2}[look]
    for out in outs:
        looking = start <= out.time_s < start + a.return_look_s
        assert out.forward_speed_ref == pytest.approx(look_speed if looking else 0.2)
        assert abs(out.yaw_rate_cmd) < 1e-9 and abs(out.v_down_ref) < 1e-9


@pytest.mark.parametrize(
    ("sigma_deg", "gamma_deg", "look_side"),
    [
        (80.0, 40.0, 1.0),  # gone past the right edge: look right
        (85.0, -38.0, -1.0),  # past the left edge: look left
        (113.0, 10.0, 0.0),  # over the top edge: a turn shows nothing more
        (90.0, 10.0, 0.0),  # lost inside the view (missed detections): no look
    ],
)
def test_an_object_lost_at_a_side_edge_before_its_window_completed_is_looked_for(
    sigma_deg, gamma_deg, look_side
):
    """Two detections at the start (no edge escape: it was there already), then none:
    lost_feature_timeout_s after the last, CRUISE turns 30° towards the side edge it was
    at, holds that 2 s and turns back (edge_look); inside the view, or over its top, no."""
    avoider = _forward_view_avoider()
    a = avoider.settings.avoidance
    for t in (0.0, 0.04):
        avoider.step(_state(t), _feature(t, sigma_deg, gamma_deg))
    outs, t = [], 0.08
    while t < 0.04 + a.lost_feature_timeout_s + 0.2:
        outs.append(avoider.step(_state(t), None))
        t += 0.04
    looked = [o for o in outs if "edge_look" in o.events]
    assert avoider.mode is Mode.CRUISE and avoider.counters.edge_escapes == 0
    assert len(looked) == (1 if look_side else 0)
    if look_side:
        assert looked[0].time_s > 0.04 + a.lost_feature_timeout_s
        b = avoider.settings.bounds  # (60° at the heading gain: at the yaw-rate bound)
        turn = a.heading_gain * look_side * a.return_look_angle
        turn = float(np.clip(turn, b.yaw_rate_cmd_min, b.yaw_rate_cmd_max))
        assert looked[0].yaw_rate_cmd == pytest.approx(turn) and abs(turn) > 0.1
        out = avoider.step(
            _state(looked[0].time_s + 0.5, yaw=look_side * a.return_look_angle), None
        )
        assert abs(out.yaw_rate_cmd) < 1e-9  # held there
    else:
        assert all(abs(o.yaw_rate_cmd) < 1e-9 for o in outs)


def _stopped_on_j_opt(avoider: VpcAvoider, down: float) -> tuple[float, list[str]]:
    """Engage (at 1.0 m), then hold the feature on s* at ``down`` with the world bearing
    turning (not a collision course) until J_OPT ≤ ε stops the engagement."""
    t, _ = _engage(avoider, 80.0, 20.0)
    assert avoider.reference is not None
    sigma_ref, gamma_ref = (float(v) for v in avoider.reference[3:5])
    events: list[str] = []
    while avoider.mode is not Mode.RESUME and t < 20.0:
        state = AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, down]), yaw=0.1 * t)
        events += avoider.step(state, FeatureMeasurement(t, sigma_ref, gamma_ref)).events
        t += 0.04
    return t, events


@pytest.mark.parametrize(
    ("limited", "delay_s", "kept_s"),
    [
        (True, 3.0, 3.0),  # a forward camera: the altitude kept 3 s after re-arming
        (True, 0.0, 0.0),  # ... or not at all
        (False, 3.0, 0.0),  # the whole sphere seen: back at once, as in the paper
    ],
)
def test_after_a_j_opt_stop_in_a_limited_view_cruise_keeps_the_altitude_a_while(
    limited, delay_s, kept_s
):
    """J_OPT ≤ ε with a forward camera can come with the object still closing (σ brought
    to σ* by its own approach): re-armed, CRUISE turns back to the old heading at once
    but returns to the old altitude (1.0 m) only altitude_return_delay_s later."""
    avoidance = {"stop_threshold": 5.0, "rearm_delay_s": 2.0, "altitude_return_delay_s": delay_s}
    if limited:
        avoider = _forward_view_avoider(**avoidance)
    else:
        avoider = VpcAvoider(VpcSettings().with_overrides(avoidance=avoidance))
    t, events = _stopped_on_j_opt(avoider, down=-1.6)
    assert "stopped" in events
    away = AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, -1.6]), yaw=0.8)
    rearmed_at = None
    for k in range(int((2.0 + delay_s + 1.0) / 0.04)):
        now = dataclasses.replace(away, time_s=t + 0.04 * k)
        out = avoider.step(now, None)
        if "rearmed" in out.events:
            rearmed_at = now.time_s
        if rearmed_at is None:
            continue
        assert out.mode is Mode.CRUISE and out.yaw_rate_cmd < -0.1  # back to yaw 0 at once
        if now.time_s < rearmed_at + kept_s - 0.04:
            assert abs(out.v_down_ref) < 1e-9, now.time_s - rearmed_at  # at 1.6 m still
        elif now.time_s > rearmed_at + kept_s + 0.04:
            assert out.v_down_ref > 0.1  # descending to 1.0 m
    assert rearmed_at is not None


@pytest.mark.parametrize(
    ("sigma_deg", "flown_down", "kept"),
    [
        (80.0, -1.6, True),  # last seen below, the return descends towards it: kept
        (100.0, -1.6, False),  # last seen above: descending leaves it, at once
        (100.0, -0.6, False),  # above, the return climbing towards it: a descender
        (80.0, -0.6, False),
    ],
)
def test_after_losing_an_object_out_of_view_the_altitude_is_kept_if_the_return_goes_its_way(
    sigma_deg, flown_down, kept
):
    """Lost at the view's edge for good (stopped_passed_out_of_view), the object is out of
    sight: CRUISE keeps the altitude flown on for altitude_return_delay_s when returning to
    the old one (1.0 m) would descend towards it, last seen below the horizon."""
    avoider = _forward_view_avoider(rearm_delay_s=2.0, altitude_return_delay_s=3.0)
    t, _ = _engage(avoider, sigma_deg, 25.0)
    for gamma in np.linspace(25.0, 44.0, 10):
        avoider.step(_state(t), _feature(t, sigma_deg, float(gamma)))
        t += 0.04
    flown = AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, flown_down]))
    events: list[str] = []
    while "rearmed" not in events:
        events += avoider.step(dataclasses.replace(flown, time_s=t), None).events
        assert t < 60.0
        t += 0.04
    assert "stopped_passed_out_of_view" in [e for _, e in avoider.counters.events]
    out = avoider.step(dataclasses.replace(flown, time_s=t + 1.0), None)
    returning = out.v_down_ref * (-1.0 - flown_down)  # > 0: moving to the old altitude
    if kept:
        assert abs(out.v_down_ref) < 1e-9
    else:
        assert returning > 0.01


def test_after_a_stop_on_the_time_bound_cruise_returns_to_the_altitude_at_once():
    """Only a J_OPT stop keeps the altitude: the time bound says nothing of the object."""
    avoider = _forward_view_avoider(max_avoid_time_s=0.5, rearm_delay_s=2.0)
    t, _ = _engage(avoider, 80.0, 20.0)
    high = AircraftState(time_s=t, position_ned=np.array([0.0, 0.0, -1.6]))
    while avoider.mode is not Mode.RESUME:
        high = dataclasses.replace(high, time_s=high.time_s + 0.04)
        avoider.step(high, _feature(high.time_s, 80.0, 20.0))
    out = avoider.step(dataclasses.replace(high, time_s=high.time_s + 2.1), None)
    assert "rearmed" in out.events and "stopped_timeout" in [e for _, e in avoider.counters.events]
    assert out.v_down_ref > 0.1
