"""LQRI lateral control: gains vs python-control, stability, integral action, anti-windup."""

from __future__ import annotations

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


def test_tilt_compensation():
    assert tilt_compensated_thrust(7.0, 0.0, 0.0) == pytest.approx(7.0)
    assert tilt_compensated_thrust(7.0, 0.2, 0.1) == pytest.approx(
        7.0 / (math.cos(0.2) * math.cos(0.1))
    )
    assert tilt_compensated_thrust(7.0, 1.5, 0.0) == pytest.approx(7.0 * 1.3)
