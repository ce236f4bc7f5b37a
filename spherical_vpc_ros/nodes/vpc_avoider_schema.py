"""Parameter schema of the ``vpc_avoider`` node: every field of :class:`VpcSettings`.

Names are ``<section>.<field>``, values SI and radians (REP-103). Horizon, sample time and
integrator substeps fix the compiled solver's structure: they are read-only at run time.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.nodes.params import ParamSpec, dataclass_specs, nested

PI = math.pi
#: name → (unit, description, minimum, maximum)
DOCS: dict[str, tuple[str, str, float | None, float | None]] = {
    "model.mass_kg": ("kg", "aircraft mass m, eq. (9)", 0.01, 100.0),
    "model.gravity_mps2": ("m/s^2", "gravitational acceleration g", 1.0, 20.0),
    "model.yaw_damping": ("1/s", "yaw damping λ of eq. (10)", 0.1, 50.0),
    "model.reference_range_m": ("m", "r*, fixed range used by the Jacobian (16)-(17)", 0.1, 1e3),
    "model.forward_speed_mps": (
        "m/s",
        "v_x during avoidance; the lateral LQRI's reference",
        0.0,
        20.0,
    ),
    "cost.q_diag": ("", "diag Q over [ψ, v_z, ω_z, σ, γ] (stage cost (22)), all > 0", None, None),
    "cost.r_diag": ("", "diag R over [u_T − m g, u_ω] (stage cost (22)), all ≥ 0", None, None),
    "cost.p_diag": ("", "diag P over [ψ, v_z, ω_z, σ, γ] (terminal cost (23))", None, None),
    "bounds.sigma_min": ("rad", "lower colatitude bound, eq. (24a)", 1e-3, PI),
    "bounds.sigma_max": ("rad", "upper colatitude bound, eq. (24a)", 1e-3, PI),
    "bounds.gamma_min": ("rad", "lower azimuth bound over the horizon (−inf: none)", None, None),
    "bounds.gamma_max": ("rad", "upper azimuth bound over the horizon (inf: none)", None, None),
    "bounds.thrust_min_ratio": ("", "lower thrust bound / hover thrust m g, eq. (24b)", 0.0, 5.0),
    "bounds.thrust_max_ratio": ("", "upper thrust bound / hover thrust m g, eq. (24b)", 0.0, 5.0),
    "bounds.yaw_rate_cmd_min": (
        "rad/s",
        "lower yaw-rate command bound (FRD), eq. (24b)",
        -10.0,
        10.0,
    ),
    "bounds.yaw_rate_cmd_max": (
        "rad/s",
        "upper yaw-rate command bound (FRD), eq. (24b)",
        -10.0,
        10.0,
    ),
    "bounds.v_z_min": (
        "m/s",
        "lower vertical-velocity bound (positive down), eq. (24c)",
        -20.0,
        20.0,
    ),
    "bounds.v_z_max": (
        "m/s",
        "upper vertical-velocity bound (positive down), eq. (24c)",
        -20.0,
        20.0,
    ),
    "bounds.omega_z_min": ("rad/s", "lower yaw-rate state bound, eq. (24c)", -10.0, 10.0),
    "bounds.omega_z_max": ("rad/s", "upper yaw-rate state bound, eq. (24c)", -10.0, 10.0),
    "solver.horizon": ("steps", "prediction = control horizon N (read-only)", 1, 200),
    "solver.sample_time_s": ("s", "sample time Ts (read-only)", 1e-3, 1.0),
    "solver.rk4_substeps": ("", "RK4 steps per sample (read-only)", 1, 20),
    "solver.mode": ("", "'converged' (KKT ≤ tolerance) or 'rti' (one iteration)", None, None),
    "solver.kkt_tolerance": ("", "KKT tolerance of the converged mode", 1e-12, 1.0),
    "solver.max_iterations": ("", "SQP iteration limit of the converged mode", 1, 100),
    "solver.globalization": (
        "",
        "'line_search' (backtracking on J + μ·violation) or 'none' (full Gauss–Newton steps)",
        None,
        None,
    ),
    "avoidance.reference_mode": (
        "",
        "'first_detection' (mirror s* to the object's side) or 'fixed'",
        None,
        None,
    ),
    "avoidance.side_selection": (
        "",
        "'los_rate' (rule of the road) or 'position' (paper)",
        None,
        None,
    ),
    "avoidance.engage_window_s": ("s", "detections collected before engaging", 0.0, 10.0),
    "avoidance.los_rate_threshold": (
        "rad/s",
        "slower LOS rotation uses the position rule",
        0.0,
        10.0,
    ),
    "avoidance.pass_behind_bearing": (
        "rad",
        "on a collision course, an object ahead beyond this bearing is passed behind",
        0.0,
        PI / 2,
    ),
    "avoidance.mirror_aft_bearing": (
        "rad",
        "on a collision course, an object aft of this bearing is put on the other side",
        PI / 2,
        PI,
    ),
    "avoidance.max_altitude_excursion_m": (
        "m",
        "while avoiding, the altitude stays this close to the one held before",
        1e-3,
        1e4,
    ),
    "avoidance.ignore_passed_objects": (
        "",
        "after an engagement, an object aft and drifting aft does not engage again",
        None,
        None,
    ),
    "avoidance.altitude_guard_lead_s": (
        "s",
        "the altitude guard also acts on the altitude predicted this far ahead",
        0.0,
        60.0,
    ),
    "avoidance.side_deadband": (
        "rad",
        "within this of the nose / horizon the side is the preference (turn right, pass above)",
        0.0,
        PI / 4,
    ),
    "avoidance.max_hold_s": ("s", "HOLD ends (stop, resume) after this", 0.0, 1e4),
    "avoidance.max_feature_losses": (
        "",
        "feature losses allowed in one engagement; the next one resumes",
        0,
        1000,
    ),
    "avoidance.turn_away_margin": (
        "rad",
        "γ* is at least this further aft than the object's first γ (never turn towards it)",
        0.0,
        PI,
    ),
    "avoidance.max_gamma_ref": ("rad", "largest magnitude of γ* chosen that way", 0.0, PI),
    "avoidance.sigma_toward_allowance": (
        "rad",
        "σ* brings the object at most this far towards the horizon from its first σ",
        0.0,
        PI / 2,
    ),
    "avoidance.limited_view_sigma_margin": (
        "rad",
        "an object first seen at the edge of a view limited in azimuth: σ* takes it at least "
        "this much further from the horizon than its first σ (a vertical escape)",
        0.0,
        PI / 2,
    ),
    "avoidance.limited_view_switch_bearing": (
        "rad",
        "a view limited in azimuth switches sides on a constant bearing (across the nose) "
        "only for an object first seen at least this far off the nose; nearer, it gives "
        "the view up",
        0.0,
        PI / 2,
    ),
    "avoidance.edge_entry_depth": (
        "rad",
        "first seen less than this inside a limited view's edge (or beyond it): just come in "
        "from the side (limited_view_sigma_margin and the edge escape apply)",
        0.0,
        PI / 2,
    ),
    "avoidance.edge_escape_altitude_m": (
        "m",
        "edge escape: from such an object's first detection, climb (object at or below the "
        "horizon) or descend this far from the held altitude at full rate, and stay at "
        "least that far while avoiding and flying on past it; range is unknown, so this is "
        "the separation wanted (≥ the safety radius); 0 = off",
        0.0,
        50.0,
    ),
    "avoidance.edge_escape_speed_ratio": (
        "",
        "forward speed during the edge escape (until the object is lost at the view's edge "
        "or the stop), the top-edge look and HOLD after a loss over the view's top or bottom "
        "edge forward of the beam, as a multiple of model.forward_speed_mps: −1 backs off at "
        "cruise speed, 0 stops, 1 flies on",
        -1.0,
        1.0,
    ),
    "avoidance.return_look_angle": (
        "rad",
        "return look: after an object lost at the edge of a view limited in azimuth and not "
        "seen again, CRUISE first turns to the old heading plus this towards the side of "
        "the old course the object was last on and holds it return_look_s, then flies the "
        "old heading; 0 = off",
        0.0,
        PI,
    ),
    "avoidance.return_look_s": (
        "s",
        "how long the return look holds its heading once there, and how long the top-edge "
        "look (detections stopped at a limited view's top edge before the engagement "
        "window completed) backs off at edge_escape_speed_ratio, or the bottom-edge look "
        "speeds up to lost_edge_speed_ratio; 0 = off",
        0.0,
        60.0,
    ),
    "avoidance.return_look_speed_ratio": (
        "",
        "forward speed while a look turns and holds its heading (the return look, and the "
        "look when detections stop at a side edge before the engagement window completes), × "
        "the held forward speed; 0 = turns on the spot, 1 = at cruise speed",
        0.0,
        1.0,
    ),
    "avoidance.altitude_return_delay_s": (
        "s",
        "after a J_OPT ≤ ε stop in a view limited in azimuth, or a loss at its edge for good "
        "when the object was last seen below the horizon and the return would descend, "
        "CRUISE keeps the altitude RESUME flew on at this long after re-arming before "
        "returning to the old one; 0 = at once",
        0.0,
        120.0,
    ),
    "avoidance.edge_sidestep_speed_ratio": (
        "",
        "side-step of an edge entry at a side (azimuth) edge: lateral speed away from the "
        "object, this × model.forward_speed_mps × |sin γ₀|, for edge_sidestep_s from its "
        "first detection; 0 = off",
        0.0,
        2.0,
    ),
    "avoidance.edge_sidestep_s": (
        "s",
        "how long an edge entry's side-step lasts from its first detection; 0 = off",
        0.0,
        60.0,
    ),
    "avoidance.lost_edge_escape_altitude_m": (
        "m",
        "an object lost over the top or bottom edge of a limited view: HOLD flies this much "
        "further from it vertically than the altitude it would fly on at; 0 = off",
        0.0,
        10.0,
    ),
    "avoidance.lost_edge_speed_ratio": (
        "",
        "an object lost at a side (azimuth) edge of a limited view: HOLD flies on past it at "
        "this × model.forward_speed_mps (and the bottom-edge look speeds up to it)",
        1.0,
        3.0,
    ),
    "avoidance.side_escape_bearing": (
        "rad",
        "side escape: an object first seen at least this far off the nose where the view "
        "sees every azimuth is escaped vertically from its engagement on (as the edge "
        "escape) and, unless its line of sight already turns aft, backed off from while "
        "forward of the beam; π = off",
        0.0,
        PI,
    ),
    "avoidance.side_escape_backoff_s": (
        "s",
        "longest back-off of a side escape (the constant-bearing watch starts again then)",
        0.0,
        60.0,
    ),
    "avoidance.escape_vertical_speed_gain": (
        "1/s",
        "the vertical-speed loop of the edge escape and of the altitude guard: stiff, so that "
        "the thrust bound sets how fast it reaches the v_z bound or brakes a descent",
        0.1,
        100.0,
    ),
    "avoidance.max_sigma_ref_offset": (
        "rad",
        "largest offset of σ* from the horizon (π/2) chosen that way",
        0.0,
        PI / 2,
    ),
    "avoidance.aft_sigma_ref_offset": (
        "rad",
        "smallest offset of σ* from the horizon for an object first seen aft of the beam",
        0.0,
        PI / 2,
    ),
    "avoidance.constant_bearing_rate": (
        "rad/s",
        "while avoiding, a line of sight turning slower is a collision course",
        0.0,
        10.0,
    ),
    "avoidance.constant_bearing_window_s": (
        "s",
        "window over which the line-of-sight rate is measured",
        1e-3,
        60.0,
    ),
    "avoidance.constant_bearing_settle_s": (
        "s",
        "the window starts this long after engaging",
        0.0,
        60.0,
    ),
    "avoidance.switch_side_on_constant_bearing": (
        "",
        "move γ* to the other side once on a constant bearing",
        None,
        None,
    ),
    "avoidance.max_avoid_time_s": ("s", "AVOID/HOLD ends (stop, resume) after this", 1e-3, 1e4),
    "avoidance.min_altitude_m": (
        "m",
        "altitude floor (−z) the avoider never goes below",
        -1e4,
        1e4,
    ),
    "avoidance.max_altitude_m": (
        "m",
        "altitude ceiling (−z) the avoider never exceeds",
        -1e4,
        1e4,
    ),
    "avoidance.sigma_ref": ("rad", "σ* (≠ π/2)", 1e-3, PI),
    "avoidance.gamma_ref": ("rad", "γ* (|γ*| ≥ π/2 for a divergent spiral)", -PI, PI),
    "avoidance.stop_threshold": ("", "ε: stop when J_OPT ≤ ε after engaging", 1e-9, 1e6),
    "avoidance.min_avoid_time_s": ("s", "no stop before this long in AVOID", 0.0, 1e4),
    "avoidance.lost_feature_timeout_s": ("s", "predict a lost feature this long", 0.0, 60.0),
    "avoidance.on_feature_lost": ("", "'hold' (stop and wait) or 'resume'", None, None),
    "avoidance.rearm_delay_s": (
        "s",
        "detections ignored this long after a stop (RESUME); not after "
        "stopped_passed_out_of_view, whose object seen again engages at once",
        0.0,
        1e4,
    ),
    "avoidance.max_feature_lead_s": (
        "s",
        "features stamped further ahead of the state are rejected",
        0.0,
        60.0,
    ),
    "avoidance.delay_compensation": (
        "",
        "predict each feature from its image stamp to the control time (model + commands)",
        None,
        None,
    ),
    "avoidance.max_compensated_delay_s": (
        "s",
        "command history kept for the prediction; older features are used as they are",
        0.0,
        10.0,
    ),
    "avoidance.yaw_rate_observer_s": (
        "s",
        "with delay_compensation: the VPC's initial ω_z is eq. (10) on the commands issued "
        "plus the estimate's offset from it low-passed with this time constant (the estimate's "
        "noise kept out of every solve); 0: the estimate as it is",
        0.0,
        60.0,
    ),
    "avoidance.evasion": (
        "",
        "while engaged or resuming, estimate the object's motion from bearings and the "
        "aircraft's own motion and evade a predicted pass inside evasion_guard_radius_m",
        None,
        None,
    ),
    "avoidance.evasion_guard_radius_m": (
        "m",
        "a predicted pass (flying on as now) nearer than this starts an evasion",
        1e-3,
        100.0,
    ),
    "avoidance.evasion_horizon_s": (
        "s",
        "how far ahead the evasion's passes are predicted",
        1e-3,
        60.0,
    ),
    "avoidance.evasion_window_s": (
        "s",
        "lines of sight of the last this long make the object-motion fit",
        0.1,
        60.0,
    ),
    "avoidance.evasion_max_range_error_ratio": (
        "",
        "an object-motion fit is used only with its range's relative standard error below this",
        1e-3,
        10.0,
    ),
    "avoidance.evasion_max_velocity_error_mps": (
        "m/s",
        "... and its velocity's standard error below this",
        1e-3,
        10.0,
    ),
    "avoidance.evasion_speed_ratio": (
        "",
        "horizontal speed of an evasion × the model's forward speed (0: it hovers or only "
        "climbs or descends)",
        0.0,
        3.0,
    ),
    "avoidance.evasion_response_s": (
        "s",
        "the time constant of the aircraft's velocity response the evasion planner assumes",
        0.0,
        10.0,
    ),
    "avoidance.evasion_bearing_noise": (
        "rad",
        "1σ bearing error: the least error an object-motion fit is given",
        0.0,
        0.5,
    ),
    "avoidance.coverage": (
        "rad",
        "camera rig coverage (24a): boxes [σ_min, σ_max, γ_min, γ_max, …] in the level frame, "
        "4 numbers a box; [0, π, −π, π] = the whole sphere (no view constraint)",
        None,
        None,
    ),
    "avoidance.heading_gain": ("1/s", "cruise/resume heading loop gain", 1e-3, 100.0),
    "avoidance.altitude_gain": ("1/s", "cruise/resume altitude loop gain", 1e-3, 100.0),
    "avoidance.vertical_speed_gain": (
        "1/s",
        "cruise/resume vertical-speed loop gain",
        1e-3,
        100.0,
    ),
}
READ_ONLY = {"solver.horizon", "solver.sample_time_s", "solver.rk4_substeps"}


def vpc_parameter_specs(defaults: VpcSettings | None = None) -> list[ParamSpec]:
    """One :class:`ParamSpec` per settings field (``<section>.<field>``), from ``defaults``."""
    defaults = defaults or VpcSettings()
    specs: list[ParamSpec] = []
    for section in fields(defaults):
        prefix = f"{section.name}."
        docs = {name[len(prefix) :]: doc for name, doc in DOCS.items() if name.startswith(prefix)}
        specs += dataclass_specs(
            getattr(defaults, section.name), docs, prefix=prefix, read_only=READ_ONLY
        )
    return specs


def settings_from_parameters(values: dict[str, Any]) -> VpcSettings:
    """Build (and validate) settings from dotted parameter values; raises ConfigError."""
    return VpcSettings.from_dict(nested(values))


def validation_error(values: dict[str, Any]) -> str | None:
    """None if ``values`` make valid settings, else the reason."""
    try:
        settings_from_parameters(values)
    except ConfigError as error:
        return str(error)
    return None
