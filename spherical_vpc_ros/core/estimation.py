"""EKF for the states the controllers need, from mocap position + yaw only (paper §V).

The paper derives separate EKFs for the lateral velocities, the vertical velocity and the
yaw rate; here they are the blocks of one filterpy EKF (:class:`MocapEkf`) so that a mocap
sample costs one update. It is driven by measurement timestamps — never the wall clock.

:class:`MocapEstimator` wraps it and handles irregular intervals (dt from stamps), drops
(just longer dt), duplicates and out-of-order samples (rejected and counted), and gaps
longer than ``max_gap_s`` (re-initialised on the next sample and counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.core.types import FloatArray


@dataclass(frozen=True)
class EstimatorSettings:
    """Noise densities and limits (SI units)."""

    position_noise_m: float = 0.002  # mocap position σ
    yaw_noise_rad: float = 0.005  # mocap yaw σ
    accel_noise: float = 0.1  # horizontal acceleration spectral density, (m/s²)²·s
    yaw_accel_noise: float = 0.3  # yaw acceleration spectral density, (rad/s²)²·s
    vertical_accel_noise: float = 0.1  # (m/s²)²·s
    yaw_damping: float = 5.9  # λ, when the yaw-rate command is given
    mass_kg: float = 0.71
    gravity_mps2: float = 9.81
    max_gap_s: float = 0.5  # longer gaps re-initialise the filters

    def __post_init__(self) -> None:
        for name in (
            "position_noise_m",
            "yaw_noise_rad",
            "accel_noise",
            "yaw_accel_noise",
            "vertical_accel_noise",
            "yaw_damping",
            "mass_kg",
            "gravity_mps2",
            "max_gap_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                from spherical_vpc_ros.core.errors import ConfigError

                raise ConfigError(f"estimator.{name} = {value!r}: allowed > 0")


def _wrap(angle: float) -> float:
    """Scalar wrap to (−π, π] (hot path; same convention as :func:`wrap_to_pi`)."""
    return math.atan2(math.sin(angle), math.cos(angle))


def _white_accel_q(dt: float, q: float) -> FloatArray:
    """Discrete process noise of a constant-velocity axis driven by white acceleration."""
    return q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])


# State layout of :class:`MocapEkf`.
N, E, D, V_FWD, V_LAT, V_DOWN, YAW, YAW_RATE = range(8)
#: Mocap measures north, east, down and yaw.
_H_MOCAP = np.zeros((4, 8))
_H_MOCAP[0, N] = _H_MOCAP[1, E] = _H_MOCAP[2, D] = _H_MOCAP[3, YAW] = 1.0


def _wrapped_yaw_residual(z: FloatArray, hx: FloatArray) -> FloatArray:
    r = z - hx
    r[3] = _wrap(r[3])
    return r


class MocapEkf:
    """EKF on x = [n, e, d, v_fwd, v_lat, v_down, ψ, ω_z] with position + yaw measurements.

    Horizontal position evolves as ṗ = Rz(ψ)·v_body (nonlinear in ψ); the body velocities
    live in the rotating level frame (v̇_fwd = ω v_lat, v̇_lat = −ω v_fwd). Optional inputs:
    u_ω with ω̇ = −λ ω + λ u_ω (eq. 10) and u_T with v̇_down = g − u_T/m (eq. 9, z down).
    """

    def __init__(self, settings: EstimatorSettings) -> None:
        self.settings = settings
        self.filter = ExtendedKalmanFilter(dim_x=8, dim_z=4)
        self.filter.R = np.diag([settings.position_noise_m**2] * 3 + [settings.yaw_noise_rad**2])

    def initialise(self, position_ned: FloatArray, yaw: float) -> None:
        """Start at a measurement with zero velocity and wide velocity uncertainty."""
        s = self.settings
        self.filter.x = np.array([*position_ned, 0.0, 0.0, 0.0, yaw, 0.0])
        self.filter.P = np.diag(
            [s.position_noise_m**2] * 3 + [1.0] * 3 + [s.yaw_noise_rad**2, 1.0]
        )

    def predict(
        self, dt: float, yaw_rate_cmd: float | None = None, thrust_n: float | None = None
    ) -> None:
        """Propagate by dt seconds (first order in dt for the body-velocity rotation)."""
        f, s = self.filter, self.settings
        n, e, d, vf, vl, vd, psi, w = f.x
        c, si = math.cos(psi), math.sin(psi)
        F = np.eye(8)
        F[N, V_FWD], F[N, V_LAT], F[N, YAW] = c * dt, -si * dt, (-si * vf - c * vl) * dt
        F[E, V_FWD], F[E, V_LAT], F[E, YAW] = si * dt, c * dt, (c * vf - si * vl) * dt
        F[D, V_DOWN] = dt
        if yaw_rate_cmd is None:
            F[YAW, YAW_RATE] = dt
            w_next, commanded = w, 0.0
        else:  # eq. (10) discretised exactly
            decay = math.exp(-s.yaw_damping * dt)
            w_next, commanded = decay * w + (1 - decay) * yaw_rate_cmd, yaw_rate_cmd
            F[YAW_RATE, YAW_RATE] = decay
            F[YAW, YAW_RATE] = (1 - decay) / s.yaw_damping
        F[V_FWD, V_LAT], F[V_LAT, V_FWD] = w * dt, -w * dt
        F[V_FWD, YAW_RATE], F[V_LAT, YAW_RATE] = vl * dt, -vf * dt
        accel_down = 0.0 if thrust_n is None else s.gravity_mps2 - thrust_n / s.mass_kg
        x = f.x.copy()
        x[N] = n + (c * vf - si * vl) * dt
        x[E] = e + (si * vf + c * vl) * dt
        x[D] = d + vd * dt + 0.5 * accel_down * dt**2
        x[V_FWD] = vf + w * vl * dt
        x[V_LAT] = vl - w * vf * dt
        x[V_DOWN] = vd + accel_down * dt
        x[YAW] = _wrap(psi + F[YAW, YAW_RATE] * w + (dt - F[YAW, YAW_RATE]) * commanded)
        x[YAW_RATE] = w_next
        # White acceleration on the three axes (its effect on position taken as isotropic)
        # and on the yaw rate.
        q3, q2, q1 = dt**3 / 3, dt**2 / 2, dt
        Q = np.zeros((8, 8))
        for pos, vel, q in (
            (N, V_FWD, s.accel_noise),
            (E, V_LAT, s.accel_noise),
            (D, V_DOWN, s.vertical_accel_noise),
            (YAW, YAW_RATE, s.yaw_accel_noise),
        ):
            Q[pos, pos], Q[vel, vel] = q * q3, q * q1
            Q[pos, vel] = Q[vel, pos] = q * q2
        f.x = x
        f.P = F @ f.P @ F.T + Q

    def update(self, position_ned: FloatArray, yaw: float) -> None:
        """Fuse one mocap sample (yaw residual wrapped to (−π, π])."""
        self.filter.update(
            np.array([*position_ned, yaw]),
            lambda _x: _H_MOCAP,
            lambda x: _H_MOCAP @ x,
            residual=_wrapped_yaw_residual,
        )
        self.filter.x[YAW] = _wrap(self.filter.x[YAW])


@dataclass
class EstimatorCounters:
    """Counts for diagnostics."""

    accepted: int = 0
    rejected_out_of_order: int = 0
    rejected_non_finite: int = 0
    resets: int = 0


class MocapEstimator:
    """Vertical velocity, yaw rate and lateral velocities from mocap position + yaw."""

    def __init__(self, settings: EstimatorSettings | None = None) -> None:
        self.settings = settings or EstimatorSettings()
        self.ekf = MocapEkf(self.settings)
        self.counters = EstimatorCounters()
        self.time_s: float | None = None
        self._attitude = (0.0, 0.0)

    @property
    def initialised(self) -> bool:
        """True once a first valid sample has been fused."""
        return self.time_s is not None

    def add_mocap(
        self,
        time_s: float,
        position_ned: FloatArray,
        yaw: float,
        *,
        roll: float = 0.0,
        pitch: float = 0.0,
        yaw_rate_cmd: float | None = None,
        thrust_n: float | None = None,
    ) -> bool:
        """Fuse a mocap sample stamped ``time_s``; False if it was rejected (and counted)."""
        p = np.asarray(position_ned, dtype=np.float64)
        if not (
            np.all(np.isfinite(p))
            and p.shape == (3,)
            and np.all(np.isfinite([time_s, yaw, roll, pitch]))
        ):
            self.counters.rejected_non_finite += 1
            return False
        if self.time_s is not None and time_s <= self.time_s:
            self.counters.rejected_out_of_order += 1
            return False
        if self.time_s is None or time_s - self.time_s > self.settings.max_gap_s:
            if self.time_s is not None:
                self.counters.resets += 1
            self.ekf.initialise(p, yaw)
        else:
            self.ekf.predict(time_s - self.time_s, yaw_rate_cmd, thrust_n)
            self.ekf.update(p, yaw)
        self.time_s = time_s
        self._attitude = (roll, pitch)
        self.counters.accepted += 1
        return True

    def state(self) -> AircraftState:
        """The latest estimate as an :class:`AircraftState` (at the last sample's time)."""
        if self.time_s is None:
            raise RuntimeError("no mocap sample has been fused yet")
        x = self.ekf.filter.x
        return AircraftState(
            time_s=self.time_s,
            position_ned=x[[N, E, D]].copy(),
            yaw=float(x[YAW]),
            roll=self._attitude[0],
            pitch=self._attitude[1],
            v_forward=float(x[V_FWD]),
            v_lateral=float(x[V_LAT]),
            v_down=float(x[V_DOWN]),
            yaw_rate=float(x[YAW_RATE]),
        )

    def covariance(self) -> FloatArray:
        """8×8 covariance of [n, e, d, v_fwd, v_lat, v_down, ψ, ω_z]."""
        return self.ekf.filter.P.copy()
