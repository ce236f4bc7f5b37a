"""The optimal control problem (20)–(24) in condensed Gauss–Newton form.

Decision variables are the controls U = (u_0 … u_{N−1}); predicted states follow from the
RK4 model (single shooting, which is exact condensing for N = 10). The cost (21)–(23) is a
sum of squares J = ‖ρ(U)‖², ρ stacking √Q ⊙ (x_k ⊖ x*), √R ⊙ (u_k − u_hover), √P ⊙ (x_N ⊖ x*),
where ⊖ wraps ψ and γ to (−π, π]. Because ρ's Jacobian is exact and the Hessian of every
wrapped term is the constant weight, the Gauss–Newton Hessian JᵀJ is a natural SQP Hessian.

One *Gauss–Newton iteration* is a CasADi function: build the dense QP
    min ½ dUᵀ H dU + gᵀ dU   s.t.  lb_x − X(U) ≤ A dU ≤ ub_x − X(U),  lb_u − U ≤ dU ≤ ub_u − U
(H = JᵀJ, g = Jᵀρ, A = ∂X/∂U), solve it with DAQP (a dual active-set QP solver), and return
U + dU and the KKT residual at U. It and :func:`evaluation_function` (states, cost and
bound violation of the final plan) are code-generated and compiled once (see :mod:`.build`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spherical_vpc_ros.core.angles import wrap_symbolic
from spherical_vpc_ros.core.vpc.model import N_MODEL_PARAMETERS, model_parameter_vector, rk4_step
from spherical_vpc_ros.core.vpc.settings import N_CONTROLS, N_STATES, VpcSettings

#: Bounded states (24a, 24c): v_z, ω_z, σ, γ. ψ wraps and is never bounded.
BOUNDED_STATES = (1, 2, 3, 4)
#: Stand-in for ±∞ bounds inside the QP.
BIG = 1e9

_SLICES: dict[str, tuple[int, int]] = {}
_offset = 0
for _name, _size in (
    ("x0", N_STATES),
    ("x_ref", N_STATES),
    ("theta", N_MODEL_PARAMETERS),
    ("q", N_STATES),
    ("r", N_CONTROLS),
    ("p", N_STATES),
    ("u_ref", N_CONTROLS),
    ("x_lb", len(BOUNDED_STATES)),
    ("x_ub", len(BOUNDED_STATES)),
    ("u_lb", N_CONTROLS),
    ("u_ub", N_CONTROLS),
):
    _SLICES[_name] = (_offset, _offset + _size)
    _offset += _size
N_PARAMETERS = _offset
X0_SLICE = slice(*_SLICES["x0"])
X_REF_SLICE = slice(*_SLICES["x_ref"])
FORWARD_SPEED_INDEX = _SLICES["theta"][0]
LOWER_BOUNDS_SLICE = slice(*_SLICES["x_lb"])
UPPER_BOUNDS_SLICE = slice(*_SLICES["x_ub"])
#: Offsets of σ and γ inside the bounded-state slices.
SIGMA_BOUND, GAMMA_BOUND = BOUNDED_STATES.index(3), BOUNDED_STATES.index(4)


@dataclass(frozen=True)
class ParameterLayout:
    """Packs the numeric parameter vector of the OCP functions."""

    settings: VpcSettings

    def pack(
        self,
        x0: np.ndarray,
        x_ref: np.ndarray,
        forward_speed: float | None = None,
    ) -> np.ndarray:
        """Parameter vector for initial state ``x0`` and reference ``x_ref`` (both (5,)).

        The solver packs once and then updates only :data:`X0_SLICE`, :data:`X_REF_SLICE`
        and :data:`FORWARD_SPEED_INDEX` per step.
        """
        s = self.settings
        b = s.bounds
        thrust_min, thrust_max = s.thrust_bounds_n
        values = {
            "x0": x0,
            "x_ref": x_ref,
            "theta": model_parameter_vector(s.model, forward_speed),
            "q": s.cost.q_diag,
            "r": s.cost.r_diag,
            "p": s.cost.p_diag,
            "u_ref": (s.model.hover_thrust_n, 0.0),
            "x_lb": (b.v_z_min, b.omega_z_min, b.sigma_min, b.gamma_min),
            "x_ub": (b.v_z_max, b.omega_z_max, b.sigma_max, b.gamma_max),
            "u_lb": (thrust_min, b.yaw_rate_cmd_min),
            "u_ub": (thrust_max, b.yaw_rate_cmd_max),
        }
        out = np.empty(N_PARAMETERS)
        for name, (start, stop) in _SLICES.items():
            out[start:stop] = np.clip(np.asarray(values[name], dtype=np.float64), -BIG, BIG)
        return out


def _part(P: ca.SX, name: str) -> ca.SX:
    start, stop = _SLICES[name]
    return P[start:stop]


def _state_error(x: ca.SX, x_ref: ca.SX) -> ca.SX:
    """x ⊖ x*: wrapped on ψ and γ, plain on v_z, ω_z and σ (σ ∈ [0, π])."""
    d = x - x_ref
    return ca.vertcat(wrap_symbolic(d[0]), d[1], d[2], d[3], wrap_symbolic(d[4]))


def _rollout(U: ca.SX, P: ca.SX, settings: VpcSettings) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Predicted states (5, N+1), residual ρ, and the bounded states (4N,) for controls U."""
    N = settings.solver.horizon
    dt, substeps = settings.solver.sample_time_s, settings.solver.rk4_substeps
    x = _part(P, "x0")
    x_ref, theta = _part(P, "x_ref"), _part(P, "theta")
    sq, sr, sp = ca.sqrt(_part(P, "q")), ca.sqrt(_part(P, "r")), ca.sqrt(_part(P, "p"))
    u_ref = _part(P, "u_ref")
    states, residuals, bounded = [x], [], []
    for k in range(N):
        u = U[N_CONTROLS * k : N_CONTROLS * (k + 1)]
        residuals += [sq * _state_error(x, x_ref), sr * (u - u_ref)]
        x = rk4_step(x, u, theta, dt, substeps)
        states.append(x)
        bounded.append(x[list(BOUNDED_STATES)])
    residuals.append(sp * _state_error(x, x_ref))
    return ca.horzcat(*states), ca.vertcat(*residuals), ca.vertcat(*bounded)


def _symbols(settings: VpcSettings) -> tuple[ca.SX, ca.SX]:
    N = settings.solver.horizon
    return ca.SX.sym("U", N_CONTROLS * N), ca.SX.sym("P", N_PARAMETERS)


def _bound_vectors(U: ca.SX, P: ca.SX, bounded: ca.SX, N: int) -> tuple[ca.SX, ...]:
    x_lb = ca.repmat(_part(P, "x_lb"), N, 1)
    x_ub = ca.repmat(_part(P, "x_ub"), N, 1)
    u_lb = ca.repmat(_part(P, "u_lb"), N, 1)
    u_ub = ca.repmat(_part(P, "u_ub"), N, 1)
    return x_lb - bounded, x_ub - bounded, u_lb - U, u_ub - U


def evaluation_function(settings: VpcSettings) -> ca.Function:
    """(U, P) → (X (5×(N+1)), J, max bound violation of X and U), for the returned plan."""
    N = settings.solver.horizon
    U, P = _symbols(settings)
    X, rho, bounded = _rollout(U, P, settings)
    lba, uba, lbx, ubx = _bound_vectors(U, P, bounded, N)
    violation = ca.fmax(ca.mmax(ca.vertcat(lba, -uba, lbx, -ubx)), 0)
    return ca.Function(
        "vpc_evaluate",
        [U, P],
        [X, ca.sumsqr(rho), violation],
        ["U", "P"],
        ["X", "J", "max_violation"],
    )


def gauss_newton_iteration(settings: VpcSettings) -> ca.Function:
    """One Gauss–Newton SQP iteration with a DAQP QP, as an MX function ready for codegen.

    Outputs: ``U_next``; ``kkt``, the max of stationarity and primal infeasibility of the
    NLP at the *input* U, from the QP's multipliers (∇J + Aᵀλ = −2 H dU); and
    ``qp_violation``, how far dU violates the QP's own constraints (> 0 flags an
    infeasible or failed QP).
    """
    N = settings.solver.horizon
    U, P = _symbols(settings)
    _, rho, bounded = _rollout(U, P, settings)
    jac = ca.jacobian(rho, U)
    H = ca.mtimes(jac.T, jac)
    g = ca.mtimes(jac.T, rho)
    A = ca.jacobian(bounded, U)
    lba, uba, lbx, ubx = _bound_vectors(U, P, bounded, N)
    primal = ca.fmax(ca.mmax(ca.vertcat(lba, -uba, lbx, -ubx)), 0)
    qp_data = ca.Function("vpc_qp_data", [U, P], [H, g, A, lba, uba, lbx, ubx, primal])

    qp = ca.conic(
        "vpc_qp", "daqp", {"h": H.sparsity(), "a": A.sparsity()}, {"error_on_fail": False}
    )
    Um, Pm = ca.MX.sym("U", U.shape[0]), ca.MX.sym("P", N_PARAMETERS)
    Hm, gm, Am, lbam, ubam, lbxm, ubxm, primal_m = qp_data(Um, Pm)
    dU = qp(h=Hm, g=gm, a=Am, lba=lbam, uba=ubam, lbx=lbxm, ubx=ubxm)["x"]
    stationarity = 2 * ca.norm_inf(ca.mtimes(Hm, dU))
    Adu = ca.mtimes(Am, dU)
    qp_violation = ca.fmax(ca.mmax(ca.vertcat(lbam - Adu, Adu - ubam, lbxm - dU, dU - ubxm)), 0)
    return ca.Function(
        "vpc_gn_iteration",
        [Um, Pm],
        [Um + dU, ca.fmax(stationarity, primal_m), qp_violation],
        ["U", "P"],
        ["U_next", "kkt", "qp_violation"],
    )


def ipopt_baseline_problem(settings: VpcSettings) -> dict[str, ca.SX]:
    """The same OCP as an NLP for ``nlpsol`` (decision U, parameters P, constraints X(U))."""
    U, P = _symbols(settings)
    _, rho, bounded = _rollout(U, P, settings)
    return {"x": U, "p": P, "f": ca.sumsqr(rho), "g": bounded}


def baseline_bounds(settings: VpcSettings) -> dict[str, np.ndarray]:
    """Numeric lbx/ubx/lbg/ubg of :func:`ipopt_baseline_problem`."""
    N = settings.solver.horizon
    b = settings.bounds
    thrust_min, thrust_max = settings.thrust_bounds_n
    x_lb = np.clip([b.v_z_min, b.omega_z_min, b.sigma_min, b.gamma_min], -BIG, BIG)
    x_ub = np.clip([b.v_z_max, b.omega_z_max, b.sigma_max, b.gamma_max], -BIG, BIG)
    return {
        "lbx": np.tile([thrust_min, b.yaw_rate_cmd_min], N),
        "ubx": np.tile([thrust_max, b.yaw_rate_cmd_max], N),
        "lbg": np.tile(x_lb, N),
        "ubg": np.tile(x_ub, N),
    }


def ipopt_multiple_shooting_problem(settings: VpcSettings) -> tuple[dict[str, ca.SX], dict]:
    """The same OCP in multiple-shooting form (w = [x_1, u_0, …]), and its numeric bounds.

    Decision vector w = (u_0, x_1, u_1, x_2, …, u_{N−1}, x_N); the equality constraints
    x_{k+1} − F(x_k, u_k) = 0 tie the states to the controls. Returns the NLP and a dict
    with lbx/ubx/lbg/ubg and the index arrays ``u_index`` of the controls in w.
    """
    N = settings.solver.horizon
    dt, substeps = settings.solver.sample_time_s, settings.solver.rk4_substeps
    P = ca.SX.sym("P", N_PARAMETERS)
    x_ref, theta = _part(P, "x_ref"), _part(P, "theta")
    sq, sr, sp = ca.sqrt(_part(P, "q")), ca.sqrt(_part(P, "r")), ca.sqrt(_part(P, "p"))
    u_ref = _part(P, "u_ref")
    b = settings.bounds
    x_lb = np.clip([-np.inf, b.v_z_min, b.omega_z_min, b.sigma_min, b.gamma_min], -BIG, BIG)
    x_ub = np.clip([np.inf, b.v_z_max, b.omega_z_max, b.sigma_max, b.gamma_max], -BIG, BIG)
    thrust_min, thrust_max = settings.thrust_bounds_n
    u_lb = [thrust_min, b.yaw_rate_cmd_min]
    u_ub = [thrust_max, b.yaw_rate_cmd_max]
    x = _part(P, "x0")
    w: list[ca.SX] = []
    g: list[ca.SX] = []
    residuals: list[ca.SX] = []
    lbw: list[float] = []
    ubw: list[float] = []
    u_index: list[int] = []
    for k in range(N):
        u = ca.SX.sym(f"u{k}", N_CONTROLS)
        u_index += list(range(sum(v.shape[0] for v in w), sum(v.shape[0] for v in w) + 2))
        w.append(u)
        lbw += u_lb
        ubw += u_ub
        residuals += [sq * _state_error(x, x_ref), sr * (u - u_ref)]
        x_next = ca.SX.sym(f"x{k + 1}", N_STATES)
        w.append(x_next)
        lbw += list(x_lb)
        ubw += list(x_ub)
        g.append(rk4_step(x, u, theta, dt, substeps) - x_next)
        x = x_next
    residuals.append(sp * _state_error(x, x_ref))
    nlp = {
        "x": ca.vertcat(*w),
        "p": P,
        "f": ca.sumsqr(ca.vertcat(*residuals)),
        "g": ca.vertcat(*g),
    }
    n_g = N * N_STATES
    return nlp, {
        "lbx": np.array(lbw),
        "ubx": np.array(ubw),
        "lbg": np.zeros(n_g),
        "ubg": np.zeros(n_g),
        "u_index": np.array(u_index),
    }
