"""Image-delay compensation: a delayed feature carried to the control time by the model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from spherical_vpc_ros.core.angles import wrap_to_pi
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.avoider import Mode
from spherical_vpc_ros.core.vpc.delay import DelayCompensator
from spherical_vpc_ros.core.vpc.settings import ModelSettings
from spherical_vpc_ros.sim.closed_loop import MODE_CODES, run_scenario
from spherical_vpc_ros.sim.scenario import scenario_from_dict

FIG4 = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "fig4_camera.yaml"


def _turning(compensator: DelayCompensator, omega: float, until: float) -> None:
    """A hovering aircraft (no forward speed) turning at a steady ω, commanded ω."""
    hover = 0.71 * 9.81
    for k in range(int(until / 0.04) + 1):
        t = 0.04 * k
        state = AircraftState(t, np.zeros(3), yaw=omega * t, yaw_rate=omega, v_forward=0.0)
        compensator.record(state, hover, omega)


def test_a_pure_turn_moves_gamma_back_by_omega_times_the_delay():
    compensator = DelayCompensator(ModelSettings(), horizon_s=1.0)
    omega = 0.5
    _turning(compensator, omega, until=2.0)
    feature = FeatureMeasurement(1.8, math.radians(70.0), math.radians(30.0))
    now = compensator.predict(feature, 2.0)
    # γ̇ = sin γ v_x / (r* sin σ) − ω_z with v_x = 0; σ̇ = v_z sin σ / r* with v_z = 0
    assert now.time_s == 2.0
    assert now.sigma == pytest.approx(feature.sigma, abs=1e-9)
    assert now.gamma == pytest.approx(feature.gamma - omega * 0.2, abs=1e-9)
    assert compensator.predicted == 1


def test_the_commands_issued_since_the_image_drive_the_prediction():
    """ω starts at 0 and the command steps to u: ω(t) = u(1 − e^{−λt}) (eq. 10), so γ
    falls by u(t − (1 − e^{−λt})/λ) — written out, against the RK4 of the model."""
    model = ModelSettings()
    compensator = DelayCompensator(model, horizon_s=1.0)
    hover, u = model.mass_kg * model.gravity_mps2, 0.6
    for k in range(26):
        t = 0.04 * k
        lam = model.yaw_damping
        omega = 0.0 if t < 0.4 else u * (1 - math.exp(-lam * (t - 0.4)))
        command = 0.0 if t < 0.4 - 1e-9 else u
        compensator.record(
            AircraftState(t, np.zeros(3), yaw_rate=omega, v_forward=0.0), hover, command
        )
    feature = FeatureMeasurement(0.4, math.radians(90.0), 0.0)
    now = compensator.predict(feature, 1.0)
    lam, d = model.yaw_damping, 0.6
    expected = -u * (d - (1 - math.exp(-lam * d)) / lam)
    assert now.gamma == pytest.approx(expected, abs=1e-5)


def test_a_feature_between_control_steps_starts_from_the_yaw_rate_at_its_image_time():
    """The image at 0.42 s falls inside the step begun at 0.40 s, when the command stepped
    to u: ω has already risen to u(1 − e^{−0.02λ}) by then. Written out, γ falls by
    ∫_{0.42}^{1.0} u(1 − e^{−λ(t − 0.4)}) dt."""
    model = ModelSettings()
    compensator = DelayCompensator(model, horizon_s=1.0)
    hover, u, lam = model.mass_kg * model.gravity_mps2, 0.6, model.yaw_damping
    for k in range(26):
        t = 0.04 * k
        command = 0.0 if t < 0.4 - 1e-9 else u
        compensator.record(AircraftState(t, np.zeros(3), v_forward=0.0), hover, command)
    feature = FeatureMeasurement(0.42, math.radians(90.0), 0.0)
    now = compensator.predict(feature, 1.0)
    a, b = 0.02, 0.6  # the integral's limits, from the step at 0.4 s
    expected = -u * ((b - a) - (math.exp(-lam * a) - math.exp(-lam * b)) / lam)
    assert now.gamma == pytest.approx(expected, abs=1e-6)


def test_the_yaw_rate_comes_from_the_commands_not_the_noisy_estimate():
    """A steady turn commanded at u whose estimated ω_z jumps ±0.3 rad/s (mocap yaw noise
    differentiated): the prediction follows the commands' model, γ falls by u·d."""
    model = ModelSettings()
    compensator = DelayCompensator(model, horizon_s=1.0)
    hover, u = model.mass_kg * model.gravity_mps2, 0.5
    rng = np.random.default_rng(3)
    for k in range(51):
        t = 0.04 * k
        noisy = u + 0.3 * rng.choice([-1.0, 1.0])
        state = AircraftState(t, np.zeros(3), yaw_rate=u if k == 0 else noisy, v_forward=0.0)
        compensator.record(state, hover, u)
    feature = FeatureMeasurement(1.8, math.radians(90.0), 0.4)
    now = compensator.predict(feature, 2.0)
    assert now.gamma == pytest.approx(0.4 - u * 0.2, abs=1e-9)


def test_features_of_now_the_future_or_before_the_history_are_left_as_they_are():
    compensator = DelayCompensator(ModelSettings(), horizon_s=0.5)
    _turning(compensator, 0.3, until=2.0)
    current = FeatureMeasurement(2.0, 1.0, 0.2)
    assert compensator.predict(current, 2.0) is current
    ancient = FeatureMeasurement(0.5, 1.0, 0.2)  # the history only reaches back 0.5 s
    assert compensator.predict(ancient, 2.0) is ancient
    assert compensator.too_old == 1


def test_the_yaw_rate_state_takes_a_lasting_offset_of_the_estimate_with_its_time_constant():
    """A steady turn commanded at u whose estimate steps to u + b at 1 s (a yaw disturbance
    the model does not know): the VPC's ω_z is the model's u plus the offset low-passed,
    u + b(1 − e^{−(t − 1 + Δt)/τ}) (the step at 1 s already takes its sample in) — written
    out — and the feature prediction keeps the model."""
    model, tau, u, b = ModelSettings(), 0.5, 0.4, 0.2
    compensator = DelayCompensator(model, horizon_s=1.0, yaw_rate_observer_s=tau)
    hover = model.mass_kg * model.gravity_mps2
    for k in range(101):
        t = 0.04 * k
        state = AircraftState(t, np.zeros(3), yaw_rate=u + (b if t >= 1.0 - 1e-9 else 0.0))
        if k > 0:
            taken_in = t - 1.0 + 0.04
            expected = u + (b * (1.0 - math.exp(-taken_in / tau)) if t >= 1.0 - 1e-9 else 0.0)
            assert compensator.yaw_rate(state) == pytest.approx(expected, abs=1e-9), t
        compensator.record(state, hover, u)
    feature = FeatureMeasurement(3.8, math.radians(90.0), 0.4)
    now = compensator.predict(feature, 4.0)
    assert now.gamma == pytest.approx(0.4 - u * 0.2, abs=1e-9)  # the model's ω = u


def test_the_yaw_rate_state_keeps_the_estimates_noise_out():
    """Estimate = u ± 0.3 rad/s at random: with τ = 0.5 s the VPC's ω_z stays within
    0.3·g/(2 − g) of the noise's spread (g = 1 − e^{−Δt/τ}, a first-order low-pass of
    white noise); with τ = 0 it is the estimate itself."""
    model, u = ModelSettings(), 0.3
    hover = model.mass_kg * model.gravity_mps2
    spreads = {}
    for tau in (0.5, 0.0):
        compensator = DelayCompensator(model, horizon_s=1.0, yaw_rate_observer_s=tau)
        rng = np.random.default_rng(5)
        used, estimates = [], []
        for k in range(400):
            state = AircraftState(0.04 * k, np.zeros(3), yaw_rate=u + 0.3 * rng.choice([-1, 1]))
            used.append(compensator.yaw_rate(state))
            estimates.append(state.yaw_rate)
            compensator.record(state, hover, u)
        spreads[tau] = float(np.std(used[100:]))
        if tau == 0.0:
            assert used == estimates
    gain = 1.0 - math.exp(-0.04 / 0.5)
    assert spreads[0.5] < 1.3 * 0.3 * math.sqrt(gain / (2.0 - gain)), spreads
    assert spreads[0.0] == pytest.approx(0.3, rel=0.05)


def _fig4(delay_s: float, compensate: bool) -> dict[str, np.ndarray]:
    data = yaml.safe_load(FIG4.read_text())
    data["name"] = "fig4_camera"
    data["duration_s"] = 12.0
    data["sensor"]["delay_s"] = delay_s
    data["vpc"]["avoidance"]["delay_compensation"] = compensate
    return run_scenario(scenario_from_dict(data)).series


@pytest.mark.slow
def test_the_compensated_feature_matches_the_simulators_truth_at_the_control_time():
    """At 0.3 s of image delay the feature the VPC starts from is, compensated, within the
    model error of the true line of sight *now*; uncompensated it is 0.3 s old."""
    errors = {}
    for compensate in (False, True):
        s = _fig4(0.3, compensate)
        rows = (s["mode"] == MODE_CODES[Mode.AVOID]) & np.isfinite(s["sigma_used"])
        rows &= s["t"] > s["t"][rows][0] + 1.0  # the spiral established
        d_sigma = s["sigma_used"][rows] - s["sigma_true"][rows]
        d_gamma = wrap_to_pi(s["gamma_used"][rows] - s["gamma_true"][rows])
        errors[compensate] = float(np.sqrt(np.mean(d_sigma**2 + d_gamma**2)))
    assert errors[True] < 0.5 * errors[False], errors
    assert errors[True] < math.radians(1.5), np.degrees(list(errors.values()))
