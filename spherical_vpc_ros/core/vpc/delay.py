"""Image-delay compensation: a feature seen at the image time, predicted to the control time.

A feature reaches the controller ``d`` seconds after its image was taken (exposure,
transport, detection). Taken as current, the VPC closes its loop on a line of sight that is
``d`` old, and while the aircraft turns that is wrong by ω_z·d in γ — the paper names image
delay as the cause of the oscillation it saw. Here the feature is carried forward over
``d`` with the process model itself, eqs. (9)–(11) and (16)–(17): from the aircraft's state
at the image time (the recorded estimate), under the commands the avoider issued since
(zero-order hold, as the aircraft received them): the aircraft part solved exactly, the
features integrated with RK4 along it. The yaw part of the
prediction (γ̇ ∋ −ω_z) needs no range and is exact up to the estimate; the translation
part uses the fixed r* like the VPC, so its error is the model error of (16)–(17).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from spherical_vpc_ros.core.angles import wrap_scalar
from spherical_vpc_ros.core.sphere import reduced_feature_rates
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vpc.settings import ModelSettings

#: Longest RK4 step of the feature prediction (s): commands change no faster than Ts.
MAX_STEP_S = 0.04


@dataclass(frozen=True)
class _Sample:
    """What the aircraft did from ``time_s`` on: its estimate then and the command sent."""

    time_s: float
    x: tuple[float, float, float]  # ψ, v_z of the estimate; ω_z of the model (eq. 10)
    forward_speed: float
    command: tuple[float, float]  # u_T (N), u_ω (rad/s, FRD)


class DelayCompensator:
    """Records each control step; predicts delayed features to the current step."""

    def __init__(
        self, model: ModelSettings, horizon_s: float, yaw_rate_observer_s: float = math.inf
    ) -> None:
        self.model = model
        self.horizon_s = horizon_s
        self.yaw_rate_observer_s = yaw_rate_observer_s
        self._yaw_rate_offset = 0.0  # estimate − model, low-passed (see yaw_rate)
        self._samples: deque[_Sample] = deque()
        self.predicted = 0  # features carried forward
        self.too_old = 0  # features older than the recorded history: not predicted

    def record(self, state: AircraftState, thrust_n: float, yaw_rate_cmd: float) -> None:
        """The step at ``state.time_s``: the estimate used and the command issued."""
        if self._samples and state.time_s <= self._samples[-1].time_s:
            self._samples.clear()  # time went back (a replay, a reset): start again
            self._yaw_rate_offset = 0.0
        model, self._yaw_rate_offset = self._yaw_rate_parts(state)
        x = (state.yaw, state.v_down, model)
        self._samples.append(_Sample(state.time_s, x, state.v_forward, (thrust_n, yaw_rate_cmd)))
        while self._samples and self._samples[0].time_s < state.time_s - self.horizon_s:
            self._samples.popleft()

    def yaw_rate(self, state: AircraftState) -> float:
        """ω_z at ``state.time_s`` for the VPC's initial state — the state part of a Smith
        predictor, a complementary filter: eq. (10) run on the commands issued (what the
        feature prediction uses) plus the estimate's offset from it, low-passed with time
        constant τ = ``yaw_rate_observer_s`` (τ = 0: the estimate as it is; τ = ∞: the
        model alone). The estimate's ω_z carries the mocap yaw noise differentiated
        (σ ≈ 0.04 rad/s at 3 mrad) and, as the initial state, would move every solve's
        command; an offset that lasts (another yaw damping, a yaw disturbance) still
        comes through in full within ≈ 3τ."""
        if self.yaw_rate_observer_s <= 0.0:
            return state.yaw_rate
        model, offset = self._yaw_rate_parts(state)
        return model + offset

    def _yaw_rate_parts(self, state: AircraftState) -> tuple[float, float]:
        """(eq. 10's ω_z at ``state.time_s``, the low-passed offset of the estimate from it
        after this step). The model's ω_z carries the last step's under the command issued
        then; the estimate only starts it (first record, or after a reset): eq. 10 forgets
        the start within ≈ 3/λ. Through ∫ω dt over the delay, the estimate's noise would
        add ≈ 0.1 s × that noise to every predicted γ, so the prediction uses the model."""
        if not self._samples:
            return state.yaw_rate, 0.0
        last = self._samples[-1]
        span = max(state.time_s - last.time_s, 0.0)
        model = aircraft_after(last.x, last.command, span, self.model)[2]
        tau = self.yaw_rate_observer_s
        gain = 1.0 if tau <= 0.0 else 1.0 - math.exp(-span / tau)
        offset = self._yaw_rate_offset + gain * (state.yaw_rate - model - self._yaw_rate_offset)
        return model, offset

    def predict(self, feature: FeatureMeasurement, now_s: float) -> FeatureMeasurement:
        """``feature`` carried from its image time to ``now_s`` (stamped ``now_s``).

        A feature from the future or of now is returned as it is; one older than the
        recorded history too (counted in ``too_old``)."""
        delay = now_s - feature.time_s
        samples = list(self._samples)
        if delay <= 1e-9:
            return feature
        if not samples or samples[0].time_s > feature.time_s + 1e-9:
            self.too_old += 1
            return feature
        times = [s.time_s for s in samples]
        k = bisect.bisect_right(times, feature.time_s + 1e-9) - 1  # the step in force then
        first = samples[k]  # its aircraft state, carried to the image time
        at_image = aircraft_after(
            first.x, first.command, feature.time_s - first.time_s, self.model
        )
        x = np.array([*at_image, feature.sigma, feature.gamma])
        t = feature.time_s
        for j in range(k, len(samples)):
            end = samples[j + 1].time_s if j + 1 < len(samples) else now_s
            x = self._integrate(x, samples[j], t, min(end, now_s))
            t = min(end, now_s)
            if t >= now_s:
                break
        self.predicted += 1
        return replace(
            feature, time_s=now_s, sigma=float(x[3]), gamma=float(wrap_scalar(float(x[4])))
        )

    def _integrate(self, x: np.ndarray, sample: _Sample, start: float, end: float) -> np.ndarray:
        """Eqs. (9)–(11) and (16)–(17) under ``sample``'s command from ``start`` to ``end``:
        the aircraft part exact (:func:`aircraft_after`), the features following (16)–(17)
        along it, integrated with classical RK4 (one step per ``MAX_STEP_S``)."""
        span = end - start
        if span <= 0.0:
            return x
        m = self.model
        aircraft = (float(x[0]), float(x[1]), float(x[2]))

        def rates(t: float, features: np.ndarray) -> np.ndarray:
            _, v_z, omega_z = aircraft_after(aircraft, sample.command, t, m)
            return reduced_feature_rates(
                float(features[0]),
                float(features[1]),
                v_x=sample.forward_speed,
                v_z=v_z,
                omega_z=omega_z,
                range_m=m.reference_range_m,
            )

        steps = max(1, math.ceil(span / MAX_STEP_S - 1e-9))
        h = span / steps
        features = x[3:5].astype(float)
        for k in range(steps):
            t = k * h
            k1 = rates(t, features)
            k2 = rates(t + h / 2, features + h / 2 * k1)
            k3 = rates(t + h / 2, features + h / 2 * k2)
            k4 = rates(t + h, features + h * k3)
            features = features + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return np.array([*aircraft_after(aircraft, sample.command, span, m), *features])


def aircraft_after(
    x: tuple[float, float, float] | np.ndarray,
    command: tuple[float, float],
    span: float,
    model: ModelSettings,
) -> tuple[float, float, float]:
    """(ψ, v_z, ω_z) ``span`` seconds after ``x`` under a held ``command`` (u_T, u_ω),
    exact: ω_z(t) = u_ω + (ω_0 − u_ω)e^{−λt} (eq. 10), ψ its integral, v_z(t) = v_0 +
    (g − u_T/m)t (eq. 9)."""
    psi0, vz0, omega0 = float(x[0]), float(x[1]), float(x[2])
    thrust, u_omega = command
    lam = model.yaw_damping
    decay = math.exp(-lam * span)
    psi = psi0 + u_omega * span + (omega0 - u_omega) * (1 - decay) / lam
    accel = model.gravity_mps2 - thrust / model.mass_kg
    return psi, vz0 + accel * span, u_omega + (omega0 - u_omega) * decay
