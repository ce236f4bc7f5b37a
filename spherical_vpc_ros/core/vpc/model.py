"""The combined process model (18)–(19) in CasADi, and its exact RK4 discretisation.

x = [ψ, v_z, ω_z, σ, γ], u = [u_T, u_ω], body FRD (v_z positive down):

    ψ̇  = ω_z                                        (11)
    v̇_z = g − u_T / m                               (9, z down)
    ω̇_z = −λ ω_z + λ u_ω                            (10)
    σ̇  = (−cos σ cos γ v_x + sin σ v_z) / r*         (16)
    γ̇  = sin γ v_x / (r* sin σ) − ω_z               (17)

The model parameters are a CasADi vector θ = [v_x, r*, λ, m, g] so that one compiled
solver serves every tuning of them.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from spherical_vpc_ros.core.vpc.settings import ModelSettings

#: Order of the model parameter vector.
MODEL_PARAMETER_NAMES = ("forward_speed", "reference_range", "yaw_damping", "mass", "gravity")
N_MODEL_PARAMETERS = len(MODEL_PARAMETER_NAMES)

#: CasADi symbolic expression (SX or MX); typed loosely because the casadi stubs do not
#: type arithmetic across the two.
Symbolic = Any


def model_parameter_vector(
    model: ModelSettings, forward_speed: float | None = None
) -> list[float]:
    """Numeric θ for :func:`continuous_dynamics`; ``forward_speed`` overrides the setting."""
    v_x = model.forward_speed_mps if forward_speed is None else forward_speed
    return [v_x, model.reference_range_m, model.yaw_damping, model.mass_kg, model.gravity_mps2]


def continuous_dynamics(x: Symbolic, u: Symbolic, theta: Symbolic) -> Symbolic:
    """ẋ = f(x, u; θ), eqs. (9)–(11) and (16)–(17)."""
    v_x, r_star, lam, mass, gravity = (theta[i] for i in range(N_MODEL_PARAMETERS))
    v_z, omega_z, sigma, gamma = x[1], x[2], x[3], x[4]
    return ca.vertcat(
        omega_z,
        gravity - u[0] / mass,
        -lam * omega_z + lam * u[1],
        (-ca.cos(sigma) * ca.cos(gamma) * v_x + ca.sin(sigma) * v_z) / r_star,
        ca.sin(gamma) * v_x / (r_star * ca.sin(sigma)) - omega_z,
    )


def rk4_step(x: Symbolic, u: Symbolic, theta: Symbolic, dt: float, substeps: int) -> Symbolic:
    """One sample of zero-order-hold u, integrated with ``substeps`` classical RK4 steps."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = continuous_dynamics(x, u, theta)
        k2 = continuous_dynamics(x + h / 2 * k1, u, theta)
        k3 = continuous_dynamics(x + h / 2 * k2, u, theta)
        k4 = continuous_dynamics(x + h * k3, u, theta)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def discrete_model(dt: float, substeps: int) -> ca.Function:
    """x_{k+1} = F(x_k, u_k, θ) as a CasADi Function (SX, cheap to call numerically)."""
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 2)
    theta = ca.SX.sym("theta", N_MODEL_PARAMETERS)
    return ca.Function(
        "discrete_model",
        [x, u, theta],
        [rk4_step(x, u, theta, dt, substeps)],
        ["x", "u", "theta"],
        ["x_next"],
    )


def continuous_model() -> ca.Function:
    """ẋ = f(x, u, θ) as a CasADi Function."""
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 2)
    theta = ca.SX.sym("theta", N_MODEL_PARAMETERS)
    return ca.Function(
        "continuous_model",
        [x, u, theta],
        [continuous_dynamics(x, u, theta)],
        ["x", "u", "theta"],
        ["x_dot"],
    )
