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
from numba import njit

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
        self._constants = (
            float(params.gravity_mps2),
            float(params.yaw_damping),
            float(params.attitude_time_constant_s),
        )
        # Compile or load the integrator now, not inside the first step.
        _integrate((0.0,) * 10, (0.0,) * 4, (0.0,) * 4, (1.0,) * 3, 0, step_s)

    def advance(
        self, command: PlantCommand, duration_s: float, wind_ned: FloatArray, drag_per_s: float
    ) -> None:
        """Hold ``command`` for ``duration_s`` seconds (integer number of internal steps)."""
        p, s = self.params, self.state
        n = max(1, round(duration_s / self.step_s))
        tilt = p.max_tilt_rad
        # Plain floats only: the compiled kernel is typed for tuples of float64.
        state = (
            *s.position.tolist(),
            *s.velocity.tolist(),
            float(s.yaw),
            float(s.yaw_rate),
            float(s.roll),
            float(s.pitch),
        )
        command_in = (
            float(command.thrust_n) / p.mass_kg,
            float(command.yaw_rate),
            min(max(float(command.pitch), -tilt), tilt),
            min(max(float(command.roll), -tilt), tilt),
        )
        air = (*np.asarray(wind_ned, dtype=np.float64).tolist(), float(drag_per_s))
        x = _integrate(state, command_in, air, self._constants, n, float(duration_s) / n)
        s.position = np.array(x[:3])
        s.velocity = np.array(x[3:6])
        s.yaw, s.yaw_rate, s.roll, s.pitch = x[6:]


@njit(cache=True)
def _integrate(
    state: tuple[float, ...],
    command: tuple[float, float, float, float],
    air: tuple[float, float, float, float],
    constants: tuple[float, float, float],
    n: int,
    h: float,
) -> tuple[float, ...]:
    """``n`` steps of ``h`` seconds (compiled: the simulator's hot path).

    state = (p_n, p_e, p_d, v_n, v_e, v_d, ψ, ω, φ, θ); command = (u_T/m, u_ω, θ_cmd, φ_cmd)
    already clipped to the tilt limit; air = (wind n, e, d, drag 1/s); constants = (g, λ,
    attitude time constant). Returns the new state with ψ wrapped to (−π, π].
    """
    pn, pe, pd, vn, ve, vd, yaw, yaw_rate, roll, pitch = state
    thrust_over_mass, yaw_rate_cmd, pitch_cmd, roll_cmd = command
    wn, we, wd, drag_per_s = air
    gravity, yaw_damping, attitude_time_constant = constants
    alpha = 1.0 - math.exp(-h / attitude_time_constant)
    yaw_decay = math.exp(-yaw_damping * h)
    for _ in range(n):
        pitch += alpha * (pitch_cmd - pitch)
        roll += alpha * (roll_cmd - roll)
        # Exact update of ω̇ = −λω + λu over h, then ψ by the trapezoid.
        w_next = yaw_decay * yaw_rate + (1 - yaw_decay) * yaw_rate_cmd
        yaw += 0.5 * (yaw_rate + w_next) * h
        yaw_rate = w_next
        cos_roll = math.cos(roll)
        a_fwd = -thrust_over_mass * math.sin(pitch) * cos_roll
        a_lat = thrust_over_mass * math.sin(roll)
        a_down = gravity - thrust_over_mass * math.cos(pitch) * cos_roll
        c, sn = math.cos(yaw), math.sin(yaw)
        vn_new = vn + h * (c * a_fwd - sn * a_lat - drag_per_s * (vn - wn))
        ve_new = ve + h * (sn * a_fwd + c * a_lat - drag_per_s * (ve - we))
        vd_new = vd + h * (a_down - drag_per_s * (vd - wd))
        # Trapezoidal position update (second order).
        pn += 0.5 * h * (vn + vn_new)
        pe += 0.5 * h * (ve + ve_new)
        pd += 0.5 * h * (vd + vd_new)
        vn, ve, vd = vn_new, ve_new, vd_new
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return pn, pe, pd, vn, ve, vd, yaw, yaw_rate, roll, pitch
