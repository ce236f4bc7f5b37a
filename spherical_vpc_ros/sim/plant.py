"""The simulated quadrotor: translational and yaw dynamics (eqs. 9–13), attitude lag, wind.

Integrated in world NED with a fixed step finer than the controller's: Euler velocities,
trapezoidal positions and the exact yaw-rate decay at 2 ms are well converged for these
smooth dynamics (the tests check against a 10× finer step). Body FRD: pitch θ up positive,
roll φ right wing down positive; the specific thrust in the level frame is
(T/m)(−sin θ cos φ, sin φ, −cos θ cos φ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from spherical_vpc_ros.core.types import FloatArray
from spherical_vpc_ros.core.vehicle import DEFAULT_GRAVITY_MPS2, DEFAULT_MASS_KG


@dataclass(frozen=True)
class PlantParameters:
    """Physical constants of the simulated aircraft."""

    mass_kg: float = DEFAULT_MASS_KG
    gravity_mps2: float = DEFAULT_GRAVITY_MPS2
    yaw_damping: float = 5.9  # λ (eq. 10)
    attitude_time_constant_s: float = 0.08  # first-order roll/pitch response
    max_tilt_rad: float = math.radians(25.0)


@dataclass
class PlantState:
    """True state (world NED)."""

    position: FloatArray = field(default_factory=lambda: np.zeros(3))
    velocity: FloatArray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    yaw_rate: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    def copy(self) -> PlantState:
        """Deep copy."""
        return PlantState(
            self.position.copy(),
            self.velocity.copy(),
            self.yaw,
            self.yaw_rate,
            self.roll,
            self.pitch,
        )

    def level_velocity(self) -> FloatArray:
        """(v_forward, v_lateral, v_down) in the yaw-only level frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        vn, ve, vd = self.velocity
        return np.array([c * vn + s * ve, -s * vn + c * ve, vd])


@dataclass(frozen=True)
class PlantCommand:
    """û = [u_T, u_ω, u_θ, u_φ] (N, rad/s, rad, rad)."""

    thrust_n: float
    yaw_rate: float
    pitch: float
    roll: float


class QuadrotorPlant:
    """Integrates the aircraft under a held command."""

    def __init__(
        self,
        params: PlantParameters,
        state: PlantState,
        *,
        step_s: float = 0.002,
    ) -> None:
        self.params = params
        self.state = state
        self.step_s = step_s

    def advance(
        self, command: PlantCommand, duration_s: float, wind_ned: FloatArray, drag_per_s: float
    ) -> None:
        """Hold ``command`` for ``duration_s`` seconds (integer number of internal steps)."""
        p, s = self.params, self.state
        n = max(1, round(duration_s / self.step_s))
        h = duration_s / n
        tilt = p.max_tilt_rad
        pitch_cmd = float(np.clip(command.pitch, -tilt, tilt))
        roll_cmd = float(np.clip(command.roll, -tilt, tilt))
        alpha = 1.0 - math.exp(-h / p.attitude_time_constant_s)
        yaw_decay = math.exp(-p.yaw_damping * h)
        thrust_over_mass = command.thrust_n / p.mass_kg
        wn, we, wd = (float(v) for v in wind_ned)
        pn, pe, pd = (float(v) for v in s.position)
        vn, ve, vd = (float(v) for v in s.velocity)
        for _ in range(n):  # scalar arithmetic: this loop is the simulator's hot path
            s.pitch += alpha * (pitch_cmd - s.pitch)
            s.roll += alpha * (roll_cmd - s.roll)
            # Exact update of ω̇ = −λω + λu over h, then ψ by the trapezoid.
            w_next = yaw_decay * s.yaw_rate + (1 - yaw_decay) * command.yaw_rate
            s.yaw += 0.5 * (s.yaw_rate + w_next) * h
            s.yaw_rate = w_next
            cos_roll = math.cos(s.roll)
            a_fwd = -thrust_over_mass * math.sin(s.pitch) * cos_roll
            a_lat = thrust_over_mass * math.sin(s.roll)
            a_down = p.gravity_mps2 - thrust_over_mass * math.cos(s.pitch) * cos_roll
            c, sn = math.cos(s.yaw), math.sin(s.yaw)
            vn_new = vn + h * (c * a_fwd - sn * a_lat - drag_per_s * (vn - wn))
            ve_new = ve + h * (sn * a_fwd + c * a_lat - drag_per_s * (ve - we))
            vd_new = vd + h * (a_down - drag_per_s * (vd - wd))
            # Trapezoidal position update (second order).
            pn += 0.5 * h * (vn + vn_new)
            pe += 0.5 * h * (ve + ve_new)
            pd += 0.5 * h * (vd + vd_new)
            vn, ve, vd = vn_new, ve_new, vd_new
        s.position = np.array([pn, pe, pd])
        s.velocity = np.array([vn, ve, vd])
        s.yaw = math.atan2(math.sin(s.yaw), math.cos(s.yaw))
