"""EKF for the states the controllers need, from mocap position + yaw only (paper §V).

The paper derives separate EKFs for the lateral velocities, the vertical velocity and the
yaw rate; here they are the blocks of one filterpy EKF (:class:`MocapEkf`) so that a mocap
sample costs one update. It is driven by measurement timestamps — never the wall clock.

:class:`MocapEstimator` wraps it and handles irregular intervals (dt from stamps), drops
(just longer dt), duplicates and out-of-order samples (rejected and counted), and gaps
longer than ``max_gap_s`` (re-initialised on the next sample and counted). Bad input never
corrupts the filter: implausible positions, samples stamped ahead of the receive clock and
samples whose innovation fails a χ² gate are rejected and counted; a run of rejections
(the mocap really jumped, or its clock went back) re-initialises the filter; thrust and
yaw-rate inputs outside their physical range are ignored for that step and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from spherical_vpc_ros.core.angles import wrap_scalar
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.core.types import FloatArray
from spherical_vpc_ros.core.vehicle import DEFAULT_GRAVITY_MPS2, DEFAULT_MASS_KG, hover_thrust_n


@dataclass(frozen=True)
class EstimatorSettings:
    """Noise densities and limits (SI units)."""

    position_noise_m: float = 0.002  # mocap position σ
    yaw_noise_rad: float = 0.005  # mocap yaw σ
    accel_noise: float = 0.1  # horizontal acceleration spectral density, (m/s²)²·s
    yaw_accel_noise: float = 0.3  # yaw acceleration spectral density, (rad/s²)²·s
    vertical_accel_noise: float = 0.1  # (m/s²)²·s
    yaw_damping: float = 5.9  # λ, when the yaw-rate command is given
    mass_kg: float = DEFAULT_MASS_KG
    gravity_mps2: float = DEFAULT_GRAVITY_MPS2
    max_gap_s: float = 0.5  # longer gaps re-initialise the filters
    innovation_gate: float = 40.0  # χ² (4 dof) of the mocap innovation; above: an outlier
    rejections_before_reset: int = 25  # consecutive outliers / out-of-order → re-initialise
    max_future_s: float = 0.5  # a stamp this far ahead of the receive clock is rejected
    max_abs_position_m: float = 1e5  # farther from the origin: not a mocap position
    max_thrust_ratio: float = 3.0  # thrust inputs above this × m g are ignored
    max_yaw_rate_input: float = 10.0  # |yaw-rate input| above this (rad/s) is ignored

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
            "innovation_gate",
            "rejections_before_reset",
            "max_future_s",
            "max_abs_position_m",
            "max_thrust_ratio",
            "max_yaw_rate_input",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                from spherical_vpc_ros.core.errors import ConfigError

                raise ConfigError(f"estimator.{name} = {value!r}: allowed > 0")


# State layout of :class:`MocapEkf`.
N, E, D, V_FWD, V_LAT, V_DOWN, YAW, YAW_RATE = range(8)
#: Mocap measures north, east, down and yaw.
_H_MOCAP = np.zeros((4, 8))
_H_MOCAP[0, N] = _H_MOCAP[1, E] = _H_MOCAP[2, D] = _H_MOCAP[3, YAW] = 1.0


def _wrapped_yaw_residual(z: FloatArray, hx: FloatArray) -> FloatArray:
    r = z - hx
    r[3] = wrap_scalar(r[3])
    return r


class MocapEkf:
    """EKF on x = [n, e, d, v_fwd, v_lat, v_down, ψ, ω_z] with position + yaw measurements.

    Horizontal position evolves as ṗ = Rz(ψ)·v_body (nonlinear in ψ); the body velocities
    live in the rotating level frame (v̇_fwd = ω v_lat, v̇_lat = −ω v_fwd). Optional inputs:
    u_ω with ω̇ = −λ ω + λ u_ω (eq. 10) and u_T with v̇_down = g − u_T cosφ cosθ / m (eq. 9,
    z down, with the vertical component of the tilted thrust).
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
        self,
        dt: float,
        yaw_rate_cmd: float | None = None,
        thrust_n: float | None = None,
        *,
        tilt_cosine: float = 1.0,
    ) -> None:
        """Propagate by dt seconds (first order in dt for the body-velocity rotation).

        ``tilt_cosine`` = cos φ cos θ projects the body thrust ``thrust_n`` on the vertical.
        """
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
        accel_down = (
            0.0 if thrust_n is None else s.gravity_mps2 - thrust_n * tilt_cosine / s.mass_kg
        )
        x = f.x.copy()
        x[N] = n + (c * vf - si * vl) * dt
        x[E] = e + (si * vf + c * vl) * dt
        x[D] = d + vd * dt + 0.5 * accel_down * dt**2
        x[V_FWD] = vf + w * vl * dt
        x[V_LAT] = vl - w * vf * dt
        x[V_DOWN] = vd + accel_down * dt
        x[YAW] = wrap_scalar(psi + F[YAW, YAW_RATE] * w + (dt - F[YAW, YAW_RATE]) * commanded)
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

    def innovation_nis(self, position_ned: FloatArray, yaw: float) -> float:
        """Normalised innovation squared yᵀ S⁻¹ y of a mocap sample against the prediction."""
        f = self.filter
        residual = _wrapped_yaw_residual(np.array([*position_ned, yaw]), _H_MOCAP @ f.x)
        S = _H_MOCAP @ f.P @ _H_MOCAP.T + f.R
        return float(residual @ np.linalg.solve(S, residual))

    def is_sane(self, max_abs_position_m: float) -> bool:
        """Finite, with the position inside the plausible range (no divergence)."""
        x = self.filter.x
        return bool(
            np.all(np.isfinite(x))
            and np.all(np.isfinite(self.filter.P))
            and np.max(np.abs(x[[N, E, D]])) <= 2 * max_abs_position_m
        )

    def update(self, position_ned: FloatArray, yaw: float) -> None:
        """Fuse one mocap sample (yaw residual wrapped to (−π, π])."""
        self.filter.update(
            np.array([*position_ned, yaw]),
            lambda _x: _H_MOCAP,
            lambda x: _H_MOCAP @ x,
            residual=_wrapped_yaw_residual,
        )
        self.filter.x[YAW] = wrap_scalar(self.filter.x[YAW])


@dataclass
class EstimatorCounters:
    """Counts for diagnostics."""

    accepted: int = 0
    rejected_out_of_order: int = 0
    rejected_non_finite: int = 0  # NaN/inf, or a position beyond ``max_abs_position_m``
    rejected_future: int = 0  # stamped ahead of the receive clock
    rejected_outliers: int = 0  # failed the innovation gate
    ignored_inputs: int = 0  # thrust / yaw-rate inputs out of range, not fused
    resets: int = 0


class MocapEstimator:
    """Vertical velocity, yaw rate and lateral velocities from mocap position + yaw."""

    def __init__(self, settings: EstimatorSettings | None = None) -> None:
        self.settings = settings or EstimatorSettings()
        self.ekf = MocapEkf(self.settings)
        self.counters = EstimatorCounters()
        self.time_s: float | None = None
        self._attitude = (0.0, 0.0)
        self._rejections_in_a_row = 0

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
        received_s: float | None = None,
    ) -> bool:
        """Fuse a mocap sample stamped ``time_s``; False if it was rejected (and counted).

        ``received_s`` is the receiver's clock when the sample arrived (None: unknown); a
        stamp more than ``max_future_s`` ahead of it is rejected.
        """
        s, c = self.settings, self.counters
        p = np.asarray(position_ned, dtype=np.float64)
        if (
            not (
                p.shape == (3,)
                and np.all(np.isfinite(p))
                and np.all(np.isfinite([time_s, yaw, roll, pitch]))
            )
            or float(np.max(np.abs(p))) > s.max_abs_position_m
        ):
            c.rejected_non_finite += 1
            return False
        if received_s is not None and time_s > received_s + s.max_future_s:
            c.rejected_future += 1
            return False
        if self.time_s is not None and time_s <= self.time_s:
            c.rejected_out_of_order += 1
            return self._rejected_in_a_row(time_s, p, yaw, roll, pitch)
        if self.time_s is None or time_s - self.time_s > s.max_gap_s:
            if self.time_s is not None:
                c.resets += 1
            self.ekf.initialise(p, yaw)
        else:
            yaw_rate_cmd, thrust_n = self._checked_inputs(yaw_rate_cmd, thrust_n)
            previous = (self.ekf.filter.x.copy(), self.ekf.filter.P.copy())
            tilt = math.cos(self._attitude[0]) * math.cos(self._attitude[1])
            self.ekf.predict(time_s - self.time_s, yaw_rate_cmd, thrust_n, tilt_cosine=tilt)
            if not self.ekf.innovation_nis(p, yaw) <= s.innovation_gate:  # NaN fails too
                self.ekf.filter.x, self.ekf.filter.P = previous
                c.rejected_outliers += 1
                return self._rejected_in_a_row(time_s, p, yaw, roll, pitch)
            self.ekf.update(p, yaw)
            if not self.ekf.is_sane(s.max_abs_position_m):
                c.resets += 1
                self.ekf.initialise(p, yaw)
        self._accept(time_s, roll, pitch)
        return True

    def _accept(self, time_s: float, roll: float, pitch: float) -> None:
        self.time_s = time_s
        self._attitude = (roll, pitch)
        self._rejections_in_a_row = 0
        self.counters.accepted += 1

    def _rejected_in_a_row(
        self, time_s: float, p: FloatArray, yaw: float, roll: float, pitch: float
    ) -> bool:
        """After ``rejections_before_reset`` rejections in a row the measurements, not the
        filter, are right (the body jumped, the clock went back): start again from this one."""
        self._rejections_in_a_row += 1
        if self._rejections_in_a_row < self.settings.rejections_before_reset:
            return False
        self.counters.resets += 1
        self.ekf.initialise(p, yaw)
        self._accept(time_s, roll, pitch)
        return True

    def _checked_inputs(
        self, yaw_rate_cmd: float | None, thrust_n: float | None
    ) -> tuple[float | None, float | None]:
        """Drop (and count) model inputs that no real command can have."""
        s = self.settings
        max_thrust = s.max_thrust_ratio * hover_thrust_n(s.mass_kg, s.gravity_mps2)
        if thrust_n is not None and not (0.0 <= thrust_n <= max_thrust):  # NaN fails too
            self.counters.ignored_inputs += 1
            thrust_n = None
        if yaw_rate_cmd is not None and not (abs(yaw_rate_cmd) <= s.max_yaw_rate_input):
            self.counters.ignored_inputs += 1
            yaw_rate_cmd = None
        return yaw_rate_cmd, thrust_n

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
