"""Bad input and defects found in review, reproduced on the ROS-free core (issue 13).

Each test feeds the input that broke the core (or states the behaviour a README claim made)
and checks that it is now rejected and counted, and that good input is still served.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.estimation import EstimatorSettings, MocapEstimator
from spherical_vpc_ros.core.frames import euler_ned_from_enu_quaternion
from spherical_vpc_ros.core.lqri import LqriAxis, LqriSettings
from spherical_vpc_ros.core.sphere import reduced_feature_rates
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.avoider import Mode, VpcAvoider
from spherical_vpc_ros.core.vpc.model import discrete_model, model_parameter_vector
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.core.vpc.solver import VpcSolver
from spherical_vpc_ros.sim.scenario import load_scenario

G = 9.81


# ---------------------------------------------------------------- frames
@pytest.mark.parametrize("big", [1e200, 1e300, 1.7e308])
def test_huge_quaternion_components_give_the_rotation_not_an_error(big):
    roll, pitch, yaw = euler_ned_from_enu_quaternion([0.3 * big, 0.0, big, 0.5 * big])
    reference = euler_ned_from_enu_quaternion([0.3, 0.0, 1.0, 0.5])
    assert (roll, pitch, yaw) == pytest.approx(reference, abs=1e-12)
    assert min(abs(a) for a in reference) > 0.1  # (not the identity an overflow would give)


# ---------------------------------------------------------------- estimator
def _fly(est: MocapEstimator, t0: float, seconds: float, *, v=0.2, rate=100.0, **kw):
    """Feed a straight north flight at ``v`` m/s; return the last time."""
    t = t0
    for _ in range(round(seconds * rate)):
        t += 1.0 / rate
        est.add_mocap(t, np.array([v * t, 0.0, -1.0]), 0.0, **kw)
    return t


def test_one_far_mocap_sample_is_gated_and_the_filter_stays_finite():
    est = MocapEstimator(EstimatorSettings())
    t = _fly(est, 0.0, 2.0)
    for offset in (300.0, 1000.0, 1e5 - 1):
        t += 0.01
        assert not est.add_mocap(t, np.array([0.2 * t, offset, -1.0]), 0.0)
    t = _fly(est, t, 2.0)
    s = est.state()
    assert est.counters.rejected_outliers == 3
    assert abs(s.position_ned[1]) < 0.01 and s.v_forward == pytest.approx(0.2, abs=0.02)


@pytest.mark.parametrize("position", [1e100, 1e200, 1e300])
def test_absurd_positions_are_rejected_not_fused(position):
    est = MocapEstimator(EstimatorSettings())
    t = _fly(est, 0.0, 1.0)
    assert not est.add_mocap(t + 0.01, np.array([position, 0.0, 0.0]), 0.0)
    assert est.counters.rejected_non_finite == 1
    _fly(est, t + 0.01, 1.0)
    assert np.all(np.isfinite(est.state().position_ned))


def test_a_real_jump_is_followed_after_a_run_of_rejections():
    """The mocap body really moved (re-identified): after a run of rejections, start again."""
    settings = EstimatorSettings()
    est = MocapEstimator(settings)
    t = _fly(est, 0.0, 1.0)
    for _ in range(settings.rejections_before_reset):
        t += 0.01
        est.add_mocap(t, np.array([50.0, 0.0, -1.0]), 0.0)
    assert est.state().position_ned[0] == pytest.approx(50.0)
    assert est.counters.resets == 1


def test_a_future_stamp_neither_blocks_later_samples_nor_is_fused():
    est = MocapEstimator(EstimatorSettings())
    t = _fly(est, 0.0, 1.0, received_s=None)
    # With the receive clock: rejected outright.
    assert not est.add_mocap(t + 1e6, np.array([0.2 * t, 0, -1.0]), 0.0, received_s=t)
    assert est.counters.rejected_future == 1
    t = _fly(est, t, 1.0)
    assert est.time_s == pytest.approx(t)
    # Without it (the core alone): accepted as a gap, then later samples re-initialise after
    # a run of out-of-order rejections instead of being refused forever.
    est.add_mocap(t + 1e6, np.array([0.2 * t, 0, -1.0]), 0.0)
    accepted = est.counters.accepted
    t = _fly(est, t, 1.0)
    assert est.counters.accepted > accepted + 50
    assert est.time_s == pytest.approx(t)


def test_absurd_thrust_input_is_ignored_and_counted():
    est = MocapEstimator(EstimatorSettings())
    t = _fly(est, 0.0, 1.0)
    t = _fly(est, t, 0.5, thrust_n=1e300)
    t = _fly(est, t, 1.0)
    s = est.state()
    assert est.counters.ignored_inputs == 50
    assert np.all(np.isfinite(s.position_ned)) and abs(s.v_down) < 0.05


def test_thrust_input_uses_its_vertical_component_while_tilted():
    """Level flight at 20° roll needs T = m g / cos 20°: the EKF fed that thrust (and the
    attitude) must not see a vertical acceleration. Without cos φ cos θ it would estimate
    v̇_down = g (1 − 1/cos 20°) ≈ −0.63 m/s² and drift."""
    settings = EstimatorSettings(vertical_accel_noise=1e-6)
    est = MocapEstimator(settings)
    roll = math.radians(20.0)
    thrust = settings.mass_kg * settings.gravity_mps2 / math.cos(roll)
    _fly(est, 0.0, 3.0, thrust_n=thrust, roll=roll)
    assert abs(est.state().v_down) < 0.01


# ---------------------------------------------------------------- LQRI anti-windup
def _step_response(axis: LqriAxis, reference: float, seconds: float) -> np.ndarray:
    v, out = 0.0, []
    Ts = axis.settings.sample_time_s
    for _ in range(round(seconds / Ts)):
        v += axis.input_gain * axis.step(v, reference) * Ts
        out.append(v)
    return np.array(out)


class _NoAntiWindup(LqriAxis):
    def step(self, velocity: float, reference: float) -> float:
        error = velocity - reference
        raw = -float((self.gain @ np.array([error, self.integral]))[0])
        limit = self.settings.max_tilt_rad
        self.integral += error * self.settings.sample_time_s
        return float(np.clip(raw, -limit, limit))


def test_anti_windup_prevents_overshoot_on_a_reachable_saturating_step():
    """A 1 m/s step with a 5° tilt limit saturates for ≈ 1 s but is reachable: with
    conditional integration the response barely overshoots; a plain integrator winds up."""
    settings = LqriSettings(max_tilt_rad=math.radians(5.0))
    with_aw = _step_response(LqriAxis(-G, settings), 1.0, 15.0)
    without = _step_response(_NoAntiWindup(-G, settings), 1.0, 15.0)
    assert abs(with_aw[-1] - 1.0) < 0.01  # reached
    assert with_aw.max() - 1.0 < 0.03
    assert without.max() - 1.0 > 2 * (with_aw.max() - 1.0) + 0.03  # the test can tell


# ---------------------------------------------------------------- avoider
def _state(t: float, **kw) -> AircraftState:
    base = {"position_ned": np.array([0.0, 0.0, -1.0]), "v_forward": 0.2}
    return AircraftState(time_s=t, **{**base, **kw})


def _feature(t: float, sigma_deg=75.0, gamma_deg=8.0) -> FeatureMeasurement:
    return FeatureMeasurement(t, math.radians(sigma_deg), math.radians(gamma_deg))


@pytest.fixture(scope="module")
def solver() -> VpcSolver:
    return VpcSolver(VpcSettings())


def test_future_feature_is_rejected_and_does_not_mask_later_ones(solver):
    avoider = VpcAvoider(VpcSettings(), solver)
    avoider.step(_state(0.0), _feature(1e6))
    assert avoider.counters.rejected_features == 1
    t = 0.0
    while avoider.mode is Mode.CRUISE and t < 3.0:
        t += 0.04
        avoider.step(_state(t), _feature(t))
    assert avoider.mode is Mode.AVOID and t < 0.6


def test_future_feature_in_avoid_does_not_hide_the_loss(solver):
    settings = VpcSettings()
    avoider = VpcAvoider(settings, solver)
    t = 0.0
    while avoider.mode is not Mode.AVOID:
        t += 0.04
        avoider.step(_state(t), _feature(t))
    avoider.step(_state(t + 0.04), _feature(1e6))
    t += 0.04
    lost_by = t + settings.avoidance.lost_feature_timeout_s + 0.1
    while t < lost_by:
        t += 0.04
        avoider.step(_state(t), None)
    assert avoider.mode is Mode.HOLD


def test_cruise_corrects_drift_from_the_captured_condition(solver):
    avoider = VpcAvoider(VpcSettings(), solver)
    avoider.step(_state(0.0, yaw=0.0), None)
    drifted = avoider.step(_state(0.04, yaw=0.2, position_ned=np.array([0.0, 0.0, -0.7])), None)
    assert drifted.yaw_rate_cmd < -0.1  # turn back left to ψ = 0
    assert drifted.v_down_ref < -0.1  # climb back to −1 m
    assert drifted.thrust_n > VpcSettings().model.hover_thrust_n


def test_solver_and_lost_feature_prediction_use_the_measured_forward_speed(solver):
    settings = VpcSettings()
    avoider = VpcAvoider(settings, solver)
    t = 0.0
    while avoider.mode is not Mode.AVOID:
        t += 0.04
        avoider.step(_state(t, v_forward=0.0), _feature(t))
    before = avoider._predicted.copy()
    avoider.step(_state(t + 0.04, v_forward=0.0, yaw_rate=0.3), None)
    sigma_dot, gamma_dot = reduced_feature_rates(
        before[0],
        before[1],
        v_x=0.0,
        v_z=0.0,
        omega_z=0.3,
        range_m=settings.model.reference_range_m,
    )
    assert avoider._predicted == pytest.approx(before + 0.04 * np.array([sigma_dot, gamma_dot]))
    # The solver's prediction is the model at the measured speed, not the configured one.
    for speed in (0.0, 0.4):
        out = avoider.step(_state(t + 0.08, v_forward=speed), _feature(t + 0.08))
        plant = discrete_model(settings.solver.sample_time_s, settings.solver.rk4_substeps)
        x = out.solve.states[0]
        for u in out.solve.controls:
            x = np.asarray(plant(x, u, model_parameter_vector(settings.model, speed))).ravel()
        assert x == pytest.approx(out.solve.states[-1], abs=1e-10)
        t += 0.04


def test_detections_are_ignored_for_the_rearm_delay(solver):
    settings = VpcSettings().with_overrides(avoidance={"rearm_delay_s": 2.0})
    avoider = VpcAvoider(settings, solver)
    avoider.mode, avoider._stopped_at = Mode.RESUME, 0.0
    t = 0.0
    while t < 1.9:
        t += 0.04
        assert avoider.step(_state(t), _feature(t)).mode is Mode.RESUME
    while avoider.mode is not Mode.AVOID and t < 3.0:
        t += 0.04
        avoider.step(_state(t), _feature(t))
    assert 2.0 <= t <= 2.0 + settings.avoidance.engage_window_s + 0.1


def test_weights_change_live_without_rebuilding(solver):
    x0 = np.array([0.0, 0.0, 0.0, math.radians(75), math.radians(10)])
    x_ref = np.array([0.0, 0.0, 0.0, math.radians(80), math.radians(110)])
    local = VpcSolver(VpcSettings())
    first = local.solve(x0, x_ref)
    changed = VpcSettings().with_overrides(cost={"q_diag": (0.5, 2.0, 0.1, 40.0, 10.0)})
    so_file = local.compiled
    local.update_settings(changed)
    local.reset()
    second = local.solve(x0, x_ref)
    fresh = VpcSolver(changed).solve(x0, x_ref)
    assert local.compiled == so_file
    assert not np.allclose(first.controls, second.controls)
    assert second.controls == pytest.approx(fresh.controls, abs=1e-10)


def test_max_iterations_falls_back_and_counts():
    settings = VpcSettings().with_overrides(solver={"max_iterations": 1, "kkt_tolerance": 1e-12})
    local = VpcSolver(settings)
    x0 = np.array([0.0, 0.0, 0.0, math.radians(75), math.radians(10)])
    x_ref = np.array([0.0, 0.0, 0.0, math.radians(80), math.radians(110)])
    result = local.solve(x0, x_ref)
    assert result.status == "fallback_hold"
    assert local.counters.by_status["max_iterations"] == 1 and local.counters.failures == 1
    assert result.command == pytest.approx([settings.model.hover_thrust_n, 0.0])


def test_converged_mode_converges_from_hard_starts():
    """Far from the reference, near the σ bounds, γ error across ±π, saturated rates: the
    converged mode reaches the KKT tolerance from a cold start every time."""
    rng = np.random.default_rng(3)
    local = VpcSolver(VpcSettings().with_overrides(solver={"max_iterations": 30}))
    for _ in range(200):
        x0 = np.array(
            [
                rng.uniform(-3, 3),
                rng.uniform(-0.4, 0.4),
                rng.uniform(-0.8, 0.8),
                rng.uniform(0.36, 2.78),
                rng.uniform(-3.1, 3.1),
            ]
        )
        x_ref = np.array([rng.uniform(-3, 3), 0, 0, rng.uniform(1.2, 1.9), rng.uniform(-3.1, 3.1)])
        local.reset()
        result = local.solve(x0, x_ref)
        assert result.status == "converged", (x0, x_ref)


def test_line_search_never_accepts_a_step_that_raises_the_merit():
    """Hand the line search a step far worse than Gauss–Newton's (as a bad linearisation
    would): the plan it keeps has a merit no larger than where it started."""
    local = VpcSolver(VpcSettings())
    x0 = np.array([0.0, 0.0, 0.0, math.radians(75), math.radians(10)])
    x_ref = np.array([0.0, 0.0, 0.0, math.radians(80), math.radians(110)])
    local.solve(x0, x_ref)
    rng = np.random.default_rng(0)
    for _ in range(20):
        start = local._controls.copy()
        merit_start = local._merit()
        local._controls[:] = start
        assert local._line_search(start + rng.normal(0, 3.0, start.shape), None) is not None
        assert local._merit() <= merit_start * (1 + 1e-12)
    assert local.counters.backtracks > 0


def test_reset_counters_gives_per_run_counts():
    local = VpcSolver(VpcSettings())
    local.solve(np.full(5, np.nan), np.zeros(5))
    assert local.counters.failures == 1
    local.reset_counters()
    assert local.counters.failures == 0


# ---------------------------------------------------------------- settings
def test_thrust_bounds_follow_the_mass():
    heavy = VpcSettings().with_overrides(model={"mass_kg": 2.0})
    lo, hi = heavy.thrust_bounds_n
    assert lo == pytest.approx(0.8 * 2.0 * 9.81) and hi == pytest.approx(1.2 * 2.0 * 9.81)


@pytest.mark.parametrize(
    "bounds",
    [
        {"yaw_rate_cmd_min": 0.5},
        {"yaw_rate_cmd_max": -0.5},
        {"v_z_min": 0.1},
        {"omega_z_max": -0.1},
    ],
)
def test_bounds_that_exclude_hover_are_refused(bounds):
    with pytest.raises(ConfigError, match="min < 0 < max"):
        VpcSettings().with_overrides(bounds=bounds)


# ---------------------------------------------------------------- scenario files
@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("sensor: {mode: virtal}\n", "sensor.mode"),
        ("aircraft: [1, 2]\n", "aircraft must be a mapping"),
        ("duration_s: fast\n", "duration_s"),
        ("object: {position_ned: [1, 2]}\n", "object.position_ned needs 3"),
        ("seed: 1.5\n", "seed"),
        ("[1, 2]\n", "mapping"),
    ],
)
def test_bad_scenario_files_name_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "mine.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as error:
        load_scenario(path)
    assert str(path) in str(error.value)


def test_estimator_settings_refuse_nonsense():
    with pytest.raises(ConfigError, match="innovation_gate"):
        replace(EstimatorSettings(), innovation_gate=0.0)


def test_yaw_rate_command_input_tracks_a_step_that_mocap_alone_lags():
    """README claim (the command-input branch): fed u_ω, the EKF predicts ω with eq. (10)
    and follows a yaw-rate step better than from mocap yaw alone (measured: RMS error over
    the 0.5 s transient 0.032 vs 0.046 rad/s)."""
    lam, rate, u = 5.9, 100.0, 0.8
    errors = {}
    for use_input in (False, True):
        est = MocapEstimator(EstimatorSettings(yaw_noise_rad=0.001))
        rng = np.random.default_rng(4)
        yaw = w = 0.0
        window = []
        for k in range(1, 301):
            t = k / rate
            command = u if t >= 1.0 else 0.0
            w_next = math.exp(-lam / rate) * w + (1 - math.exp(-lam / rate)) * command
            yaw += (w + w_next) / 2 / rate
            w = w_next
            est.add_mocap(
                t,
                np.zeros(3),
                yaw + rng.normal(0, 0.001),
                yaw_rate_cmd=command if use_input else None,
            )
            if 1.0 <= t <= 1.5:  # the step's transient
                window.append(est.state().yaw_rate - w)
        errors[use_input] = float(np.sqrt(np.mean(np.square(window))))
    assert errors[True] < 0.8 * errors[False], errors
