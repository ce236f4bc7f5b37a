"""Closed loop with real camera coverage (issue: avoidance envelope, sensor coverage): a
forward camera and a fisheye rig keep the sphere, resume, and never hover on in HOLD."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml

from spherical_vpc_ros.core.coverage import limited_coverage
from spherical_vpc_ros.core.vpc.avoider import Mode, VpcAvoider
from spherical_vpc_ros.nodes.graph import config_dir
from spherical_vpc_ros.sim.closed_loop import MODE_CODES, run_scenario
from spherical_vpc_ros.sim.encounters import EncounterModel, draw_encounter, is_unavoidable
from spherical_vpc_ros.sim.montecarlo import run_detection_state
from spherical_vpc_ros.sim.scenario import scenario_from_dict
from spherical_vpc_ros.sim.sensors import avoider_settings

FIG5 = yaml.safe_load((config_dir() / "scenarios" / "fig5.yaml").read_text())
MODEL = EncounterModel.from_yaml(config_dir() / "encounters.yaml")


def _fig5_with(sensor: dict) -> dict:
    return {**FIG5, "sensor": {"rate_hz": 25.0, "delay_s": 0.04, **sensor}}


def _hold_spans(series) -> float:
    """Longest time spent in HOLD at a stretch (s)."""
    hold = series["mode"] == MODE_CODES[Mode.HOLD]
    longest = run = 0.0
    dt = float(np.median(np.diff(series["t"])))
    for flag in hold:
        run = run + dt if flag else 0.0
        longest = max(longest, run)
    return longest


def _unseen_while_avoiding(series) -> float:
    avoiding = series["mode"] == MODE_CODES[Mode.AVOID]
    return float(np.mean(np.isnan(series["sigma_meas"][avoiding])))


def test_the_default_camera_looks_ahead_and_its_coverage_bounds_the_avoider():
    scenario = scenario_from_dict(_fig5_with({"mode": "camera"}))
    assert scenario.sensor.camera.mount_azimuth == 0.0
    coverage = avoider_settings(scenario).avoidance.coverage
    assert len(coverage) == 4  # one box: the forward camera's
    assert math.degrees(coverage[3]) == pytest.approx(37.0, abs=0.5)  # 45° − 8° margin
    virtual = scenario_from_dict(FIG5)
    assert limited_coverage(avoider_settings(virtual).avoidance.coverage) == ()  # whole sphere


def test_a_forward_camera_keeps_the_object_in_view_while_avoiding_and_resumes():
    kept = run_scenario(scenario_from_dict(_fig5_with({"mode": "camera"})))
    blind = run_scenario(
        scenario_from_dict(_fig5_with({"mode": "camera", "coverage_from_rig": False}))
    )
    assert not kept.metrics["violated_safety"]
    assert kept.metrics["stop_reason"] == "stopped"  # J_OPT ≤ ε, not a loss or timeout
    assert _hold_spans(kept.series) == 0.0
    # Without the coverage constraint the paper's γ* = 110° turns the object out of view.
    assert _unseen_while_avoiding(kept.series) < 0.1
    assert _unseen_while_avoiding(blind.series) > 0.3 or blind.metrics["stop_reason"] != "stopped"


@pytest.mark.parametrize(
    ("rig", "class_name", "seed"),
    [
        ("forward_camera", "head_on", 20),  # 2.5× the aircraft's speed, was 0.40 m
        ("forward_camera", "head_on", 68),  # 2.5×, was 0.19 m
        ("forward_camera", "oblique", 117),
        ("forward_camera", "crossing_left", 241),  # in view 1.7 s before the sphere, 0.48 m
        ("forward_camera", "climbing", 336),  # in view 1.7 s before the sphere, 0.47 m
        # Come in at the view's edge 0.8–1.9 s before the closest approach, escaped by
        # backing off and climbing or descending from the first detection:
        ("forward_camera", "crossing_left", 129),  # 2.8×, was 0.38 m
        ("forward_camera", "crossing_right", 442),  # 2.0×, was 0.29 m
        ("forward_camera", "descending", 1563),  # 1.5×, came in above: was 0.34 m
        ("forward_camera", "climbing", 1816),  # was 0.31 m
        # In the image's top corner from the first frames, then just above it: the
        # top-edge look's back-off tilts the view up onto it:
        ("forward_camera", "descending", 7611),  # 0.7×, was 0.32 m
        # Near a side edge from the first frames, far: the view given up, lost at its edge
        # within a second and never seen again, still closing out of view when the course
        # was resumed; the return look at 60° (not 30°) finds it again:
        ("forward_camera", "oblique", 1003088),  # 1.5×, was 0.46 m
        ("forward_camera", "climbing", 1002699),  # 2.6×, was 0.49 m
        # Climbing faster than the aircraft, first seen in a side corner 1.4 and 0.7 s
        # before the sphere, lost at the side edge a second later and still closing: HOLD
        # flies on past it at twice the cruise speed (lost_edge_speed_ratio):
        ("forward_camera", "climbing", 2003262),  # 2.3×, was 0.21 m
        ("forward_camera", "climbing", 2003310),  # 1.3×, was 0.34 m
        # Fast obliques on a constant bearing in the view until their own approach brought σ
        # to σ* (J_OPT ≤ ε while closing), turned away from, then met out of view as the
        # aircraft went back to its old altitude: the altitude kept altitude_return_delay_s
        # longer after re-arming:
        ("forward_camera", "oblique", 2001995),  # 2.5×, was 0.37 m
        ("forward_camera", "oblique", 3003766),  # 2.8×, was 0.41 m
        # Lost at a side edge twice, beside the aircraft out of view: the return look turns
        # to the side of the old course the object was last on (its γ alone said the other):
        ("forward_camera", "oblique", 5949),  # 1.4×, was 0.44 m
        # Lost at a side edge, dead astern and closing at the re-arm: the return look at
        # cruise speed keeps it (turning on the spot, return_look_speed_ratio 0: 0.26 m):
        ("forward_camera", "crossing_left", 1001140),  # 1.25×
        # A descender from above lost at the view's edge: kept by returning to the old
        # altitude after the loss (keeping the escape altitude through the look met it):
        ("forward_camera", "descending", 507),  # 2.2×, 0.40 m with the altitude kept
        ("fisheye_rig", "crossing_left", 3),
        ("fisheye_rig", "overtaking", 5),
        ("fisheye_rig", "overtaking", 136),  # 1.3×, J_OPT ≤ ε stop while closing: 0.47 m
        ("fisheye_rig", "overtaking", 180),  # 1.5×, the same: 0.20 m
        ("fisheye_rig", "descending", 7),
    ],
)
def test_camera_rigs_keep_the_sphere_on_fast_encounters(rig, class_name, seed):
    model = dataclasses.replace(MODEL, sensor_modes=(rig,))
    scenario, params = draw_encounter(model, class_name, seed)
    assert params["cpa_no_avoid_m"] < 0.5 and not params["unavoidable"]
    result = run_scenario(scenario)
    m = result.metrics
    assert not m["violated_safety"], (rig, class_name, seed, m["min_range_m"])
    assert m["stop_reason"] is not None  # it resumed
    assert _hold_spans(result.series) <= scenario.vpc.avoidance.max_hold_s + 0.1


def test_a_return_look_on_the_spot_keeps_a_crosser_that_closed_from_beside_and_behind():
    """Kept high after a J_OPT stop, engaged again and lost at a side edge while it closed
    slowly from behind, 120° off the nose: the return look flown at cruise speed flew into
    it (0.40 m, the object below the view); turning on the spot keeps it — the trade the
    default (1) makes the other way (crosser 1001140 of the list above, dead astern)."""
    model = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))
    scenario, params = draw_encounter(model, "crossing_left", 5009)
    assert params["cpa_no_avoid_m"] < 0.5 and not params["unavoidable"]
    on_the_spot = scenario.vpc.with_overrides(avoidance={"return_look_speed_ratio": 0.0})
    m = run_scenario(dataclasses.replace(scenario, vpc=on_the_spot)).metrics
    assert not m["violated_safety"], m["min_range_m"]
    assert m["stop_reason"] is not None


def test_lost_below_a_forward_view_the_altitude_is_kept_before_descending_back(monkeypatch):
    """The same crosser with the default return look: lost at the view's side edge 1.1 m
    below for good (stopped_passed_out_of_view), it was under the aircraft when CRUISE
    descended back to the old altitude (0.40 m). CRUISE keeps the altitude flown on at
    altitude_return_delay_s longer, as after a J_OPT stop; without that rule it is met again."""
    model = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))
    scenario, _ = draw_encounter(model, "crossing_left", 5009)
    result = run_scenario(scenario)
    events = [event for _, event in result.events]
    assert "stopped_passed_out_of_view" in events
    assert not result.metrics["violated_safety"], result.metrics["min_range_m"]
    rearmed = max(t for t, event in result.events if event == "rearmed")
    series = result.series
    after = (series["t"] >= rearmed) & (series["t"] < rearmed + 4.0)
    at_rearm = float(series["down"][np.searchsorted(series["t"], rearmed)])
    assert float(np.max(series["down"][after])) < at_rearm + 0.1  # no descent yet

    def never(self, state):
        return False

    monkeypatch.setattr(VpcAvoider, "_return_descends_towards_last_seen", never)
    again = run_scenario(scenario).metrics
    assert again["violated_safety"], again["min_range_m"]


@pytest.mark.parametrize(
    ("rig", "seed"),
    [
        ("forward_camera", 4003252),  # 0.66×, in the image's bottom corner: 0.14 → 1.46 m
        ("fisheye_rig", 2000638),  # 1.05×, 18° off the nadir, front camera: 0.22 → 1.31 m
    ],
)
def test_an_object_seen_at_a_views_bottom_edge_is_looked_for_by_speeding_up(
    monkeypatch, rig, seed
):
    """A climber seen in the first frames just inside the image's bottom edge (no edge
    escape: it was there from the start) and then only just under it all the way in:
    speeding up pitches the view down to it (bottom_edge_look), it is seen again and
    engaged; without the look CRUISE flies on into it, seen again (if at all) only near
    the sphere. (The draw's own verdict calls the
    forward camera's unavoidable — its straight path never enters the view's box; from the
    run's first detection both are avoidable.)"""
    model = dataclasses.replace(MODEL, sensor_modes=(rig,))
    scenario, params = draw_encounter(model, "climbing", seed)
    assert params["cpa_no_avoid_m"] < 0.5
    result = run_scenario(scenario)
    assert not is_unavoidable(scenario, run_detection_state(result))
    events = [event for _, event in result.events]
    assert events.index("bottom_edge_look") < events.index("engaged")
    assert not result.metrics["violated_safety"], result.metrics["min_range_m"]

    def pass_by(self, state, speed):
        if speed > 0:  # only the bottom-edge look: the top-edge look backs off
            return
        self._pitch_look_until = state.time_s + self.settings.avoidance.return_look_s
        self._pitch_look_speed = speed

    monkeypatch.setattr(VpcAvoider, "_start_pitch_look", pass_by)
    without = run_scenario(scenario)
    engaged_at = min(t for t, event in result.events if event == "engaged")
    later = [t for t, event in without.events if event == "engaged"]
    assert not later or min(later) > engaged_at + 5.0  # (seen again only at the sphere)
    assert without.metrics["violated_safety"], without.metrics["min_range_m"]


def _hold_flies_on_at_cruise_speed(monkeypatch) -> None:
    """HOLD as before stop 39: flying on at cruise speed past a loss over a limited view's
    top or bottom edge rather than backing off (side-edge losses as they are)."""
    lost_target = VpcAvoider._lost_target

    def flying_on(self, state, events):
        condition = lost_target(self, state, events)
        return dataclasses.replace(condition, forward_speed=abs(condition.forward_speed))

    monkeypatch.setattr(VpcAvoider, "_lost_target", flying_on)


def test_a_descender_lost_over_the_top_edge_ahead_is_seen_again_while_hold_backs_off(
    monkeypatch,
):
    """A descender at 0.8× that enters the view 0.8 s before the sphere on its drawn path
    (so the draw calls it unavoidable), seen a little earlier in the run (the run's own
    verdict: avoidable): escaped, then lost over the view's top edge ahead. HOLD backs off
    (edge_escape_speed_ratio), which turns its line of sight back into the view: it is
    seen again in the same engagement, before any stop, and the sphere is kept. Flying on
    at cruise speed instead (stop 38's HOLD) it is not seen again before the loss
    becomes a stop (stopped_passed_out_of_view; RESUME's engaging at once then kept it,
    a rule tested on its own in test_avoider)."""
    model = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))
    scenario, params = draw_encounter(model, "descending", 1001060)
    assert params["cpa_no_avoid_m"] < 0.5
    result = run_scenario(scenario)
    assert not is_unavoidable(scenario, run_detection_state(result))
    events = [event for _, event in result.events]
    first_stop = min(i for i, e in enumerate(events) if e.startswith("stopped"))
    assert events.index("lost_at_view_edge") < events.index("reacquired") < first_stop
    assert not result.metrics["violated_safety"], result.metrics["min_range_m"]

    _hold_flies_on_at_cruise_speed(monkeypatch)
    without = [event for _, event in run_scenario(scenario).events]
    first_stop = min(i for i, e in enumerate(without) if e.startswith("stopped"))
    assert "reacquired" not in without[:first_stop]


def _steep_model() -> EncounterModel:
    """The campaign model with a forward camera and two classes of steep vertical movers
    (climbing or descending 45–75° from any bearing), as in stop 39's probes."""
    data = yaml.safe_load((config_dir() / "encounters.yaml").read_text(encoding="utf-8"))
    data["sensor"]["mode"] = ["forward_camera"]
    steep = {"speed_ratio": [0.2, 3.0], "bearing_deg": [-180.0, 180.0]}
    data["classes"] = {
        "steep_climb": {**steep, "climb_deg": [45.0, 75.0]},
        "steep_descend": {**steep, "climb_deg": [-75.0, -45.0]},
    }
    return EncounterModel.from_dict(data)


@pytest.mark.parametrize(
    ("class_name", "seed", "climb_deg"),
    [("steep_climb", 11000497, 49.0), ("steep_descend", 11000316, -65.0)],
)
def test_a_steep_mover_lost_over_the_view_edge_ahead_is_backed_off_from(
    monkeypatch, class_name, seed, climb_deg
):
    """A climber at 49° (2.1×) seen from the start 36° below, 9 m out, and a descender at
    65° (1.7×) seen at the top edge 1.45 m out, each lost over the view's bottom or top
    edge ahead while faster vertically than the aircraft can climb or descend: HOLD backs
    off and the sphere is kept (3.4 and 1.3 m). Flying on at cruise speed past the loss,
    as before stop 39, both are met (0.16 and 0.47 m)."""
    scenario, params = draw_encounter(_steep_model(), class_name, seed)
    assert params["climb_deg"] == pytest.approx(climb_deg, abs=0.5)
    assert params["cpa_no_avoid_m"] < 0.5
    result = run_scenario(scenario)
    assert not is_unavoidable(scenario, run_detection_state(result))
    assert "lost_at_view_edge" in [event for _, event in result.events]
    assert not result.metrics["violated_safety"], result.metrics["min_range_m"]

    _hold_flies_on_at_cruise_speed(monkeypatch)
    without = run_scenario(scenario)
    assert without.metrics["violated_safety"], without.metrics["min_range_m"]


def test_an_object_a_forward_camera_never_sees_is_flagged_not_counted():
    model = dataclasses.replace(MODEL, sensor_modes=("forward_camera",))
    _, params = draw_encounter(model, "overtaking", 1)
    assert params["outside_coverage"] and params["unavoidable"]
    assert math.isinf(params["first_in_view_s"])
    virtual = dataclasses.replace(MODEL, sensor_modes=("virtual",))
    _, params = draw_encounter(virtual, "overtaking", 1)
    assert params["first_in_view_s"] == 0.0 and not params["outside_coverage"]
