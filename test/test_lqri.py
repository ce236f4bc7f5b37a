"""LQRI lateral control: gains vs python-control, stability, integral action, anti-windup."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.lqri import (
    LqriAxis,
    LqriSettings,
    augmented_model,
    lqri_gain,
    tilt_compensated_thrust,
)

G = 9.81


@pytest.mark.parametrize("gain", [-G, G, 2.0])
def test_gain_matches_python_control_dlqr(gain):
    settings = LqriSettings()
    A, B = augmented_model(gain, settings.sample_time_s)
    K_ref, _, _ = control.dlqr(
        A, B, np.diag([settings.q_velocity, settings.q_integral]), np.array([[settings.r_command]])
    )
    assert np.allclose(lqri_gain(gain, settings), K_ref, rtol=1e-8)


def test_augmented_model_is_the_zoh_discretisation():
    Ts, b = 0.04, -G
    A, B = augmented_model(b, Ts)
    sys_c = control.ss([[0, 0], [1, 0]], [[b], [0]], np.eye(2), np.zeros((2, 1)))
    sys_d = control.c2d(sys_c, Ts, method="zoh")
    assert np.allclose(A, sys_d.A) and np.allclose(B, sys_d.B)


@pytest.mark.parametrize("gain", [-G, G])
def test_closed_loop_poles_are_stable(gain):
    settings = LqriSettings()
    A, B = augmented_model(gain, settings.sample_time_s)
    poles = np.linalg.eigvals(A - B @ lqri_gain(gain, settings))
    assert np.all(np.abs(poles) < 1.0)


def _simulate(
    axis: LqriAxis, reference: float, seconds: float, disturbance: float = 0.0, v0: float = 0.0
) -> np.ndarray:
    v, out = v0, []
    dt = axis.settings.sample_time_s
    for _ in range(round(seconds / dt)):
        u = axis.step(v, reference)
        for _ in range(10):  # plant at 10× the controller rate
            v += dt / 10 * (axis.input_gain * u + disturbance - 0.3 * v)
        out.append(v)
    return np.array(out)


def test_zero_steady_state_error_under_constant_disturbance():
    axis = LqriAxis(-G, LqriSettings())
    v = _simulate(axis, reference=0.2, seconds=20.0, disturbance=0.15)
    assert abs(v[-1] - 0.2) < 1e-3
    # Without the integrator (q_integral tiny) a proportional loop keeps an offset.
    weak = LqriAxis(-G, LqriSettings(q_integral=1e-9))
    v_weak = _simulate(weak, reference=0.2, seconds=20.0, disturbance=0.15)
    assert abs(v_weak[-1] - 0.2) > 5 * abs(v[-1] - 0.2)


def test_anti_windup_limits_integrator_and_overshoot():
    settings = LqriSettings(max_tilt_rad=math.radians(2.0))
    axis = LqriAxis(-G, settings)
    v = _simulate(axis, reference=2.0, seconds=30.0)
    assert axis.integral > -50  # bounded: without the freeze it would reach ≈ −(2·30)
    overshoot = v.max() - 2.0
    assert overshoot < 0.1 * 2.0


def test_bad_lqri_settings_are_refused():
    with pytest.raises(ConfigError, match=r"lqri\.r_command"):
        LqriSettings(r_command=0.0)
    with pytest.raises(ConfigError, match=r"lqri\.reference_time_constant_s"):
        LqriSettings(reference_time_constant_s=-0.1)
    for fraction in (0.0, 1.5, math.nan):
        with pytest.raises(ConfigError, match=r"lqri\.feedforward_tilt_fraction"):
            LqriSettings(feedforward_tilt_fraction=fraction)


def _written_reference_model(settings: LqriSettings, b: float, v0: float, ref: float, n: int):
    """The reference model written out: a first-order lag, its change per sample at most
    fraction × max tilt × |b| × Ts."""
    Ts, tau = settings.sample_time_s, settings.reference_time_constant_s
    limit = settings.feedforward_tilt_fraction * settings.max_tilt_rad * abs(b) * Ts
    model = [v0]
    for _ in range(n):
        change = (ref - model[-1]) * (1 - math.exp(-Ts / tau))
        model.append(model[-1] + max(-limit, min(limit, change)))
    return np.array(model)


@pytest.mark.parametrize(
    "b, v0, ref",
    [(-G, 0.2, -0.2), (G, 0.0, 0.3), (-G, -0.1, 0.05), (G, 0.0, 0.6)],  # (the last: capped)
)
def test_a_speed_change_follows_the_reference_model_on_the_exact_model(b, v0, ref):
    """On the model the gains are designed for (v̇ = b u, zero-order hold) the feed-forward
    alone flies the reference model: the speed is the written-out model's at every sample
    and the feedback never acts (error 0); its tilt stays within the fraction of the limit."""
    settings = LqriSettings()
    axis = LqriAxis(b, settings)
    assert axis.step(v0, v0) == 0.0  # flying steadily at v0 (the model starts there)
    Ts, v, speeds, tilts = settings.sample_time_s, v0, [v0], []
    for _ in range(40):
        u = axis.step(v, ref)
        v += b * u * Ts
        speeds.append(v)
        tilts.append(u)
    assert np.allclose(speeds, _written_reference_model(settings, b, v0, ref, 40), atol=1e-12)
    assert max(abs(t) for t in tilts) <= settings.feedforward_tilt_fraction * settings.max_tilt_rad
    assert abs(speeds[-1] - ref) < 1e-3 and axis.integral == pytest.approx(0.0, abs=1e-12)
    # the reference as a step (the feedback's own pace) is slower: 0.2 s in, further off
    step = LqriAxis(b, LqriSettings(reference_time_constant_s=0.0))
    v_step = v0
    step.step(v0, v0)
    for _ in range(5):
        v_step += b * step.step(v_step, ref) * Ts
    assert abs(speeds[5] - ref) < 0.6 * abs(v_step - ref)


def test_a_back_off_is_flown_at_the_feed_forward_cap():
    """The edge escape's back-off, 0.2 → −0.2 m/s: on the exact model (v̇ = b u, b = −g)
    the speed changes at the cap, 0.8 · θ_max · g, from the first sample and is within 5 %
    of the new speed by 0.16 s (4 samples; the cap alone needs 0.4 / (0.8 θ_max g) ≈ 0.12 s).
    Along the former exponential of 0.1 s it is still 20 % short then."""
    settings = LqriSettings()
    axis = LqriAxis(-G, settings)
    Ts, v = settings.sample_time_s, 0.2
    axis.step(v, v)
    cap = settings.feedforward_tilt_fraction * settings.max_tilt_rad * G
    speeds = []
    for _ in range(6):
        v += -G * axis.step(v, -0.2) * Ts
        speeds.append(v)
    assert speeds[0] == pytest.approx(0.2 - cap * Ts)
    assert abs(speeds[3] + 0.2) < 0.05 * 0.4
    slow = LqriAxis(-G, dataclasses.replace(settings, reference_time_constant_s=0.1))
    v = 0.2
    slow.step(v, v)
    for _ in range(4):
        v += -G * slow.step(v, -0.2) * Ts
    assert abs(v + 0.2) > 0.2 * 0.4


def test_in_steady_flight_the_feed_forward_changes_nothing():
    """A constant reference: the same noisy speeds give the same commands with the reference
    model as without it (the feedback gains, and so the noise in the attitude, unchanged)."""
    rng = np.random.default_rng(3)
    speeds = 0.2 + 0.01 * rng.standard_normal(200)
    shaped, plain = (
        LqriAxis(-G, LqriSettings()),
        LqriAxis(-G, LqriSettings(reference_time_constant_s=0.0)),
    )
    shaped.step(0.2, 0.2)  # the model starts at the speed, here the reference
    plain.step(0.2, 0.2)
    a = [shaped.step(v, 0.2) for v in speeds]
    b = [plain.step(v, 0.2) for v in speeds]
    assert np.allclose(a, b, atol=1e-15)


def test_tilt_compensation():
    assert tilt_compensated_thrust(7.0, 0.0, 0.0) == pytest.approx(7.0)
    assert tilt_compensated_thrust(7.0, 0.2, 0.1) == pytest.approx(
        7.0 / (math.cos(0.2) * math.cos(0.1))
    )
    assert tilt_compensated_thrust(7.0, 1.5, 0.0) == pytest.approx(7.0 * 1.3)
