"""The VPC model, cost and solution against oracles that share no code with the solver.

* the image rows (16)–(17) against finite differences of the true projection of a static
  point while the aircraft flies, and rows (9)–(11) against the equations written out;
* J_OPT against the cost (21)–(23) written out in numpy over states integrated by an RK4
  written here;
* the converged solution against IPOPT on an OCP formulated here with ``casadi.Opti``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.vpc.model import continuous_model, model_parameter_vector
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.core.vpc.solver import VpcSolver

SETTINGS = VpcSettings()
M = SETTINGS.model


def _features_of(point_ned: np.ndarray, position_ned: np.ndarray, yaw: float) -> np.ndarray:
    """(σ, γ) of a world point seen from a level body (x forward, y right, z down)."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = point_ned - position_ned
    body = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return np.array(
        [math.atan2(math.hypot(body[0], body[1]), body[2]), math.atan2(body[1], body[0])]
    )


def _xdot_written_out(x: np.ndarray, u: np.ndarray, v_x: float, r: float) -> np.ndarray:
    """Eqs. (9)–(11), (16)–(17) with v_z positive down, as printed (and checked)."""
    _, v_z, w, sigma, gamma = x
    return np.array(
        [
            w,
            M.gravity_mps2 - u[0] / M.mass_kg,
            -M.yaw_damping * w + M.yaw_damping * u[1],
            (-math.cos(sigma) * math.cos(gamma) * v_x + math.sin(sigma) * v_z) / r,
            math.sin(gamma) * v_x / (r * math.sin(sigma)) - w,
        ]
    )


@pytest.mark.parametrize("seed", range(5))
def test_image_rows_match_finite_differences_of_the_true_projection(seed):
    rng = np.random.default_rng(seed)
    f = continuous_model()
    for _ in range(40):
        sigma, gamma = rng.uniform(0.4, 2.7), rng.uniform(-3.1, 3.1)
        yaw, v_x, v_z, w = (
            rng.uniform(-3, 3),
            rng.uniform(0, 1),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-1, 1),
        )
        r = M.reference_range_m  # the model's r*: place the point exactly there
        body = r * np.array(
            [math.sin(sigma) * math.cos(gamma), math.sin(sigma) * math.sin(gamma), math.cos(sigma)]
        )
        c, s = math.cos(yaw), math.sin(yaw)
        point = np.array([c * body[0] - s * body[1], s * body[0] + c * body[1], body[2]])
        velocity = np.array([v_x * c, v_x * s, v_z])
        h = 1e-6
        ahead = _features_of(point, velocity * h, yaw + w * h)
        behind = _features_of(point, -velocity * h, yaw - w * h)
        rates = (ahead - behind) / (2 * h)
        rates[1] = math.remainder(ahead[1] - behind[1], 2 * math.pi) / (2 * h)
        x = np.array([yaw, v_z, w, sigma, gamma])
        u = np.array([M.hover_thrust_n * 1.1, 0.3])
        theta = model_parameter_vector(M, forward_speed=v_x)
        model = np.asarray(f(x, u, theta)).ravel()
        assert model[3:] == pytest.approx(rates, abs=1e-6)
        assert model == pytest.approx(_xdot_written_out(x, u, v_x, r), abs=1e-12)


def _rk4_written_out(x, u, v_x, dt):
    r = M.reference_range_m
    k1 = _xdot_written_out(x, u, v_x, r)
    k2 = _xdot_written_out(x + dt / 2 * k1, u, v_x, r)
    k3 = _xdot_written_out(x + dt / 2 * k2, u, v_x, r)
    k4 = _xdot_written_out(x + dt * k3, u, v_x, r)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


def _cost_written_out(x0, x_ref, controls, settings: VpcSettings) -> float:
    """(21)–(23): Σ (x_k ⊖ x*)ᵀQ(x_k ⊖ x*) + (u_k − u_h)ᵀR(u_k − u_h) + terminal P."""
    Q, R, P = (
        np.diag(d) for d in (settings.cost.q_diag, settings.cost.r_diag, settings.cost.p_diag)
    )
    u_hover = np.array([settings.model.hover_thrust_n, 0.0])
    x, J = np.asarray(x0, dtype=float), 0.0
    for u in controls:
        e = x - x_ref
        e[0], e[4] = _wrap(e[0]), _wrap(e[4])
        J += e @ Q @ e + (u - u_hover) @ R @ (u - u_hover)
        x = _rk4_written_out(x, u, settings.model.forward_speed_mps, settings.solver.sample_time_s)
    e = x - x_ref
    e[0], e[4] = _wrap(e[0]), _wrap(e[4])
    return float(J + e @ P @ e)


CASES = [
    (
        np.array([0.0, 0.0, 0.0, math.radians(75), math.radians(10)]),
        np.array([0.0, 0, 0, math.radians(80), math.radians(110)]),
    ),
    (
        np.array([3.0, 0.1, -0.3, math.radians(100), math.radians(-170)]),
        np.array([-3.0, 0, 0, math.radians(100), math.radians(175)]),
    ),
    (
        np.array([-0.5, -0.2, 0.5, math.radians(60), math.radians(95)]),
        np.array([0.2, 0, 0, math.radians(70), math.radians(-120)]),
    ),
]


@pytest.fixture(scope="module")
def solver() -> VpcSolver:
    return VpcSolver(SETTINGS)


@pytest.mark.parametrize(("x0", "x_ref"), CASES)
def test_cost_equals_the_formula_written_out(solver, x0, x_ref):
    solver.reset()
    result = solver.solve(x0, x_ref)
    assert result.ok
    assert result.cost == pytest.approx(
        _cost_written_out(x0, x_ref, result.controls, SETTINGS), rel=1e-9
    )
    # The predicted states are the written-out RK4 rollout too.
    x = x0.copy()
    for k, u in enumerate(result.controls):
        x = _rk4_written_out(x, u, M.forward_speed_mps, SETTINGS.solver.sample_time_s)
        assert result.states[k + 1] == pytest.approx(x, abs=1e-10)


def _ipopt_reference(
    x0: np.ndarray, x_ref: np.ndarray, settings: VpcSettings
) -> tuple[np.ndarray, float]:
    """The OCP (20)–(24) formulated from the paper with casadi.Opti (multiple shooting)."""
    import casadi as ca

    N, dt = settings.solver.horizon, settings.solver.sample_time_s
    b, m = settings.bounds, settings.model
    opti = ca.Opti()
    X, U = opti.variable(5, N + 1), opti.variable(2, N)
    Q, R, P = (
        ca.diag(ca.DM(d))
        for d in (settings.cost.q_diag, settings.cost.r_diag, settings.cost.p_diag)
    )
    u_hover = ca.DM([m.hover_thrust_n, 0.0])

    def xdot(x, u):
        return ca.vertcat(
            x[2],
            m.gravity_mps2 - u[0] / m.mass_kg,
            m.yaw_damping * (u[1] - x[2]),
            (-ca.cos(x[3]) * ca.cos(x[4]) * m.forward_speed_mps + ca.sin(x[3]) * x[1])
            / m.reference_range_m,
            ca.sin(x[4]) * m.forward_speed_mps / (m.reference_range_m * ca.sin(x[3])) - x[2],
        )

    def error(x):
        e = x - ca.DM(x_ref)
        return ca.vertcat(
            ca.atan2(ca.sin(e[0]), ca.cos(e[0])),
            e[1],
            e[2],
            e[3],
            ca.atan2(ca.sin(e[4]), ca.cos(e[4])),
        )

    J = 0
    opti.subject_to(X[:, 0] == ca.DM(x0))
    for k in range(N):
        x, u = X[:, k], U[:, k]
        J += ca.bilin(Q, error(x), error(x)) + ca.bilin(R, u - u_hover, u - u_hover)
        k1 = xdot(x, u)
        k2 = xdot(x + dt / 2 * k1, u)
        k3 = xdot(x + dt / 2 * k2, u)
        k4 = xdot(x + dt * k3, u)
        opti.subject_to(X[:, k + 1] == x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        lo, hi = settings.thrust_bounds_n
        opti.subject_to(opti.bounded(lo, u[0], hi))
        opti.subject_to(opti.bounded(b.yaw_rate_cmd_min, u[1], b.yaw_rate_cmd_max))
        nxt = X[:, k + 1]
        opti.subject_to(opti.bounded(b.v_z_min, nxt[1], b.v_z_max))
        opti.subject_to(opti.bounded(b.omega_z_min, nxt[2], b.omega_z_max))
        opti.subject_to(opti.bounded(b.sigma_min, nxt[3], b.sigma_max))
    J += ca.bilin(P, error(X[:, N]), error(X[:, N]))
    opti.minimize(J)
    opti.set_initial(U, ca.repmat(u_hover, 1, N))
    opti.set_initial(X, ca.repmat(ca.DM(x0), 1, N + 1))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-12})
    solution = opti.solve()
    return np.asarray(solution.value(U)).T, float(solution.value(J))


@pytest.mark.parametrize(("x0", "x_ref"), CASES)
def test_converged_solution_matches_an_independent_ipopt_formulation(solver, x0, x_ref):
    solver.reset()
    ours = solver.solve(x0, x_ref)
    controls, cost = _ipopt_reference(x0, x_ref, SETTINGS)
    assert ours.status == "converged"
    assert ours.cost == pytest.approx(cost, rel=1e-6)
    assert ours.controls == pytest.approx(controls, abs=1e-4)
