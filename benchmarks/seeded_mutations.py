"""Seed the errors the tests are meant to catch, one at a time, and check each is killed.

Each mutation edits one line of the package (sign flips in eqs. 9–11 and 16–17, a removed
wrap, anti-windup off, a bound dropped, the review's robustness fixes undone), runs the
tests that guard it, and restores the file. A mutation *survives* when those tests still
pass: the suite cannot see that error. Run from the repository root after ``make test``:

    .venv/bin/python benchmarks/seeded_mutations.py [--only NAME[,NAME…]]

Last line: ``killed=<k> survived=<s> total=<n>``. Takes a few minutes (the compiled VPC is
rebuilt for every mutation of the OCP, ≈ 4 s each).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PKG = "spherical_vpc_ros"
VPC_TESTS = ["test/test_vpc.py", "test/test_vpc_oracles.py", "test/test_robustness_core.py"]


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


COVERAGE_TESTS = ("test/test_avoider.py", "test/test_camera_rigs_closed_loop.py")
MANAGED_TESTS = ("test/test_managed_nodes.py",)
AUTOPILOT_TESTS = ("test/test_autopilot_outputs.py", "test/test_managed_nodes.py")
DETECTION_TESTS = ("test/test_detection_compiled.py", "test/test_detection.py")
MUTATIONS = [
    # Envelope: the altitude kept after a J_OPT stop in a limited view
    Mutation(
        "altitude_returned_at_once_after_a_j_opt_stop",
        f"{PKG}/core/vpc/avoider.py",
        '            event == "stopped"  # (J_OPT ≤ ε)\n',
        "            False  # (J_OPT ≤ ε)\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "altitude_kept_after_every_limited_view_stop",
        f"{PKG}/core/vpc/avoider.py",
        "        kept = limited and (\n",
        "        kept = limited or (\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "altitude_kept_for_good",
        f"{PKG}/core/vpc/avoider.py",
        "        if self._kept_down is not None and state.time_s < self._kept_down_until:",
        "        if self._kept_down is not None:",
        ("test/test_avoider.py",),
    ),
    # Latency: the projector builds a camera model only for a new calibration
    Mutation(
        "projector_calibration_key_ignores_the_distortion",
        f"{PKG}/nodes/sphere_projector.py",
        "distortion_model, tuple(msg.k), tuple(msg.d))",
        "distortion_model, tuple(msg.k))",
        ("test/test_nodes_fuzz.py",),
    ),
    Mutation(
        "projector_keeps_the_first_calibration",
        f"{PKG}/nodes/sphere_projector.py",
        "        if key == source.info_key:",
        "        if source.info_key is not None:",
        ("test/test_nodes_fuzz.py",),
    ),
    Mutation(
        "publishers_keep_their_event_handlers",
        f"{PKG}/nodes/common.py",
        '        kwargs.setdefault("event_callbacks", _NO_PUBLISHER_EVENTS)',
        "        pass",
        ("test/test_nodes_fuzz.py",),
    ),
    # Envelope: objects closing from behind, objects near a pole of the sphere
    Mutation(
        "aft_object_kept_on_its_side",
        f"{PKG}/core/vpc/reference_choice.py",
        "    if bearing > settings.mirror_aft_bearing:",
        "    if False:",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "edge_entry_sigma_margin_towards_the_object",
        f"{PKG}/core/vpc/reference_choice.py",
        "        wanted = own + settings.limited_view_sigma_margin",
        "        wanted = own - settings.sigma_toward_allowance",
        COVERAGE_TESTS,
    ),
    Mutation(
        "resume_after_a_view_given_up_turns_straight_back",
        f"{PKG}/core/vpc/avoider.py",
        "        limited = _limited(self._view) or _limited(self._abandoned_view)\n",
        "        limited = _limited(self._view)\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "overtaking_object_let_go_on_j_opt",
        f"{PKG}/core/vpc/avoider.py",
        "            and not self._first_seen_aft  # nor held at s* by an object overtaking",
        "            and True",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "resume_after_an_overtaking_object_turns_straight_back",
        f"{PKG}/core/vpc/avoider.py",
        "        still_closing = limited or self._first_seen_aft\n",
        "        still_closing = limited\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "resume_flies_on_towards_the_object",
        f"{PKG}/core/vpc/avoider.py",
        "                self._away_heading(state), self._flown_on_down(state), "
        "self.hold.forward_speed",
        "                state.yaw, self._flown_on_down(state), self.hold.forward_speed",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "limited_view_never_passes_a_crosser_behind",
        f"{PKG}/core/vpc/avoider.py",
        "            and self._first_bearing >= a.limited_view_switch_bearing",
        "            and False",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "campaign_runs_end_4_s_after_resume",
        f"{PKG}/sim/encounters.py",
        "        stop_after_resume_s=None,",
        "        stop_after_resume_s=4.0,",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "pole_bounds_not_widened",
        f"{PKG}/core/vpc/avoider.py",
        "        sigma_bounds = (min(low, sigma - slack), max(high, sigma + slack))",
        "        sigma_bounds = (low, high)",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "limited_view_resume_turns_straight_back",
        f"{PKG}/core/vpc/avoider.py",
        "            if still_closing and self.hold is not None",
        "            if False and self.hold is not None",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "mirrored_side_switched_back",
        f"{PKG}/core/vpc/avoider.py",
        "        switch = a.switch_side_on_constant_bearing and not self._mirrored",
        "        switch = a.switch_side_on_constant_bearing",
        ("test/test_avoider.py", "test/test_encounter_classes.py"),
    ),
    Mutation(
        "constant_bearing_keeps_the_view",
        f"{PKG}/core/vpc/avoider.py",
        "        if verdict and self._limited_view() and not crosser:",
        "        if False:",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "abandoned_view_loss_hovers",
        f"{PKG}/core/vpc/avoider.py",
        "        view, last = self._view or self._abandoned_view, self._predicted",
        "        view, last = self._view, self._predicted",
        ("test/test_avoider.py",),
    ),
    # Detector: compiled kernel and tracking window
    Mutation(
        "hmm_kernel_forgets_memory",
        f"{PKG}/core/detection/kernels.py",
        "                    t = e[i] + alpha * m",
        "                    t = e[i] + alpha * alpha * m",
        DETECTION_TESTS,
    ),
    Mutation(
        "hmm_kernel_edge_unclamped",
        f"{PKG}/core/detection/kernels.py",
        "    left, right = max(s - 1, x_lo), min(s + 1, x_hi - 1)",
        "    left, right = s, s",
        DETECTION_TESTS,
    ),
    Mutation(
        "window_crop_without_margin",
        f"{PKG}/core/detection/detector.py",
        "        margin = 2 * (s.structuring_length // 2) + 2",
        "        margin = 0",
        DETECTION_TESTS,
    ),
    Mutation(
        "window_maps_swapped_not_copied",
        f"{PKG}/core/detection/temporal.py",
        "        if not regions:\n            self._previous, self._current",
        "        if True:\n            self._previous, self._current",
        DETECTION_TESTS,
    ),
    Mutation(
        "search_strips_always_the_first",
        f"{PKG}/core/detection/detector.py",
        "        n, k = s.search_every_frames, self.counters.frames % s.search_every_frames",
        "        n, k = s.search_every_frames, 0",
        DETECTION_TESTS,
    ),
    Mutation(
        "search_strip_read_after_the_window_was_written",
        f"{PKG}/core/detection/temporal.py",
        "                (col0, col1),\n            )\n        if not regions:",
        "                (col0, col1),\n            )\n            if regions:\n"
        "                self._previous[:, row0:row1, col0:col1] = "
        "self._current[:, row0:row1, col0:col1]\n        if not regions:",
        DETECTION_TESTS,
    ),
    Mutation(
        "coasting_track_searched_whole",
        f"{PKG}/core/detection/detector.py",
        "            or track is None\n            or track.age < 1",
        "            or track is None\n            or track.missed > 0\n"
        "            or track.age < 1",
        DETECTION_TESTS,
    ),
    Mutation(
        "statistics_refreshed_inside_the_frame",
        f"{PKG}/core/detection/detector.py",
        "            self._refresh_pending = True  # for the next frames (finish_frame)",
        "            self._refresh_statistics()",
        DETECTION_TESTS,
    ),
    # Flying it on a real vehicle: activation, failsafe, health, outputs, parameters
    Mutation(
        "managed_commands_while_inactive",
        f"{PKG}/nodes/managed.py",
        "return self._active and self._enabled and self._configured",
        "return self._configured",
        MANAGED_TESTS,
    ),
    Mutation(
        "managed_enable_ignored",
        f"{PKG}/nodes/managed.py",
        "        self._enabled = bool(request.data)\n",
        "        self._enabled = True\n",
        MANAGED_TESTS,
    ),
    Mutation(
        "stale_state_stop_holds",
        f"{PKG}/nodes/vpc_avoider.py",
        'if self._node_values["on_stale_state"] == "hold":',
        "if True:",
        MANAGED_TESTS,
    ),
    Mutation(
        "slow_solves_uncounted",
        f"{PKG}/nodes/vpc_avoider.py",
        '                self.counters["slow_solves"] += 1',
        "                pass",
        MANAGED_TESTS,
    ),
    Mutation(
        "health_stale_never_warns",
        f"{PKG}/core/health.py",
        "        if age > self.stale_limit_s():",
        "        if False:",
        ("test/test_health.py", "test/test_managed_nodes.py"),
    ),
    Mutation(
        "health_faults_never_expire",
        f"{PKG}/core/health.py",
        "_drop_before(self._times, now_s - self.window_s)  # faults older than the window expire",
        "pass",
        ("test/test_health.py",),
    ),
    Mutation(
        "enu_setpoint_not_rotated",
        f"{PKG}/core/autopilot.py",
        "    c, s = math.cos(yaw), math.sin(yaw)",
        "    c, s = 1.0, 0.0",
        AUTOPILOT_TESTS,
    ),
    Mutation(
        "mavlink_yaw_rate_sign",
        f"{PKG}/nodes/mavlink_bridge.py",
        "BodyVelocity.from_flu(t.linear.x, t.linear.y, t.linear.z, t.angular.z)",
        "BodyVelocity.from_flu(t.linear.x, t.linear.y, t.linear.z, -t.angular.z)",
        MANAGED_TESTS,
    ),
    Mutation(
        "unknown_parameters_unreported",
        f"{PKG}/nodes/common.py",
        '        if name not in declared and not name.startswith("qos_overrides.")',
        "        if False",
        MANAGED_TESTS,
    ),
    Mutation(
        "vehicle_mismatch_ignored",
        f"{PKG}/nodes/lateral_controller.py",
        "        if not self.commanding() or self._vehicle_mismatch:",
        "        if not self.commanding():",
        MANAGED_TESTS,
    ),
    # Camera coverage (the avoidance-envelope issue, item 2)
    Mutation(
        "coverage_s_star_not_clipped",
        f"{PKG}/core/vpc/avoider.py",
        "                sigma_ref, gamma_ref = in_view\n",
        "                pass\n",
        COVERAGE_TESTS,
    ),
    Mutation(
        "coverage_gamma_bound_dropped",
        f"{PKG}/core/vpc/avoider.py",
        "self.solver.set_feature_bounds(sigma_bounds, gamma_bounds)",
        "self.solver.set_feature_bounds(sigma_bounds, None)",
        COVERAGE_TESTS,
    ),
    Mutation(
        "coverage_let_pass_off",
        f"{PKG}/core/vpc/avoider.py",
        "            self._let_pass(float(x0[3]), float(x0[4]))",
        "            pass  # ",
        COVERAGE_TESTS,
    ),
    Mutation(
        "coverage_lost_at_edge_hovers",
        f"{PKG}/core/vpc/avoider.py",
        "if view is not None and last is not None and view.depth(*last) < VIEW_EDGE:",
        "if False:",
        COVERAGE_TESTS,
    ),
    Mutation(
        "coverage_view_never_given_up",
        f"{PKG}/core/vpc/avoider.py",
        "                or _turns_away(feature, in_view)\n",
        "                or True\n",
        COVERAGE_TESTS,
    ),
    Mutation(
        "coverage_margin_ignored",
        f"{PKG}/core/coverage.py",
        "return CoverageBox(s0 - h + margin, s0 + h - margin, g0 - w + margin, g0 + w - margin)",
        "return CoverageBox(s0 - h, s0 + h, g0 - w, g0 + w)",
        ("test/test_coverage.py",),
    ),
    Mutation(
        "fisheye_angle_from_z_ratio",
        f"{PKG}/core/camera.py",
        "theta = np.arctan2(r, b[:, 2])",
        "theta = np.arctan(r / np.maximum(np.abs(b[:, 2]), 1e-12))",
        ("test/test_camera.py",),
    ),
    Mutation(
        "encounter_always_in_view",
        f"{PKG}/sim/encounters.py",
        "return float(times[np.argmax(seen)]) if seen.any() else math.inf",
        "return 0.0",
        ("test/test_camera_rigs_closed_loop.py",),
    ),
    # Bags (the exact-replay issue)
    Mutation(
        "replay_tolerance_loose",
        f"{PKG}/bag/avoider_replay.py",
        "    if worst <= tolerance:",
        "    if worst <= tolerance + 1.0:",
        ("test/test_graph.py::test_exact_replay_reports_a_changed_weight_at_its_first_step",),
    ),
    Mutation(
        "recorder_always_reliable",
        f"{PKG}/nodes/bag_recorder.py",
        "reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in profiles)",
        "reliable = True",
        ("test/test_bag_recording.py",),
    ),
    Mutation(
        "recorder_latched_by_name_only",
        f"{PKG}/nodes/bag_recorder.py",
        "latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in profiles)",
        "latched = False",
        ("test/test_bag_recording.py",),
    ),
    Mutation(
        "reindex_no_recovery",
        f"{PKG}/bag/reindex.py",
        "        if not scan.complete:\n            _recover(path, scan)",
        "        if False:\n            _recover(path, scan)",
        ("test/test_bag_recording.py",),
    ),
    Mutation(
        "eq9_thrust_sign",
        f"{PKG}/core/vpc/model.py",
        "gravity - u[0] / mass,",
        "gravity + u[0] / mass,",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "eq10_damping_sign",
        f"{PKG}/core/vpc/model.py",
        "-lam * omega_z + lam * u[1],",
        "lam * omega_z + lam * u[1],",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "eq11_yaw_rate_sign",
        f"{PKG}/core/vpc/model.py",
        "    return ca.vertcat(\n        omega_z,",
        "    return ca.vertcat(\n        -omega_z,",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "eq16_v_z_sign",
        f"{PKG}/core/vpc/model.py",
        "+ ca.sin(sigma) * v_z) / r_star",
        "- ca.sin(sigma) * v_z) / r_star",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "eq16_v_x_sign",
        f"{PKG}/core/vpc/model.py",
        "(-ca.cos(sigma) * ca.cos(gamma) * v_x",
        "(ca.cos(sigma) * ca.cos(gamma) * v_x",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "eq17_omega_sign",
        f"{PKG}/core/vpc/model.py",
        "/ (r_star * ca.sin(sigma)) - omega_z,",
        "/ (r_star * ca.sin(sigma)) + omega_z,",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "eq17_v_x_sign",
        f"{PKG}/core/vpc/model.py",
        "ca.sin(gamma) * v_x / (r_star",
        "-ca.sin(gamma) * v_x / (r_star",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "gamma_wrap_removed",
        f"{PKG}/core/vpc/ocp.py",
        "d[3], wrap_symbolic(d[4]))",
        "d[3], d[4])",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "psi_wrap_removed",
        f"{PKG}/core/vpc/ocp.py",
        "ca.vertcat(wrap_symbolic(d[0]), d[1]",
        "ca.vertcat(d[0], d[1]",
        tuple(VPC_TESTS),
    ),
    Mutation(
        "sigma_bound_dropped",
        f"{PKG}/core/vpc/ocp.py",
        '"x_lb": (b.v_z_min, b.omega_z_min, b.sigma_min, b.gamma_min),',
        '"x_lb": (b.v_z_min, b.omega_z_min, -BIG, b.gamma_min),',
        tuple(VPC_TESTS),
    ),
    Mutation(
        "yaw_rate_bound_dropped",
        f"{PKG}/core/vpc/ocp.py",
        '"u_ub": (thrust_max, b.yaw_rate_cmd_max),',
        '"u_ub": (thrust_max, BIG),',
        tuple(VPC_TESTS),
    ),
    Mutation(
        "anti_windup_off",
        f"{PKG}/core/lqri.py",
        "        if not deepening:\n",
        "        if True:\n",
        ("test/test_lqri.py", "test/test_robustness_core.py"),
    ),
    Mutation(
        "ekf_tilt_ignored",
        f"{PKG}/core/estimation.py",
        "thrust_n * tilt_cosine / s.mass_kg",
        "thrust_n / s.mass_kg",
        ("test/test_estimation.py", "test/test_robustness_core.py"),
    ),
    Mutation(
        "ekf_gate_off",
        f"{PKG}/core/ekf_kernels.py",
        "    if not nis <= gate:",
        "    if False:",
        ("test/test_robustness_core.py",),
    ),
    Mutation(
        "quaternion_overflow_back",
        f"{PKG}/core/frames.py",
        "    x, y, z, w = (v / largest for v in values)\n",
        "    x, y, z, w = values\n",
        ("test/test_robustness_core.py", "test/test_nodes_fuzz.py"),
    ),
    Mutation(
        "delay_yaw_rate_from_the_noisy_estimate",
        f"{PKG}/core/vpc/delay.py",
        "        model = aircraft_after(last.x, last.command, span, self.model)[2]\n",
        "        model = state.yaw_rate\n",
        ("test/test_delay_compensation.py",),
    ),
    Mutation(
        "vpc_starts_from_the_noisy_yaw_rate_estimate",
        f"{PKG}/core/vpc/avoider.py",
        "            self._delay.yaw_rate(state)  # the Smith predictor's state too",
        "            state.yaw_rate  # the Smith predictor's state too",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "yaw_rate_offset_not_low_passed",
        f"{PKG}/core/vpc/delay.py",
        "        gain = 1.0 if tau <= 0.0 else 1.0 - math.exp(-span / tau)\n",
        "        gain = 1.0\n",
        ("test/test_delay_compensation.py",),
    ),
    Mutation(
        "yaw_rate_offset_dropped",
        f"{PKG}/core/vpc/delay.py",
        "        return model + offset\n",
        "        return model\n",
        ("test/test_delay_compensation.py",),
    ),
    Mutation(
        "a_one_frame_glimpse_is_a_detection",
        f"{PKG}/sim/sensors.py",
        "            if self.score < self.threshold:\n",
        "            if False:\n",
        ("test/test_sim_sensors.py",),
    ),
    Mutation(
        "a_confirmed_track_never_drops",
        f"{PKG}/sim/sensors.py",
        "            if self.confirmed and self._without > self.coast_frames:\n",
        "            if False:\n",
        ("test/test_sim_sensors.py",),
    ),
    Mutation(
        "frames_without_the_target_do_not_wear_its_score_down",
        f"{PKG}/sim/sensors.py",
        "        self.miss_evidence = -beta\n",
        "        self.miss_evidence = 0.0\n",
        ("test/test_sim_sensors.py",),
    ),
    Mutation(
        "the_virtual_point_gated_too",
        f"{PKG}/sim/sensors.py",
        "spec.target_snr if self.rig else None",
        "spec.target_snr",
        ("test/test_sim_sensors.py",),
    ),
    Mutation(
        "lost_over_an_edge_flown_towards_it_vertically",
        f"{PKG}/core/vpc/avoider.py",
        "        altitude = -down - step if above else -down + step\n",
        "        altitude = -down + step if above else -down - step\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "lost_over_an_edge_turned_away_from_its_bearing",
        f"{PKG}/core/vpc/avoider.py",
        "                heading = state.yaw\n",
        "                heading = heading\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "no_look_for_an_object_lost_before_its_window",
        f"{PKG}/core/vpc/avoider.py",
        "        self._look_for_a_lost_window(state, events)\n",
        "        None\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "lost_window_look_away_from_its_side",
        f"{PKG}/core/vpc/avoider.py",
        '            self._start_look(state, events, float(side), "edge_look")\n',
        '            self._start_look(state, events, -float(side), "edge_look")\n',
        ("test/test_avoider.py",),
    ),
    Mutation(
        "delay_not_carried_to_the_image_stamp",
        f"{PKG}/core/vpc/delay.py",
        "            first.x, first.command, feature.time_s - first.time_s, self.model\n",
        "            first.x, first.command, 0.0, self.model\n",
        ("test/test_delay_compensation.py",),
    ),
    Mutation(
        "quaternion_sign_rule_dropped",
        f"{PKG}/core/frames.py",
        "    return -q if q[int(np.argmax(np.abs(q)))] < 0 else q",
        "    return q",
        ("test/test_angles_frames.py",),
    ),
    Mutation(
        "lateral_thrust_check_off",
        f"{PKG}/nodes/lateral_controller.py",
        "if 0.0 <= thrust <= self._max_thrust():",
        "if True:",
        ("test/test_nodes_fuzz.py",),
    ),
    Mutation(
        "future_feature_accepted",
        f"{PKG}/core/vpc/avoider.py",
        "or feature.time_s > state.time_s + self.settings.avoidance.max_feature_lead_s",
        "or False",
        ("test/test_robustness_core.py",),
    ),
    # The avoidance envelope (issue 9): each rule undone in turn.
    Mutation(
        "side_switch_keeps_side",
        f"{PKG}/core/vpc/avoider.py",
        "self.reference[4] = -self.reference[4]",
        "self.reference[4] = self.reference[4]",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "turn_towards_allowed",
        f"{PKG}/core/vpc/reference_choice.py",
        "wanted = abs(wrap_scalar(feature.gamma)) + settings.turn_away_margin",
        "wanted = abs(wrap_scalar(feature.gamma)) - settings.turn_away_margin",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_by_noise",
        f"{PKG}/core/vpc/reference_choice.py",
        "return slope, abs(slope) >= 3.0 * math.sqrt(",
        "return slope, abs(slope) >= 0.0 * math.sqrt(",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "passed_object_forgotten",
        f"{PKG}/core/vpc/avoider.py",
        "self._passed_memory = drift is not None and drift >= 0.0",
        "self._passed_memory = drift is not None and drift > 0.0",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "lqri_reference_model_slow",
        f"{PKG}/core/lqri.py",
        "    reference_time_constant_s: float = 0.03  #",
        "    reference_time_constant_s: float = 0.1  #",
        ("test/test_lqri.py",),
    ),
    Mutation(
        "unavoidable_never",
        f"{PKG}/sim/encounters.py",
        "    return bool(np.any(farthest < radius))",
        "    return False",
        ("test/test_encounters.py", "test/test_montecarlo.py"),
    ),
    Mutation(
        "verdict_at_the_closest_approach_only",
        f"{PKG}/sim/encounters.py",
        "    return bool(np.any(farthest < radius))",
        "    return bool(farthest[np.argmin(np.linalg.norm(r0 + np.outer(taus, v_rel), axis=1))]"
        " < radius)",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "verdict_escape_reach_all_along_the_line_of_sight",
        f"{PKG}/sim/encounters.py",
        "    return np.hypot(across, up_down)",
        "    return np.linalg.norm(r, axis=1) + np.hypot(horizontal, vertical)",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "verdict_vertical_reach_ignored",
        f"{PKG}/sim/encounters.py",
        "    up_down = np.abs(r[:, 2]) + vertical",
        "    up_down = np.abs(r[:, 2])",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "sphere_broken_before_detection_called_avoidable",
        f"{PKG}/sim/encounters.py",
        "    if detection.closest_before_m < radius:\n        return True\n",
        "    if False:\n        return True\n",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "deviation_bound_without_backing_off",
        f"{PKG}/sim/encounters.py",
        "(max(1.0 - slowest, quickest - 1.0) + sidestep) * v + turned,",
        "(quickest - 1.0 + sidestep) * v + turned,",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "deviation_bound_without_acceleration_limits",
        f"{PKG}/sim/encounters.py",
        "            speed_change * _BOUND_STEP_S,\n",
        "            np.inf * s,\n",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "acceleration_limits_without_drag",
        f"{PKG}/sim/encounters.py",
        "    return drag * (2.0 * v + wind), drag * (v_z + wind)",
        "    return 0.0, 0.0",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "deviation_bound_without_the_attitude_lag",
        f"{PKG}/sim/encounters.py",
        "    tilt = limit - (limit - start) * np.exp(-np.asarray(seconds, dtype=float) / lag)",
        "    tilt = limit + 0.0 * np.asarray(seconds, dtype=float)",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "deviation_bound_from_level_whatever_the_tilt",
        f"{PKG}/sim/encounters.py",
        "    start = min(max(initial_tilt_rad, 0.0), limit)",
        "    start = 0.0",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "detection_state_without_its_tilt",
        f"{PKG}/sim/montecarlo.py",
        "        max(abs(aircraft.roll), abs(aircraft.pitch)),",
        "        None,",
        ("test/test_montecarlo.py",),
    ),
    Mutation(
        "verdict_from_the_geometry_not_the_run",
        f"{PKG}/sim/montecarlo.py",
        '        row["unavoidable"] = is_unavoidable(scenario, detection)',
        "        pass",
        ("test/test_montecarlo.py",),
    ),
    Mutation(
        "detection_state_velocity_in_the_body_frame",
        f"{PKG}/sim/closed_loop.py",
        "            [c * forward - n * lateral, n * forward + c * lateral, series"
        '["v_down_true"][row]],',
        '            [forward, lateral, series["v_down_true"][row]],',
        ("test/test_montecarlo.py", "test/test_escape_oracle.py"),
    ),
    # The escape oracle: was there an escape from a violation's first detection?
    Mutation(
        "escape_oracle_without_the_tilt_limit",
        f"{PKG}/sim/escape_oracle.py",
        "    for tilt in (params.max_tilt_rad, params.max_tilt_rad / 2.0, 0.0):",
        "    for tilt in (params.max_tilt_rad / 2.0, 0.0):",
        ("test/test_escape_oracle.py",),
    ),
    Mutation(
        "escape_oracle_keeps_the_worst",
        f"{PKG}/sim/escape_oracle.py",
        "                if least > best.min_range_m:",
        "                if least < best.min_range_m or math.isinf(best.min_range_m):",
        ("test/test_escape_oracle.py",),
    ),
    Mutation(
        "escape_oracle_clock_not_advanced",
        f"{PKG}/sim/escape_oracle.py",
        "    path = object_start + np.outer(time_s + STEP_S * np.arange(steps + 1),"
        " object_velocity)",
        "    path = object_start + np.outer(np.full(steps + 1, time_s), object_velocity)",
        ("test/test_escape_oracle.py",),
    ),
    Mutation(
        "escape_oracle_never_run",
        f"{PKG}/sim/montecarlo.py",
        '        if row["violated_safety"] and not row["unavoidable"]:',
        "        if False:",
        ("test/test_montecarlo.py",),
    ),
    Mutation(
        "no_escape_found_reversed",
        f"{PKG}/sim/montecarlo_report.py",
        '    return best is not None and math.isfinite(best) and best < row["safety_radius_m"]',
        '    return best is not None and math.isfinite(best) and best > row["safety_radius_m"]',
        ("test/test_montecarlo.py",),
    ),
    # The envelope's detection bound: a warning of exactly the bound is inside it
    Mutation(
        "warned_bound_exclusive",
        f"{PKG}/sim/montecarlo_report.py",
        "    return warning is not None and warning >= ENVELOPE_WARNING_S  # nan compares False",
        "    return warning is not None and warning > ENVELOPE_WARNING_S  # nan compares False",
        ("test/test_montecarlo.py",),
    ),
    # The warning (and the time to the sphere) runs to the sphere's entry, not its exit
    Mutation(
        "warning_to_the_sphere_exit",
        f"{PKG}/sim/encounters.py",
        "    return math.inf if crossing is None else crossing[0]",
        "    return math.inf if crossing is None else crossing[1]",
        ("test/test_encounters.py",),
    ),
    # The LQRI's reference feed-forward
    Mutation(
        "lqri_feed_forward_sign_flipped",
        f"{PKG}/core/lqri.py",
        "        return current, step / Ts / self.input_gain  # v̇ = b u  →  u = a / b",
        "        return current, -step / Ts / self.input_gain",
        ("test/test_lqri.py",),
    ),
    Mutation(
        "lqri_feed_forward_uncapped",
        f"{PKG}/core/lqri.py",
        "        step = min(max(step, -largest), largest)",
        "        pass",
        ("test/test_lqri.py",),
    ),
    Mutation(
        "lqri_feedback_about_the_reference_not_the_model",
        f"{PKG}/core/lqri.py",
        "        error = velocity - target",
        "        error = velocity - reference",
        ("test/test_lqri.py",),
    ),
    # The edge escape (a limited view's newcomer)
    Mutation(
        "edge_escape_also_for_an_object_there_from_the_start",
        f"{PKG}/core/vpc/avoider.py",
        "        came_in = feature.time_s - self._started_at >= a.engage_window_s",
        "        came_in = True",
        COVERAGE_TESTS,
    ),
    Mutation(
        "no_top_edge_look",
        f"{PKG}/core/vpc/avoider.py",
        "        elif above:",
        "        elif False:",
        COVERAGE_TESTS,
    ),
    Mutation(
        "top_edge_look_also_at_the_bottom_edge",
        f"{PKG}/core/vpc/avoider.py",
        "        elif above:",
        "        elif True:",
        COVERAGE_TESTS,
    ),
    Mutation(
        "top_edge_look_without_the_back_off",
        f"{PKG}/core/vpc/avoider.py",
        "            speed = self._pitch_look_speed if pitching else self.hold.forward_speed",
        "            speed = self.hold.forward_speed",
        COVERAGE_TESTS,
    ),
    Mutation(
        "rig_without_the_bottom_edge_look",
        f"{PKG}/core/vpc/avoider.py",
        "        if view is None or view.depth(sigma, gamma) >= VIEW_EDGE:",
        "        if not _limited(view) or view.depth(sigma, gamma) >= VIEW_EDGE:",
        COVERAGE_TESTS,
    ),
    Mutation(
        "bottom_edge_look_brakes",
        f"{PKG}/core/vpc/avoider.py",
        "            self._start_pitch_look(state, self._lost_edge_speed())",
        "            self._start_pitch_look(state, self._back_off_speed())",
        COVERAGE_TESTS,
    ),
    Mutation(
        "return_look_side_from_gamma_alone",
        f"{PKG}/core/vpc/avoider.py",
        "            bearing = wrap_scalar(state.yaw + float(self._predicted[1]) - old_yaw)",
        "            bearing = wrap_scalar(float(self._predicted[1]))",
        ("test/test_avoider.py",),
    ),
    # The evasion: the object's motion from bearings, and the guard that acts on it
    Mutation(
        "object_motion_without_the_likelihood_refinement",
        f"{PKG}/core/vpc/object_motion.py",
        "        max_nfev=MAX_EVALUATIONS,",
        "        max_nfev=1,",
        ("test/test_object_motion.py",),
    ),
    Mutation(
        "object_motion_paired_with_the_latest_pose",
        f"{PKG}/core/vpc/object_motion.py",
        "        pose = self._pose_at(time_s)",
        "        pose = self._pose_at(self._poses[-1][0]) if self._poses else None",
        ("test/test_object_motion.py",),
    ),
    Mutation(
        "evasion_never_starts",
        f"{PKG}/core/vpc/evasion.py",
        "        if flying_on[0] >= a.evasion_guard_radius_m or when[0] <= 0.0:",
        "        if True:",
        ("test/test_evasion.py", "test/test_evasion_closed_loop.py"),
    ),
    Mutation(
        "evasion_begun_in_the_step_whose_check_found_it",
        f"{PKG}/core/vpc/evasion.py",
        "            self._found = self._plan(state, band)",
        "            self._found = self._plan(state, band)\n"
        "            self.active, self._found = self._found, None",
        ("test/test_evasion.py",),
    ),
    Mutation(
        "deferred_evasion_check_dropped",
        f"{PKG}/core/vpc/avoider.py",
        "            self._evasion.check(*check)",
        "            pass",
        ("test/test_evasion.py", "test/test_evasion_closed_loop.py"),
    ),
    Mutation(
        "evasion_not_while_resuming",
        f"{PKG}/core/vpc/avoider.py",
        "        watching = self.mode in (Mode.AVOID, Mode.HOLD, Mode.RESUME)",
        "        watching = self.mode in (Mode.AVOID, Mode.HOLD)",
        ("test/test_evasion_closed_loop.py",),
    ),
    Mutation(
        "altitude_not_kept_after_a_loss_below",
        f"{PKG}/core/vpc/avoider.py",
        "        return return_descends and self._last_feature.sigma < math.pi / 2",
        "        return False",
        ("test/test_avoider.py", "test/test_camera_rigs_closed_loop.py"),
    ),
    Mutation(
        "return_look_speed_ratio_ignored",
        f"{PKG}/core/vpc/avoider.py",
        "                speed *= a.return_look_speed_ratio",
        "                pass",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "return_look_away_from_the_objects_side",
        f"{PKG}/core/vpc/avoider.py",
        "        self._look_yaw = wrap_scalar(self.hold.yaw + side * a.return_look_angle)",
        "        self._look_yaw = wrap_scalar(self.hold.yaw - side * a.return_look_angle)",
        (*COVERAGE_TESTS, "test/test_encounter_classes.py"),
    ),
    Mutation(
        "return_look_after_every_stop_in_a_limited_view",
        f"{PKG}/core/vpc/avoider.py",
        "        if limited and event in LOOK_STOPS and self._predicted is not None:",
        "        if limited and self._predicted is not None:",
        COVERAGE_TESTS,
    ),
    Mutation(
        "return_look_at_the_old_30_degrees",
        f"{PKG}/core/vpc/settings.py",
        "    return_look_angle: float = math.radians(60.0)",
        "    return_look_angle: float = math.radians(30.0)",
        ("test/test_camera_rigs_closed_loop.py",),
    ),
    Mutation(
        "resume_ignores_an_object_back_in_view",
        f"{PKG}/core/vpc/avoider.py",
        "        return self.mode is Mode.RESUME and self._look_side != 0.0",
        "        return False",
        COVERAGE_TESTS,
    ),
    Mutation(
        "resume_engages_after_every_stop",
        f"{PKG}/core/vpc/avoider.py",
        "        return self.mode is Mode.RESUME and self._look_side != 0.0",
        "        return self.mode is Mode.RESUME",
        COVERAGE_TESTS,
    ),
    Mutation(
        "return_look_still_due_after_an_engagement_from_resume",
        f"{PKG}/core/vpc/avoider.py",
        "        self._look_side = 0.0  # (nor is one due after an engagement from RESUME)\n",
        "",
        COVERAGE_TESTS,
    ),
    Mutation(
        "lost_at_a_side_edge_flown_on_at_cruise_speed",
        f"{PKG}/core/vpc/avoider.py",
        "            speed = self._lost_edge_speed()  # (at a side edge)",
        "            speed = m.forward_speed_mps  # (at a side edge)",
        COVERAGE_TESTS,
    ),
    Mutation(
        "reach_bound_without_the_faster_flight_on",
        f"{PKG}/sim/encounters.py",
        "    quickest = avoidance.lost_edge_speed_ratio if limited else 1.0",
        "    quickest = 1.0",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "reach_bound_without_the_side_step",
        f"{PKG}/sim/encounters.py",
        "    sidestep = avoidance.edge_sidestep_speed_ratio if flies_sidestep else 0.0",
        "    sidestep = 0.0",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "reach_bound_side_steps_with_every_view",
        f"{PKG}/sim/encounters.py",
        "    limited = _limited_in_azimuth(scenario)",
        "    limited = True",
        ("test/test_encounters.py",),
    ),
    Mutation(
        "return_look_never_started",
        f"{PKG}/core/vpc/avoider.py",
        "            self._start_look(state, events, side)\n",
        "",
        (*COVERAGE_TESTS, "test/test_encounter_classes.py"),
    ),
    Mutation(
        "return_look_held_for_ever",
        f"{PKG}/core/vpc/avoider.py",
        "            reached is not None and state.time_s - reached >= a.return_look_s",
        "            reached is not None and state.time_s - reached >= math.inf",
        COVERAGE_TESTS,
    ),
    Mutation(
        "edge_sidestep_towards_the_object",
        f"{PKG}/core/vpc/avoider.py",
        "        away = -math.sin(feature.gamma)  # the lateral part of −(cos γ, sin γ)",
        "        away = math.sin(feature.gamma)  # the lateral part of −(cos γ, sin γ)",
        COVERAGE_TESTS,
    ),
    Mutation(
        "edge_sidestep_outlives_a_called_off_escape",
        f"{PKG}/core/vpc/avoider.py",
        "            self._escape_down = None\n            self._end_sidestep()\n",
        "            self._escape_down = None\n",
        COVERAGE_TESTS,
    ),
    Mutation(
        "edge_sidestep_at_a_sigma_edge_too",
        f"{PKG}/core/coverage.py",
        "        if to_sigma_edge < min(to_min, to_max):\n            return 0\n",
        "",
        ("test/test_coverage.py", "test/test_avoider.py"),
    ),
    Mutation(
        "edge_escape_thrust_ignored_in_avoid",
        f"{PKG}/core/vpc/avoider.py",
        "            if self._escape_climbs() == (escape.thrust_n > thrust):",
        "            if False:",
        COVERAGE_TESTS,
    ),
    Mutation(
        "edge_escape_flies_on_forwards",
        f"{PKG}/core/vpc/avoider.py",
        "        return a.edge_escape_speed_ratio * m.forward_speed_mps",
        "        return m.forward_speed_mps",
        COVERAGE_TESTS,
    ),
    Mutation(
        "edge_escape_called_off_at_the_first_gap",
        f"{PKG}/core/vpc/avoider.py",
        "            not self._window or state.time_s - self._window[-1][0] > a.max_hold_s",
        "            not self._window or state.time_s - self._window[-1][0] > 0.0",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "edge_escape_leaves_the_altitude_band",
        f"{PKG}/core/vpc/avoider.py",
        "        altitude = min(max(wanted, floor), ceiling)",
        "        altitude = wanted",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "edge_escape_slow_vertical_loop",
        f"{PKG}/core/vpc/avoider.py",
        "        gain = a.vertical_speed_gain if vertical_speed_gain is None else "
        "vertical_speed_gain",
        "        gain = a.vertical_speed_gain",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "altitude_guard_with_the_cruise_loop",
        f"{PKG}/core/vpc/avoider.py",
        "            guard = self._stiff_altitude_hold(state, -edge)",
        "            guard = self._cruise_output("
        "state, [], FlightCondition(state.yaw, -edge, 0.0))",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "flown_on_below_the_floor",
        f"{PKG}/core/vpc/avoider.py",
        "        down = min(max(float(state.position_ned[2]), -ceiling), -floor)",
        "        down = float(state.position_ned[2])",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "flown_on_at_the_altitude_of_the_stop",
        f"{PKG}/core/vpc/avoider.py",
        "        if self._escape_down is None:\n            return down",
        "        if True:\n            return down",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_backs_off_without_a_time_limit",
        f"{PKG}/core/vpc/avoider.py",
        "return state.time_s < self._backoff_until and ",
        "return ",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_backs_off_from_an_object_aft_of_the_beam",
        f"{PKG}/core/vpc/avoider.py",
        "self._backoff_until and self._last_seen_forward_of_the_beam()",
        "self._backoff_until",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_backs_off_from_an_object_passing_behind",
        f"{PKG}/core/vpc/reference_choice.py",
        "    return significant and rate * math.sin(wrap_scalar(feature.gamma)) > 0",
        "    return significant and rate * math.sin(wrap_scalar(feature.gamma)) < 0",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_also_in_a_limited_view",
        f"{PKG}/core/vpc/avoider.py",
        "            and not _limited(view)  # (a forward camera has the edge escape)",
        "",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_near_the_nose_too",
        f"{PKG}/core/vpc/avoider.py",
        "            and abs(wrap_scalar(feature.gamma)) >= a.side_escape_bearing",
        "            and abs(wrap_scalar(feature.gamma)) >= 0.0 * a.side_escape_bearing",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_watch_not_restarted",
        f"{PKG}/core/vpc/avoider.py",
        "            self._bearing_watch.restart(state.time_s)\n"
        "            self._watch_again_at = None",
        "            self._watch_again_at = None",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_climb_at_engagement_only",
        f"{PKG}/core/vpc/avoider.py",
        "            and not self._passed_memory\n",
        "            and False\n",
        ("test/test_avoider.py", "test/test_encounter_classes.py"),
    ),
    Mutation(
        "side_escape_climb_from_the_first_detection_with_a_rig",
        f"{PKG}/core/vpc/avoider.py",
        "            and not self._coverage  # (a rig's edge in σ:",
        "            and True  # (a rig's edge in σ:",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "side_escape_climb_for_a_passed_object",
        f"{PKG}/core/vpc/avoider.py",
        "            and not self._passed_memory\n",
        "            and True\n",
        ("test/test_avoider.py",),
    ),
    Mutation(
        "lost_over_an_edge_ahead_flown_on_at_cruise_speed",
        f"{PKG}/core/vpc/avoider.py",
        "                    speed = self._back_off_speed()\n",
        "                    speed = m.forward_speed_mps\n",
        COVERAGE_TESTS,
    ),
    Mutation(
        "side_escape_climb_backs_off_before_the_engagement",
        f"{PKG}/core/vpc/avoider.py",
        "        if self._early_side or (self._side_escape",
        "        if (self._side_escape",
        ("test/test_avoider.py",),
    ),
]


def run(mutation: Mutation) -> tuple[bool, float]:
    path = REPO / mutation.path
    original = path.read_text(encoding="utf-8")
    if original.count(mutation.old) != 1:
        raise SystemExit(f"{mutation.name}: the seeded line is not unique in {mutation.path}")
    start = time.perf_counter()
    try:
        path.write_text(original.replace(mutation.old, mutation.new), encoding="utf-8")
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-x",
                "-q",
                "-p",
                "no:cacheprovider",
                *mutation.tests,
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
        )
    finally:
        path.write_text(original, encoding="utf-8")
    return result.returncode != 0, time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="run just these mutations (comma-separated names)")
    args = parser.parse_args()
    wanted = set(args.only.split(",")) if args.only else None
    chosen = [m for m in MUTATIONS if wanted is None or m.name in wanted]
    killed = 0
    for mutation in chosen:
        dead, seconds = run(mutation)
        killed += dead
        print(
            f"{mutation.name:28s} {'killed' if dead else 'SURVIVED'}  ({seconds:.0f} s)",
            flush=True,
        )
    print(f"killed={killed} survived={len(chosen) - killed} total={len(chosen)}")
    return 0 if killed == len(chosen) else 1


if __name__ == "__main__":
    raise SystemExit(main())
