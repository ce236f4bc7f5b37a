"""EKF on mocap position + yaw: consistency (NEES), convergence, drops, disorder, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from spherical_vpc_ros.core.estimation import EstimatorSettings, MocapEstimator

RATE = 100.0


def _truth(seconds: float, settings: EstimatorSettings, seed: int, *, v0=(0.2, 0.0, 0.0), w0=0.0):
    """Truth from the filter's own model class: white body and yaw accelerations."""
    rng = np.random.default_rng(seed)
    fine = 0.001
    per_sample = round(1 / RATE / fine)
    n, e, d = 0.0, 0.0, -1.0
    vf, vl, vd = v0
    psi, w = 0.3, w0
    out = []
    for k in range(round(seconds * RATE)):
        for _ in range(per_sample):
            a = rng.normal(0, 1, 4) / math.sqrt(fine)
            vf += fine * (math.sqrt(settings.accel_noise) * a[0] + w * vl)
            vl += fine * (math.sqrt(settings.accel_noise) * a[1] - w * vf)
            vd += fine * math.sqrt(settings.vertical_accel_noise) * a[2]
            w += fine * math.sqrt(settings.yaw_accel_noise) * a[3]
            psi += fine * w
            c, s = math.cos(psi), math.sin(psi)
            n += fine * (c * vf - s * vl)
            e += fine * (s * vf + c * vl)
            d += fine * vd
        out.append(
            (
                (k + 1) / RATE,
                np.array([n, e, d, vf, vl, vd, math.atan2(math.sin(psi), math.cos(psi)), w]),
            )
        )
    return out


def _measure(x, settings, rng):
    pos = x[:3] + rng.normal(0, settings.position_noise_m, 3)
    return pos, float(x[6] + rng.normal(0, settings.yaw_noise_rad))


def test_nees_is_consistent_with_chi_square():
    settings = EstimatorSettings(accel_noise=0.5, yaw_accel_noise=0.5, vertical_accel_noise=0.5)
    rng = np.random.default_rng(7)
    est = MocapEstimator(settings)
    nees = []
    for t, x in _truth(30.0, settings, seed=3):
        est.add_mocap(t, *_measure(x, settings, rng))
        if t < 2.0:
            continue  # initial transient from the zero-velocity start
        s = est.state()
        xhat = np.array([*s.position_ned, s.v_forward, s.v_lateral, s.v_down, s.yaw, s.yaw_rate])
        err = xhat - x
        err[6] = math.atan2(math.sin(err[6]), math.cos(err[6]))
        nees.append(float(err @ np.linalg.solve(est.covariance(), err)))
    nees = np.array(nees)
    lo, hi = chi2.ppf([0.025, 0.975], df=8)
    inside = np.mean((nees > lo) & (nees < hi))
    assert inside > 0.85, f"only {inside:.0%} of NEES inside [{lo:.1f}, {hi:.1f}]"
    assert 0.6 * 8 < nees.mean() < 1.5 * 8


def test_converges_from_a_wrong_initial_state():
    settings = EstimatorSettings()
    rng = np.random.default_rng(1)
    est = MocapEstimator(settings)
    quiet = EstimatorSettings(accel_noise=1e-6, yaw_accel_noise=1e-6, vertical_accel_noise=1e-6)
    truth = _truth(3.0, quiet, seed=1, v0=(0.3, -0.1, 0.05), w0=0.4)
    errors = []
    for t, x in truth:
        est.add_mocap(t, *_measure(x, settings, rng))
        s = est.state()
        errors.append(
            np.abs([s.v_forward - x[3], s.v_lateral - x[4], s.v_down - x[5], s.yaw_rate - x[7]])
        )
    errors = np.array(errors)
    assert errors[0].max() > 0.1  # started wrong (zero velocity)
    rms = np.sqrt(np.mean(errors[-100:] ** 2, axis=0))
    # Converged: errors at the level the filter itself predicts (3σ), far below the start.
    sigma = np.sqrt(np.diag(est.covariance()))[[3, 4, 5, 7]]
    assert np.all(rms < 3 * sigma), (rms, sigma)
    assert np.all(rms < errors[0].max() / 3)


def test_irregular_and_dropped_samples_still_converge():
    settings = EstimatorSettings()
    rng = np.random.default_rng(2)
    est = MocapEstimator(settings)
    quiet = EstimatorSettings(accel_noise=1e-6, yaw_accel_noise=1e-6, vertical_accel_noise=1e-6)
    kept, errors = 0, []
    for t, x in _truth(4.0, quiet, seed=2, v0=(0.2, 0.05, 0.0), w0=0.2):
        if rng.random() < 0.4:
            continue  # dropped
        jitter = rng.uniform(-0.003, 0.003)
        est.add_mocap(t + jitter, *_measure(x, settings, rng))
        kept += 1
        if t > 3.0:
            s = est.state()
            errors.append([s.v_forward - 0.2, s.yaw_rate - 0.2])
    assert est.counters.accepted == kept
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    sigma = np.sqrt(np.diag(est.covariance()))[[3, 7]]
    assert np.all(rms < 3 * sigma), (rms, sigma)


def test_out_of_order_duplicate_and_nan_samples_are_rejected_and_counted():
    est = MocapEstimator()
    assert est.add_mocap(1.0, np.array([0.0, 0.0, -1.0]), 0.0)
    assert est.add_mocap(1.01, np.array([0.002, 0.0, -1.0]), 0.0)
    before = est.state()
    assert not est.add_mocap(1.005, np.array([5.0, 5.0, 5.0]), 1.0)  # out of order
    assert not est.add_mocap(1.01, np.array([5.0, 5.0, 5.0]), 1.0)  # duplicate stamp
    assert not est.add_mocap(1.02, np.array([np.nan, 0.0, -1.0]), 0.0)
    assert not est.add_mocap(np.inf, np.array([0.0, 0.0, -1.0]), 0.0)
    after = est.state()
    assert np.allclose(before.position_ned, after.position_ned)
    assert est.counters.rejected_out_of_order == 2
    assert est.counters.rejected_non_finite == 2


def test_long_gap_reinitialises():
    est = MocapEstimator(EstimatorSettings(max_gap_s=0.5))
    est.add_mocap(0.0, np.zeros(3), 0.0)
    est.add_mocap(0.01, np.array([0.002, 0, 0]), 0.0)
    est.add_mocap(2.0, np.array([3.0, 0, 0]), 0.0)
    assert est.counters.resets == 1
    assert est.state().v_forward == 0.0  # restarted, no bogus 1.5 m/s velocity


def test_state_before_any_sample_is_an_error():
    with pytest.raises(RuntimeError):
        MocapEstimator().state()


def _transition(x: np.ndarray, dt: float, yaw_rate_cmd: float | None, accel_down: float):
    """The EKF's motion model written out again, independently of the kernels."""
    n, e, d, vf, vl, vd, psi, w = x
    if yaw_rate_cmd is None:
        w_next, dpsi = w, w * dt
    else:
        lam = EstimatorSettings().yaw_damping
        decay = math.exp(-lam * dt)
        w_next = decay * w + (1 - decay) * yaw_rate_cmd
        dpsi = (1 - decay) / lam * w + (dt - (1 - decay) / lam) * yaw_rate_cmd
    c, s = math.cos(psi), math.sin(psi)
    return np.array(
        [
            n + (c * vf - s * vl) * dt,
            e + (s * vf + c * vl) * dt,
            d + vd * dt + 0.5 * accel_down * dt**2,
            vf + w * vl * dt,
            vl - w * vf * dt,
            vd + accel_down * dt,
            psi + dpsi,
            w_next,
        ]
    )


@pytest.mark.parametrize("yaw_rate_cmd", [None, 0.4])
def test_one_sample_matches_filterpy_with_a_finite_difference_jacobian(yaw_rate_cmd):
    """Oracle: filterpy's EKF (predict with F from finite differences of the model above and
    Q written out, then its Joseph-form update) must give the compiled kernels' x and P."""
    from filterpy.kalman import ExtendedKalmanFilter

    settings = EstimatorSettings()
    estimator = MocapEstimator(settings)
    rng = np.random.default_rng(4)
    estimator.add_mocap(0.0, np.array([1.0, 2.0, -1.0]), 0.3)
    x0 = np.array([1.0, 2.0, -1.0, 0.3, -0.1, 0.05, 0.3, 0.2])
    P0 = np.diag(rng.uniform(0.01, 0.2, 8))
    estimator.ekf.x, estimator.ekf.P = x0.copy(), P0.copy()
    dt, thrust, z = 0.01, 9.0, np.array([1.004, 2.001, -0.999, 0.305])
    estimator.add_mocap(dt, z[:3], z[3], yaw_rate_cmd=yaw_rate_cmd, thrust_n=thrust)

    accel_down = settings.gravity_mps2 - thrust / settings.mass_kg
    F = np.empty((8, 8))
    for j in range(8):  # central differences
        h = np.zeros(8)
        h[j] = 1e-6
        F[:, j] = (
            _transition(x0 + h, dt, yaw_rate_cmd, accel_down)
            - _transition(x0 - h, dt, yaw_rate_cmd, accel_down)
        ) / 2e-6
    Q = np.zeros((8, 8))
    blocks = (
        (0, 3, settings.accel_noise),
        (1, 4, settings.accel_noise),
        (2, 5, settings.vertical_accel_noise),
        (6, 7, settings.yaw_accel_noise),
    )
    for pos, vel, q in blocks:
        Q[np.ix_([pos, vel], [pos, vel])] = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    oracle = ExtendedKalmanFilter(dim_x=8, dim_z=4)
    oracle.x = _transition(x0, dt, yaw_rate_cmd, accel_down)
    oracle.P = F @ P0 @ F.T + Q
    oracle.R = np.diag([settings.position_noise_m**2] * 3 + [settings.yaw_noise_rad**2])
    H = np.zeros((4, 8))
    H[0, 0] = H[1, 1] = H[2, 2] = H[3, 6] = 1.0
    oracle.update(z, lambda _x: H, lambda x: H @ x)
    np.testing.assert_allclose(estimator.ekf.x, oracle.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(estimator.ekf.P, oracle.P, rtol=1e-6, atol=1e-12)


def test_covariance_inverse_matches_numpy_and_refuses_an_indefinite_matrix():
    """The Cholesky inverse written out for the 4×4 innovation covariance S."""
    from spherical_vpc_ros.core.ekf_kernels import _inverse_spd

    rng = np.random.default_rng(7)
    for n in (1, 2, 4, 8):
        A = rng.normal(size=(n, n))
        S = A @ A.T + 0.1 * np.eye(n)
        np.testing.assert_allclose(_inverse_spd(S) @ S, np.eye(n), atol=1e-9)
        np.testing.assert_allclose(_inverse_spd(S), np.linalg.inv(S), rtol=1e-9, atol=1e-12)
    indefinite = np.array([[1.0, 2.0], [2.0, 1.0]])
    assert np.isnan(_inverse_spd(indefinite)).all()
    assert np.isnan(_inverse_spd(np.full((3, 3), np.nan))).all()
