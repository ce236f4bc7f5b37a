"""The VPC solver: warm-started Gauss–Newton SQP with fallbacks, one call per control step.

Modes
-----
``converged``
    Iterate until the KKT residual of the NLP (stationarity from the QP multipliers and
    primal infeasibility) is ≤ ``kkt_tolerance``, or ``max_iterations``. With
    ``globalization = line_search`` (default) each Gauss–Newton step is backtracked until the
    exact-penalty merit J + μ·(largest bound violation) does not increase, so that a start far
    from the reference (where the linearisation is poor) cannot make the iterates diverge.
``rti``
    Real-time iteration: one Gauss–Newton step per control step from the shifted plan.

Fallbacks (never an exception out of :meth:`VpcSolver.solve`): a non-finite input, a failed
QP (its solution violates its own constraints) or a non-converged solve answers with the
previous plan shifted by one step while it lasts, then with a safe hold (hover thrust, zero
yaw rate). Each failure is counted.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from spherical_vpc_ros.core.vpc.build import build_iteration
from spherical_vpc_ros.core.vpc.ocp import (
    BIG,
    FORWARD_SPEED_INDEX,
    GAMMA_BOUND,
    LOWER_BOUNDS_SLICE,
    SIGMA_BOUND,
    UPPER_BOUNDS_SLICE,
    X0_SLICE,
    X_REF_SLICE,
    ParameterLayout,
)
from spherical_vpc_ros.core.vpc.settings import N_CONTROLS, N_STATES, VpcSettings

SolveStatus = Literal[
    "converged",
    "rti",
    "max_iterations",
    "qp_failed",
    "invalid_input",
    "fallback_shifted",
    "fallback_hold",
]
#: A QP solution may violate its own constraints by this much (numerical noise) and pass.
QP_FEASIBILITY_TOLERANCE = 1e-6
#: Weight μ of the bound violation in the line search's merit J + μ·violation. An exact
#: penalty needs μ above the largest constraint multiplier; on this problem they reach
#: ≈ 10², so 10⁴ makes feasibility come first, then cost. Violations below the QP
#: feasibility tolerance count as zero (numerical noise must not block convergence).
MERIT_PENALTY = 1e4
#: Backtracking halves the step at most this many times.
MAX_BACKTRACKS = 8


@dataclass(frozen=True)
class SolveResult:
    """What one control step produced (all SI / radians)."""

    command: np.ndarray  # (2,) first control [u_T (N), u_ω (rad/s)]
    controls: np.ndarray  # (N, 2) planned controls
    states: np.ndarray  # (N + 1, 5) predicted states
    cost: float  # J_OPT, eq. (20)
    status: SolveStatus
    iterations: int
    kkt_residual: float
    solve_time_s: float

    @property
    def ok(self) -> bool:
        """True when the command comes from a fresh solve, not a fallback."""
        return self.status in ("converged", "rti")


@dataclass
class SolverCounters:
    """Running counts for diagnostics."""

    solves: int = 0
    failures: int = 0
    fallbacks_shifted: int = 0
    fallbacks_hold: int = 0
    backtracks: int = 0  # step halvings by the line search
    by_status: dict[str, int] = field(default_factory=dict)


class _BufferedCall:
    """Zero-copy evaluation of a CasADi function on preallocated numpy arrays.

    CasADi's ``Function.buffer()`` binds memoryviews once; each call then costs only the
    compiled code, not the Python ↔ DM conversions (≈ 20 µs each on this problem).
    """

    def __init__(self, function: ca.Function, inputs: list[np.ndarray]) -> None:
        self._buffer, self._trigger = function.buffer()
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        # CasADi's SWIG typemap takes the size from the buffer itself; its stubs say otherwise.
        for i, array in enumerate(inputs):
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]

    def __call__(self) -> list[np.ndarray] | None:
        """Evaluate; None if the function reported failure (e.g. an infeasible QP)."""
        self._trigger()
        return None if self._buffer.ret() != 0 else self.outputs


class VpcSolver:
    """Builds the compiled OCP once, then solves it at every control step."""

    def __init__(self, settings: VpcSettings, *, compile_code: bool = True) -> None:
        self.settings = settings
        built = build_iteration(settings, compile_code=compile_code)
        self.compiled = built.compiled
        self.build_time_s = built.build_time_s
        self._N = settings.solver.horizon
        self._hold = np.array([settings.model.hover_thrust_n, 0.0])
        self._default_speed = settings.model.forward_speed_mps
        zeros = np.zeros(N_STATES)
        self._parameters = ParameterLayout(settings).pack(zeros, zeros)
        self._controls = np.tile(self._hold, self._N)
        self._iterate = _BufferedCall(built.iteration, [self._controls, self._parameters])
        self._evaluate = _BufferedCall(built.evaluation, [self._controls, self._parameters])
        self.counters = SolverCounters()
        self.reset()

    def reset_counters(self) -> None:
        """Zero the diagnostics counters (e.g. between independent simulation runs)."""
        self.counters = SolverCounters()

    def update_settings(self, settings: VpcSettings) -> None:
        """Take new weights, bounds and model constants (same structure) without rebuilding."""
        old, new = self.settings.solver, settings.solver
        if (old.horizon, old.sample_time_s, old.rk4_substeps) != (
            new.horizon,
            new.sample_time_s,
            new.rk4_substeps,
        ):
            raise ValueError("horizon, sample time and substeps are fixed once built")
        self.settings = settings
        x0 = self._parameters[X0_SLICE].copy()
        x_ref = self._parameters[X_REF_SLICE].copy()
        self._parameters[:] = ParameterLayout(settings).pack(x0, x_ref)
        self._hold = np.array([settings.model.hover_thrust_n, 0.0])
        self._default_speed = settings.model.forward_speed_mps

    def set_feature_bounds(
        self, sigma: tuple[float, float] | None, gamma: tuple[float, float] | None
    ) -> None:
        """Bound the predicted σ and γ (24a) to these intervals for the next solves, e.g. a
        camera's coverage; None restores the settings' bounds. γ bounds apply to γ as given
        in x0 (the caller expresses x0's γ on the same arc)."""
        b = self.settings.bounds
        sigma = (b.sigma_min, b.sigma_max) if sigma is None else sigma
        gamma = (b.gamma_min, b.gamma_max) if gamma is None else gamma
        for start, index in ((LOWER_BOUNDS_SLICE.start, 0), (UPPER_BOUNDS_SLICE.start, 1)):
            self._parameters[start + SIGMA_BOUND] = np.clip(sigma[index], -BIG, BIG)
            self._parameters[start + GAMMA_BOUND] = np.clip(gamma[index], -BIG, BIG)

    def reset(self) -> None:
        """Forget the warm start and the fallback plan (e.g. when avoidance engages)."""
        self._controls[:] = np.tile(self._hold, self._N)
        self._fallback_plan: np.ndarray | None = None
        self._fallback_states: np.ndarray | None = None
        self._evaluation_current = False

    def solve(
        self, x0: np.ndarray, x_ref: np.ndarray, *, forward_speed: float | None = None
    ) -> SolveResult:
        """Solve (20) from measured state ``x0`` towards ``x_ref`` (both [ψ, v_z, ω_z, σ, γ]).

        ``forward_speed`` overrides v_x (the measured forward speed) for this step.
        """
        start = time.perf_counter()
        self.counters.solves += 1
        x0 = np.asarray(x0, dtype=np.float64)
        x_ref = np.asarray(x_ref, dtype=np.float64)
        speed = self._default_speed if forward_speed is None else float(forward_speed)
        if (
            x0.shape != (N_STATES,)
            or x_ref.shape != (N_STATES,)
            or not np.isfinite(x0).all()
            or not np.isfinite(x_ref).all()
            or not math.isfinite(speed)
        ):
            return self._fallback("invalid_input", start, 0, np.inf)
        self._parameters[X0_SLICE] = x0
        self._parameters[X_REF_SLICE] = x_ref
        self._parameters[FORWARD_SPEED_INDEX] = speed
        settings = self.settings.solver
        max_iter = 1 if settings.mode == "rti" else settings.max_iterations
        status: SolveStatus = "max_iterations"
        kkt = np.inf
        iterations = 0
        merit: float | None = None  # of the current plan, carried between line searches
        self._evaluation_current = False  # do the evaluation outputs belong to the plan?
        for iterations in range(1, max_iter + 1):  # noqa: B007 (used after the loop)
            outputs = self._iterate()
            if outputs is None:  # the compiled QP solver reported failure
                status = "qp_failed"
                break
            controls_next, kkt_out, qp_violation = outputs
            kkt = float(kkt_out[0])
            if not (
                float(qp_violation[0]) <= QP_FEASIBILITY_TOLERANCE  # also catches NaN
                and np.isfinite(controls_next).all()
            ):
                status = "qp_failed"
                break
            if settings.mode == "converged" and settings.globalization == "line_search":
                merit = self._line_search(controls_next, merit)
                if merit is None:
                    status = "qp_failed"
                    break
            else:
                self._controls[:] = controls_next
            if settings.mode == "rti":
                status = "rti"
                break
            if kkt <= settings.kkt_tolerance:
                status = "converged"
                break
        if status not in ("converged", "rti"):
            return self._fallback(status, start, iterations, kkt)
        # The line search's last evaluation was of the accepted plan: reuse it.
        evaluated = self._evaluate.outputs if self._evaluation_current else self._evaluate()
        if evaluated is None:
            return self._fallback("qp_failed", start, iterations, kkt)
        states_out, cost_out, _ = evaluated
        controls = self._controls.reshape(self._N, N_CONTROLS).copy()
        states = states_out.reshape(N_STATES, self._N + 1, order="F").T.copy()
        cost = float(cost_out[0])
        if not (np.isfinite(controls).all() and np.isfinite(states).all() and math.isfinite(cost)):
            return self._fallback("qp_failed", start, iterations, kkt)
        self._fallback_plan = controls[1:]
        self._fallback_states = states[1:]
        # Shift the warm start one step; repeat the last control.
        self._controls[:-N_CONTROLS] = self._controls[N_CONTROLS:]
        self._count(status)
        return SolveResult(
            controls[0].copy(),
            controls,
            states,
            cost,
            status,
            iterations,
            kkt,
            time.perf_counter() - start,
        )

    def _merit(self) -> float:
        """J + μ·violation of the plan in ``self._controls`` (inf if it cannot be evaluated)."""
        evaluated = self._evaluate()
        if evaluated is None:
            return np.inf
        _, cost, violation = evaluated
        excess = max(0.0, float(violation[0]) - QP_FEASIBILITY_TOLERANCE)
        merit = float(cost[0]) + MERIT_PENALTY * excess
        return merit if np.isfinite(merit) else np.inf

    def _line_search(self, controls_next: np.ndarray, merit_now: float | None) -> float | None:
        """Backtrack from the full step U → ``controls_next`` until the merit does not grow.

        ``merit_now`` is the current plan's merit if known. Leaves the accepted plan in
        ``self._controls`` (the current one if no step length helps) and returns its merit;
        None if the current plan cannot even be evaluated (the caller falls back).
        """
        current = self._controls.copy()
        if merit_now is None:
            merit_now = self._merit()
        step = controls_next - current
        alpha = 1.0
        for _ in range(MAX_BACKTRACKS):
            # The full step is the QP's plan itself (not current + 1·step, an ulp away).
            self._controls[:] = controls_next if alpha == 1.0 else current + alpha * step
            merit = self._merit()
            if merit <= merit_now + 1e-12 * (1.0 + abs(merit_now)):
                self._evaluation_current = True
                return merit
            alpha *= 0.5
            self.counters.backtracks += 1
        # No step length decreases the merit: keep the plan. The KKT test then tells a
        # minimum (converged) from a bad step (max_iterations, a counted fallback).
        self._controls[:] = current
        self._evaluation_current = False
        return merit_now if np.isfinite(merit_now) else None

    def _count(self, status: str) -> None:
        self.counters.by_status[status] = self.counters.by_status.get(status, 0) + 1

    def _fallback(
        self, reason: SolveStatus, start: float, iterations: int, kkt: float
    ) -> SolveResult:
        """Count the failure ``reason`` and answer with the shifted plan or a safe hold."""
        self.counters.failures += 1
        self._count(reason)
        plan, states = self._fallback_plan, self._fallback_states
        if plan is not None and states is not None and len(plan) > 0:
            self.counters.fallbacks_shifted += 1
            command = plan[0].copy()
            self._fallback_plan, self._fallback_states = plan[1:], states[1:]
            status: SolveStatus = "fallback_shifted"
            controls, predicted = plan, states
        else:
            self.counters.fallbacks_hold += 1
            command = self._hold.copy()
            status = "fallback_hold"
            controls = np.tile(self._hold, (self._N, 1))
            predicted = np.empty((0, N_STATES))
        self._controls[:] = np.tile(self._hold, self._N)
        self._count(status)
        return SolveResult(
            command,
            controls,
            predicted,
            np.nan,
            status,
            iterations,
            kkt,
            time.perf_counter() - start,
        )
