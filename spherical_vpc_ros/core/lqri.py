"""LQRI lateral-velocity controllers on the decoupled model (12)–(13), paper §II-C / §V.

Each horizontal axis is v̇ = b·u with b = −T/m for pitch → forward speed (eq. 12, pitch up
decelerates) and b = +T/m for roll → lateral speed (roll right accelerates right, FRD).
Integral action augments the state with z = ∫(v − v_ref) dt; gains come from the discrete
LQR (scipy's DARE) of the zero-order-hold augmented model at the controller's sample time:

    ξ = [v − v_ref, z],  ξ⁺ = A ξ + B u,  A = [[1, 0], [Ts, 1]],  B = [b Ts, b Ts²/2].

Anti-windup: the integrator is frozen while the command saturates in the direction that
would deepen the saturation (conditional integration).

Reference feed-forward (two degrees of freedom): a new speed reference is not handed to
the feedback as a step. A first-order reference model (time constant
``reference_time_constant_s``, its change per sample limited to what
``feedforward_tilt_fraction`` of the tilt limit can accelerate) moves towards it; the
feedback regulates the speed about the model's, and the model's acceleration a is commanded
at once as the tilt u = a / b. The feedback gains — and so what velocity-estimate noise does
to the attitude in steady flight — are unchanged; a reference change (a stop, backing off) is
flown at up to that acceleration instead of at the feedback's pace (≈ 1.2 m/s² for a 0.4 m/s
step at the default weights). ``reference_time_constant_s`` = 0 turns it off.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.core.types import FloatArray
from spherical_vpc_ros.core.vehicle import DEFAULT_GRAVITY_MPS2, DEFAULT_MASS_KG


@dataclass(frozen=True)
class LqriSettings:
    """Weights and limits of one axis."""

    q_velocity: float = 4.0  # weight on (v − v_ref)², (s/m)²
    q_integral: float = 2.0  # weight on z², 1/m²
    r_command: float = 20.0  # weight on u², 1/rad²
    # the simulated vehicle's own limit: an escape may use all of it (the campaigns'
    # unavoidable verdict assumes it can)
    max_tilt_rad: float = math.radians(25.0)
    sample_time_s: float = 0.04
    reference_time_constant_s: float = 0.03  # reference model; 0: the reference as a step
    feedforward_tilt_fraction: float = 0.8  # of max_tilt_rad, for the model's acceleration

    def __post_init__(self) -> None:
        for name in ("q_velocity", "q_integral", "r_command", "max_tilt_rad", "sample_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"lqri.{name} = {value!r}: allowed > 0")
        tau = self.reference_time_constant_s
        if not (math.isfinite(tau) and tau >= 0):
            raise ConfigError(f"lqri.reference_time_constant_s = {tau!r}: allowed >= 0")
        fraction = self.feedforward_tilt_fraction
        if not (math.isfinite(fraction) and 0 < fraction <= 1):
            raise ConfigError(f"lqri.feedforward_tilt_fraction = {fraction!r}: allowed (0, 1]")


def augmented_model(input_gain: float, sample_time_s: float) -> tuple[FloatArray, FloatArray]:
    """ZOH discretisation of d/dt [v − v_ref, z] = [[0, 0], [1, 0]] ξ + [b, 0] u."""
    Ts, b = sample_time_s, input_gain
    A = np.array([[1.0, 0.0], [Ts, 1.0]])
    B = np.array([[b * Ts], [b * Ts**2 / 2.0]])
    return A, B


def lqri_gain(input_gain: float, settings: LqriSettings) -> FloatArray:
    """Discrete LQR gain K (1×2) so that u = −K ξ (a new array each call)."""
    return _cached_gain(input_gain, settings).copy()


@functools.lru_cache(maxsize=64)
def _cached_gain(input_gain: float, settings: LqriSettings) -> FloatArray:
    """The DARE solution is the same for the same settings: solve it once (≈ 0.4 ms)."""
    A, B = augmented_model(input_gain, settings.sample_time_s)
    Q = np.diag([settings.q_velocity, settings.q_integral])
    R = np.array([[settings.r_command]])
    X = solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)


def _sign(value: float) -> float:
    return (value > 0) - (value < 0)


class LqriAxis:
    """One lateral axis: velocity reference → tilt command (rad)."""

    def __init__(self, input_gain: float, settings: LqriSettings) -> None:
        self.settings = settings
        self.input_gain = input_gain
        self.gain = lqri_gain(input_gain, settings)
        self._k_error, self._k_integral = (float(k) for k in self.gain[0])
        self.integral = 0.0
        self.saturated = False
        self.model_velocity: float | None = None  # the reference model's speed (m/s)

    def reset(self) -> None:
        """Zero the integrator; the reference model starts again at the next reference."""
        self.integral = 0.0
        self.model_velocity = None

    def _reference_model(self, reference: float) -> tuple[float, float]:
        """(speed the feedback regulates about now, feed-forward tilt for this sample). The
        model starts at the first reference (first sample, after a reset), as the plain
        LQRI would: a speed estimate just started is not trusted to shape anything."""
        s = self.settings
        if s.reference_time_constant_s == 0.0:
            return reference, 0.0
        current = reference if self.model_velocity is None else self.model_velocity
        Ts = s.sample_time_s
        step = (reference - current) * (1.0 - math.exp(-Ts / s.reference_time_constant_s))
        largest = s.feedforward_tilt_fraction * s.max_tilt_rad * abs(self.input_gain) * Ts
        step = min(max(step, -largest), largest)
        self.model_velocity = current + step
        return current, step / Ts / self.input_gain  # v̇ = b u  →  u = a / b

    def step(self, velocity: float, reference: float) -> float:
        """Tilt command for this sample; then integrate the error (unless winding up)."""
        target, feed_forward = self._reference_model(reference)
        error = velocity - target
        raw = feed_forward - (self._k_error * error + self._k_integral * self.integral)
        limit = self.settings.max_tilt_rad
        command = min(max(raw, -limit), limit)
        self.saturated = command != raw
        # d(raw)/dz = −K[1]; integrating the error moves raw by −K[1]·error·Ts.
        deepening = self.saturated and _sign(-self._k_integral * error) == _sign(raw)
        if not deepening:
            self.integral += error * self.settings.sample_time_s
        return command


class LateralController:
    """Forward (pitch) and lateral (roll) LQRIs, with hover-linearisation feed-forward."""

    def __init__(
        self,
        settings: LqriSettings | None = None,
        *,
        mass_kg: float = DEFAULT_MASS_KG,
        gravity_mps2: float = DEFAULT_GRAVITY_MPS2,
    ) -> None:
        self.settings = settings or LqriSettings()
        thrust_over_mass = gravity_mps2  # linearised about hover, T = m g
        self.forward = LqriAxis(-thrust_over_mass, self.settings)
        self.lateral = LqriAxis(+thrust_over_mass, self.settings)
        self.mass_kg, self.gravity = mass_kg, gravity_mps2

    def step(
        self,
        v_forward: float,
        v_lateral: float,
        forward_ref: float,
        lateral_ref: float,
    ) -> tuple[float, float]:
        """(pitch, roll) commands in rad (FRD: pitch up positive, roll right positive)."""
        return (
            self.forward.step(v_forward, forward_ref),
            self.lateral.step(v_lateral, lateral_ref),
        )


def tilt_compensated_thrust(
    thrust_n: float, roll: float, pitch: float, max_factor: float = 1.3
) -> float:
    """Feed-forward of §II-C: keep the vertical thrust component at u_T while tilted."""
    factor = 1.0 / max(math.cos(roll) * math.cos(pitch), 1.0 / max_factor)
    return thrust_n * factor


@dataclass(frozen=True)
class AutopilotCommand:
    """û = [u_T, u_ω, u_θ, u_φ] for the autopilot, and how it was made."""

    thrust_n: float
    yaw_rate_frd: float
    pitch: float
    roll: float
    held: bool = False  # inputs stale or not finite: level hover
    clamped: int = 0  # limits applied (yaw rate, thrust)


def autopilot_command(
    controller: LateralController,
    time_s: float,
    setpoint: tuple[float, float, float],
    state: AircraftState | None,
    thrust: tuple[float, float] | None,
    *,
    hover_thrust_n: float,
    max_thrust_n: float,
    max_yaw_rate: float,
    input_timeout_s: float,
) -> AutopilotCommand:
    """One ``lateral_controller`` step: the VPC setpoint (forward m/s, lateral m/s FRD, yaw
    rate rad/s FRD) at ``time_s`` with the latest state and (stamp, thrust N) → û.

    Stale or missing inputs (older than ``input_timeout_s``) or a non-finite setpoint give the
    level hover; the yaw rate and the tilt-compensated thrust are clamped to their limits.
    """
    forward, lateral_frd, yaw_rate_frd = setpoint
    if (
        state is None
        or thrust is None
        or abs(time_s - state.time_s) > input_timeout_s
        or abs(time_s - thrust[0]) > input_timeout_s
        or not all(math.isfinite(v) for v in setpoint)
    ):
        return AutopilotCommand(hover_thrust_n, 0.0, 0.0, 0.0, held=True)
    clamped = 0
    if abs(yaw_rate_frd) > max_yaw_rate:
        clamped += 1
        yaw_rate_frd = max(-max_yaw_rate, min(max_yaw_rate, yaw_rate_frd))
    pitch, roll = controller.step(state.v_forward, state.v_lateral, forward, lateral_frd)
    total = tilt_compensated_thrust(thrust[1], state.roll, state.pitch)
    if total > max_thrust_n:
        clamped += 1
        total = max_thrust_n
    if not all(math.isfinite(v) for v in (total, pitch, roll)):  # defensive
        return AutopilotCommand(hover_thrust_n, 0.0, 0.0, 0.0, held=True, clamped=clamped)
    return AutopilotCommand(total, yaw_rate_frd, pitch, roll, clamped=clamped)
