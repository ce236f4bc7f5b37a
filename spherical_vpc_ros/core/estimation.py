"""EKF for the states the controllers need, from mocap position + yaw only (paper §V).

The paper derives separate EKFs for the lateral velocities, the vertical velocity and the
yaw rate; here they are the blocks of one EKF (:class:`MocapEkf`, compiled kernels in
:mod:`.ekf_kernels`, checked against filterpy's EKF) so that a mocap sample costs one
update. It is driven by measurement timestamps — never the wall clock.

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

from spherical_vpc_ros.core import ekf_kernels
from spherical_vpc_ros.core.ekf_kernels import V_DOWN, V_FWD, V_LAT, YAW, YAW_RATE, D, N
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


class MocapEkf:
    """EKF on x = [n, e, d, v_fwd, v_lat, v_down, ψ, ω_z] with position + yaw measurements.

    Horizontal position evolves as ṗ = Rz(ψ)·v_body (nonlinear in ψ); the body velocities
    live in the rotating level frame (v̇_fwd = ω v_lat, v̇_lat = −ω v_fwd). Optional inputs:
    u_ω with ω̇ = −λ ω + λ u_ω (eq. 10) and u_T with v̇_down = g − u_T cosφ cosθ / m (eq. 9,
    z down, with the vertical component of the tilted thrust). The arithmetic is in the
    compiled kernels of :mod:`.ekf_kernels`.
    """

    def __init__(self, settings: EstimatorSettings) -> None:
        self.settings = settings
        self.x = np.zeros(8)
        self.P = np.eye(8)
        self.R = np.diag([settings.position_noise_m**2] * 3 + [settings.yaw_noise_rad**2])
        self._noise = np.array(
            [settings.accel_noise, settings.vertical_accel_noise, settings.yaw_accel_noise]
        )
        self._z = np.zeros(4)
        ekf_kernels.load_compiled()

    def initialise(self, position_ned: FloatArray, yaw: float) -> None:
        """Start at a measurement with zero velocity and wide velocity uncertainty."""
        s = self.settings
        self.x = np.array([*position_ned, 0.0, 0.0, 0.0, yaw, 0.0])
        self.P = np.diag([s.position_noise_m**2] * 3 + [1.0] * 3 + [s.yaw_noise_rad**2, 1.0])

    def predict_and_fuse(
        self,
        dt: float,
        position_ned: FloatArray,
        yaw: float,
        *,
        yaw_rate_cmd: float | None = None,
        thrust_n: float | None = None,
        tilt_cosine: float = 1.0,
    ) -> int:
        """Propagate by ``dt`` and fuse a sample; an ``ekf_kernels`` outcome.

        ``tilt_cosine`` = cos φ cos θ projects the body thrust ``thrust_n`` on the vertical.
        On OUTLIER the filter is unchanged; on DIVERGED the caller must re-initialise.
        """
        s = self.settings
        accel_down = (
            0.0 if thrust_n is None else s.gravity_mps2 - thrust_n * tilt_cosine / s.mass_kg
        )
        z = self._z
        z[:3] = position_ned
        z[3] = yaw
        outcome, self.x, self.P = ekf_kernels.predict_and_fuse(
            self.x,
            self.P,
            self.R,
            z,
            float(dt),
            math.nan if yaw_rate_cmd is None else float(yaw_rate_cmd),
            float(accel_down),
            s.yaw_damping,
            self._noise,
            s.innovation_gate,
            s.max_abs_position_m,
        )
        return int(outcome)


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

    def add_sample(
        self,
        sample: tuple[float, FloatArray, float, float, float],
        command: tuple[float, ...] | None = None,
        *,
        received_s: float | None = None,
    ) -> bool:
        """:meth:`add_mocap` of a (t, position NED, yaw, roll, pitch) sample, with the last
        autopilot command û = (thrust, yaw rate, …) as model inputs if given."""
        t, position, yaw, roll, pitch = sample
        thrust, yaw_rate = (command[0], command[1]) if command is not None else (None, None)
        return self.add_mocap(
            t,
            position,
            yaw,
            roll=roll,
            pitch=pitch,
            yaw_rate_cmd=yaw_rate,
            thrust_n=thrust,
            received_s=received_s,
        )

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
        north, east, down = p.tolist() if p.shape == (3,) else (math.nan,) * 3
        limit = s.max_abs_position_m
        # Scalar checks (this runs at the mocap rate): NaN and inf fail every comparison.
        if not (
            abs(north) <= limit
            and abs(east) <= limit
            and abs(down) <= limit
            and math.isfinite(time_s)
            and math.isfinite(yaw)
            and math.isfinite(roll)
            and math.isfinite(pitch)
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
            tilt = math.cos(self._attitude[0]) * math.cos(self._attitude[1])
            outcome = self.ekf.predict_and_fuse(
                time_s - self.time_s,
                p,
                yaw,
                yaw_rate_cmd=yaw_rate_cmd,
                thrust_n=thrust_n,
                tilt_cosine=tilt,
            )
            if outcome == ekf_kernels.OUTLIER:  # failed the χ² gate (or NaN): unchanged
                c.rejected_outliers += 1
                return self._rejected_in_a_row(time_s, p, yaw, roll, pitch)
            if outcome == ekf_kernels.DIVERGED:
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
        x = self.ekf.x
        return AircraftState(
            time_s=self.time_s,
            position_ned=x[N : D + 1].copy(),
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
        return self.ekf.P.copy()
