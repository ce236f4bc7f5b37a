"""Benchmark: the project's VPC step vs a plain CasADi IPOPT baseline on the same OCP.

Both controllers close the same 150-step loop (the discretised process model as plant, the
paper-like initial condition: object ahead-right, σ = 75°, γ = 10°, towards σ* = 80°,
γ* = 110°), each starting from the same warm start (the previous plan shifted by one
step). Times are end-to-end from Python: set state, solve, read the command.

Prints median and p99 per step (µs), the ratio baseline/project, and the closed-loop cost
of each, then a machine-readable last line: ``ratio_converged=<f> ratio_rti=<f>``.
Run: ``.venv/bin/python benchmarks/vpc_solver.py``.
"""

from __future__ import annotations

import math
import os
import tempfile
import time

import casadi as ca
import numpy as np

from spherical_vpc_ros.core.vpc.build import build_iteration
from spherical_vpc_ros.core.vpc.model import discrete_model, model_parameter_vector
from spherical_vpc_ros.core.vpc.ocp import (
    ParameterLayout,
    baseline_bounds,
    ipopt_baseline_problem,
    ipopt_multiple_shooting_problem,
)
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.core.vpc.solver import VpcSolver

STEPS = 150
X_INITIAL = np.array([0.0, 0.0, 0.0, math.radians(75.0), math.radians(10.0)])
X_REFERENCE = np.array([0.0, 0.0, 0.0, math.radians(80.0), math.radians(110.0)])


def closed_loop(step, settings: VpcSettings) -> tuple[np.ndarray, np.ndarray, float]:
    """Run ``step(x) -> (u, J)`` for STEPS samples; return times (s), states, Σ J."""
    plant = discrete_model(settings.solver.sample_time_s, settings.solver.rk4_substeps)
    theta = model_parameter_vector(settings.model)
    x = X_INITIAL.copy()
    times, states, total_cost = [], [x.copy()], 0.0
    for _ in range(STEPS):
        start = time.perf_counter()
        u, cost = step(x)
        times.append(time.perf_counter() - start)
        total_cost += cost
        x = np.asarray(plant(x, u, theta)).ravel()
        states.append(x.copy())
    return np.array(times), np.array(states), total_cost


def project_controller(settings: VpcSettings):
    solver = VpcSolver(settings)

    def step(x: np.ndarray) -> tuple[np.ndarray, float]:
        result = solver.solve(x, X_REFERENCE)
        if not result.ok:
            raise RuntimeError(f"VPC step failed: {result.status}")
        return result.command, result.cost

    return step, solver


def ipopt_controller(settings: VpcSettings):
    nlp = ipopt_baseline_problem(settings)
    # Default IPOPT settings; only its console output is silenced.
    solver = ca.nlpsol("baseline", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0})
    bounds = baseline_bounds(settings)
    layout = ParameterLayout(settings)
    hold = np.array([settings.model.hover_thrust_n, 0.0])
    guess = np.tile(hold, settings.solver.horizon)

    def step(x: np.ndarray) -> tuple[np.ndarray, float]:
        nonlocal guess
        solution = solver(x0=guess, p=layout.pack(x, X_REFERENCE), **bounds)
        plan = np.asarray(solution["x"]).ravel()
        guess = np.concatenate([plan[2:], plan[-2:]])  # same shifted warm start
        return plan[:2], float(solution["f"])

    return step


#: IPOPT as a user tuning it would run it: the NLP functions JIT-compiled to C (the default
#: above evaluates them in CasADi's interpreter) and warm-started in primal *and* duals.
TUNED_IPOPT = {
    "jit": True,
    "compiler": "shell",
    "jit_options": {"flags": ["-O2"], "verbose": False},
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.mu_init": 1e-4,
}


def ipopt_multiple_shooting_controller(settings: VpcSettings, *, tuned: bool = False):
    nlp, bounds = ipopt_multiple_shooting_problem(settings)
    u_index = bounds.pop("u_index")
    options = {"print_time": False, "ipopt.print_level": 0, **(TUNED_IPOPT if tuned else {})}
    solver = ca.nlpsol("tuned_ms" if tuned else "baseline_ms", "ipopt", nlp, options)
    duals: dict[str, np.ndarray] = {}
    layout = ParameterLayout(settings)
    plant = discrete_model(settings.solver.sample_time_s, settings.solver.rk4_substeps)
    theta = model_parameter_vector(settings.model)
    hold = np.array([settings.model.hover_thrust_n, 0.0])
    stride = len(hold) + len(X_INITIAL)
    guess: np.ndarray | None = None

    def step(x: np.ndarray) -> tuple[np.ndarray, float]:
        nonlocal guess
        if guess is None:  # states of the hover plan, so both baselines start alike
            guess, xk = [], x
            for _ in range(settings.solver.horizon):
                xk = np.asarray(plant(xk, hold, theta)).ravel()
                guess += [hold, xk]
            guess = np.concatenate(guess)
        solution = solver(x0=guess, p=layout.pack(x, X_REFERENCE), **bounds, **duals)
        w = np.asarray(solution["x"]).ravel()
        if tuned:  # the multipliers are the next step's dual warm start
            duals["lam_x0"] = np.asarray(solution["lam_x"]).ravel()
            duals["lam_g0"] = np.asarray(solution["lam_g"]).ravel()
        guess = np.concatenate([w[stride:], w[-stride:]])  # shift controls and states
        return w[u_index[:2]], float(solution["f"])

    return step


def summary(name: str, times: np.ndarray, cost: float) -> tuple[float, float]:
    median, p99 = np.median(times) * 1e6, np.percentile(times, 99) * 1e6
    print(f"{name:<28} {median:>12.1f} {p99:>12.1f} {cost:>16.6f}")
    return median, p99


def fresh_build_seconds(settings: VpcSettings) -> float:
    """Code generation + compilation into an empty cache (what the first use costs)."""
    with tempfile.TemporaryDirectory() as cache:
        previous = os.environ.get("SVPC_CACHE_DIR")
        os.environ["SVPC_CACHE_DIR"] = cache
        try:
            return build_iteration(settings).build_time_s
        finally:
            if previous is None:
                del os.environ["SVPC_CACHE_DIR"]
            else:
                os.environ["SVPC_CACHE_DIR"] = previous


def main() -> None:
    settings = VpcSettings()
    fresh_s = fresh_build_seconds(settings)
    start = time.perf_counter()
    converged_step, converged_solver = project_controller(settings)
    build_s = time.perf_counter() - start
    first = time.perf_counter()
    converged_solver.solve(X_INITIAL, X_REFERENCE)
    first_solve_us = (time.perf_counter() - first) * 1e6
    converged_solver.reset()
    rti_settings = settings.with_overrides(solver={"mode": "rti"})
    rti_step, _ = project_controller(rti_settings)

    print(
        f"cold start: code generation + compile into an empty cache {fresh_s:.1f} s; "
        f"load from cache {build_s:.3f} s (compiled: {converged_solver.compiled}); "
        f"first solve {first_solve_us:.0f} µs"
    )
    print(f"{'controller':<28} {'median µs':>12} {'p99 µs':>12} {'closed-loop ΣJ':>16}")
    times_i, states_i, cost_i = closed_loop(ipopt_controller(settings), settings)
    times_m, states_m, cost_m = closed_loop(ipopt_multiple_shooting_controller(settings), settings)
    times_t, states_t, cost_t = closed_loop(
        ipopt_multiple_shooting_controller(settings, tuned=True), settings
    )
    times_c, states_c, cost_c = closed_loop(converged_step, settings)
    times_r, states_r, cost_r = closed_loop(rti_step, settings)
    med_single, _ = summary("ipopt single shooting", times_i, cost_i)
    med_multi, _ = summary("ipopt multiple shooting", times_m, cost_m)
    med_t, _ = summary("ipopt jit + dual warm start", times_t, cost_t)
    med_c, _ = summary("vpc converged (KKT 1e-6)", times_c, cost_c)
    med_r, _ = summary("vpc real-time iteration", times_r, cost_r)
    # The baseline is the faster of the two IPOPT formulations (the conservative ratio).
    med_i = min(med_single, med_multi)
    print(f"baseline = {'single' if med_single <= med_multi else 'multiple'} shooting IPOPT")
    dev_c = max(np.max(np.abs(states_c - states_i)), np.max(np.abs(states_c - states_m)))
    dev_r = np.max(np.abs(states_r - states_c))
    print(f"max |x_converged − x_ipopt| over the loop (both forms): {dev_c:.2e}")
    print(f"max |x_rti − x_converged| over the loop:   {dev_r:.2e}")
    ratio_c, ratio_r = med_i / med_c, med_i / med_r
    print(f"ratio baseline/converged = {ratio_c:.1f}×, baseline/rti = {ratio_r:.1f}×")
    print(
        f"against the tuned IPOPT (JIT-compiled C, dual warm start, the fairer comparison): "
        f"converged {med_t / med_c:.1f}×, rti {med_t / med_r:.1f}×; trajectories within "
        f"{np.max(np.abs(states_t - states_c)):.2e}"
    )
    print(f"ratio_converged={ratio_c:.3f} ratio_rti={ratio_r:.3f}")


if __name__ == "__main__":
    main()
