"""The VPC core: model, OCP solve, constraints, wrap, fallbacks, RTI, settings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.vpc.model import (
    continuous_model,
    discrete_model,
    model_parameter_vector,
)
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.core.vpc.solver import VpcSolver

X0 = np.array([0.0, 0.0, 0.0, math.radians(75.0), math.radians(10.0)])
X_REF = np.array([0.0, 0.0, 0.0, math.radians(80.0), math.radians(110.0)])


@pytest.fixture(scope="module")
def settings() -> VpcSettings:
    return VpcSettings()


@pytest.fixture(scope="module")
def solver(settings) -> VpcSolver:
    return VpcSolver(settings)


def _closed_loop(solver: VpcSolver, steps: int, x0=X0, x_ref=X_REF):
    s = solver.settings
    plant = discrete_model(s.solver.sample_time_s, s.solver.rk4_substeps)
    theta = model_parameter_vector(s.model)
    solver.reset()
    x, states, results = x0.copy(), [x0.copy()], []
    for _ in range(steps):
        result = solver.solve(x, x_ref)
        results.append(result)
        x = np.asarray(plant(x, result.command, theta)).ravel()
        states.append(x.copy())
    return np.array(states), results


@pytest.mark.parametrize(("substeps", "tolerance"), [(1, 5e-5), (4, 2e-7)])
def test_discrete_model_matches_fine_integration(settings, substeps, tolerance):
    """RK4 (4th order): one step per sample is within 5e-5 of the exact flow, and four
    substeps shrink the error by ≳ 4⁴."""
    f = continuous_model()
    theta = model_parameter_vector(settings.model)
    F = discrete_model(settings.solver.sample_time_s, substeps)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = np.array(
            [
                rng.uniform(-3, 3),
                rng.uniform(-0.4, 0.4),
                rng.uniform(-0.8, 0.8),
                rng.uniform(0.4, 2.7),
                rng.uniform(-3, 3),
            ]
        )
        u = np.array([rng.uniform(6.0, 8.0), rng.uniform(-0.8, 0.8)])
        fine = solve_ivp(
            lambda _t, y, u=u: np.asarray(f(y, u, theta)).ravel(),
            (0, settings.solver.sample_time_s),
            x,
            rtol=1e-12,
            atol=1e-12,
        )
        assert np.allclose(np.asarray(F(x, u, theta)).ravel(), fine.y[:, -1], atol=tolerance)


def test_closed_loop_converges_to_the_reference(solver):
    states, results = _closed_loop(solver, 150)
    assert all(r.status == "converged" for r in results)
    assert all(r.kkt_residual <= 1e-6 for r in results)
    assert abs(states[-1, 3] - X_REF[3]) < math.radians(1.5)
    assert abs(states[-1, 4] - X_REF[4]) < math.radians(1.5)
    assert results[-1].cost < results[0].cost / 50


def test_converged_solution_matches_ipopt(settings, solver):
    import casadi as ca

    from spherical_vpc_ros.core.vpc.ocp import (
        ParameterLayout,
        baseline_bounds,
        ipopt_baseline_problem,
    )

    nlp = ipopt_baseline_problem(settings)
    ipopt = ca.nlpsol(
        "ref", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0, "ipopt.tol": 1e-10}
    )
    solver.reset()
    ours = solver.solve(X0, X_REF)
    ref = ipopt(
        x0=np.tile([settings.model.hover_thrust_n, 0.0], settings.solver.horizon),
        p=ParameterLayout(settings).pack(X0, X_REF),
        **baseline_bounds(settings),
    )
    assert ours.cost == pytest.approx(float(ref["f"]), rel=1e-6)
    assert np.allclose(ours.controls.ravel(), np.asarray(ref["x"]).ravel(), atol=1e-4)


def test_constraints_hold_on_predicted_and_applied_trajectories(settings, solver):
    b = settings.bounds
    states, results = _closed_loop(solver, 120)
    tol = 1e-6
    for r in results:
        u = r.controls
        thrust_min, thrust_max = settings.thrust_bounds_n
        assert np.all(u[:, 0] >= thrust_min - tol) and np.all(u[:, 0] <= thrust_max + tol)
        assert np.all(np.abs(u[:, 1]) <= b.yaw_rate_cmd_max + tol)
        x = r.states[1:]
        assert np.all(x[:, 1] >= b.v_z_min - tol) and np.all(x[:, 1] <= b.v_z_max + tol)
        assert np.all(x[:, 2] >= b.omega_z_min - tol) and np.all(x[:, 2] <= b.omega_z_max + tol)
        assert np.all(x[:, 3] >= b.sigma_min - tol) and np.all(x[:, 3] <= b.sigma_max + tol)
    # The applied loop (plant = model) stays inside the state bounds too.
    assert np.all(np.abs(states[:, 2]) <= b.omega_z_max + tol)
    # Some bound is active early on (yaw-rate command saturates while turning).
    assert any(abs(r.command[1]) >= b.yaw_rate_cmd_max - 1e-6 for r in results[:20])


def test_angle_wrap_takes_the_short_way(solver):
    """ψ and γ errors across ±π are the short-way errors, not 2π jumps."""
    deg = math.radians

    def solve(x0, x_ref):
        solver.reset()
        result = solver.solve(np.array(x0), np.array(x_ref))
        assert result.ok
        return result

    # ψ enters only through the wrapped error: 179° → −179° equals −1° → 1°.
    across = solve([deg(179), 0, 0, deg(80), deg(100)], [deg(-179), 0, 0, deg(80), deg(100)])
    plain = solve([deg(-1), 0, 0, deg(80), deg(100)], [deg(1), 0, 0, deg(80), deg(100)])
    assert np.allclose(across.controls, plain.controls, atol=1e-8)
    assert across.cost == pytest.approx(plain.cost, rel=1e-9)
    # γ: a reference of −179° is the same as 181° for a feature at 179° (2° away).
    wrapped = solve([0, 0, 0, deg(80), deg(179)], [0, 0, 0, deg(80), deg(-179)])
    unwrapped = solve([0, 0, 0, deg(80), deg(179)], [0, 0, 0, deg(80), deg(181)])
    assert np.allclose(wrapped.controls, unwrapped.controls, atol=1e-8)
    assert wrapped.cost < 5.0  # a 358° error would cost ~ Q_γ·(2π)²·N > 10⁴


def test_infeasible_bounds_fall_back_and_count(settings):
    tight = settings.with_overrides(bounds={"sigma_min": 1.5, "sigma_max": 1.52})
    solver = VpcSolver(tight)
    x0 = np.array([0.0, 0.0, 0.0, 0.6, 0.2])  # σ far below the admissible band
    result = solver.solve(x0, X_REF)
    assert not result.ok
    assert result.status == "fallback_hold"
    assert np.allclose(result.command, [tight.model.hover_thrust_n, 0.0])
    assert solver.counters.failures == 1


def test_nan_feature_uses_the_shifted_plan_then_holds(solver, settings):
    solver.reset()
    good = solver.solve(X0, X_REF)
    assert good.ok
    failures = solver.counters.failures
    bad = X0.copy()
    bad[4] = np.nan
    first = solver.solve(bad, X_REF)
    assert first.status == "fallback_shifted"
    assert np.allclose(first.command, good.controls[1])
    for _ in range(settings.solver.horizon):
        last = solver.solve(bad, X_REF)
    assert last.status == "fallback_hold"
    assert solver.counters.failures == failures + 1 + settings.solver.horizon
    recovered = solver.solve(X0, X_REF)
    assert recovered.ok


def test_rti_tracks_the_converged_controller(settings, solver):
    rti = VpcSolver(settings.with_overrides(solver={"mode": "rti"}))
    states_c, _ = _closed_loop(solver, 150)
    states_r, results_r = _closed_loop(rti, 150)
    assert all(r.status == "rti" and r.iterations == 1 for r in results_r)
    assert np.max(np.abs(states_r - states_c)) < 1e-3


def test_virtual_machine_and_compiled_code_agree(settings, solver):
    vm = VpcSolver(settings, compile_code=False)
    assert solver.compiled and not vm.compiled
    solver.reset()
    a, b = solver.solve(X0, X_REF), vm.solve(X0, X_REF)
    assert np.allclose(a.controls, b.controls, atol=1e-9)
    assert a.iterations == b.iterations


@pytest.mark.parametrize(
    ("section", "values", "field"),
    [
        ("cost", {"q_diag": [0.5, 2.0, 0.0, 40.0, 40.0]}, "cost.q_diag"),
        ("cost", {"r_diag": [-1.0, 0.5]}, "cost.r_diag"),
        ("solver", {"horizon": 0}, "solver.horizon"),
        ("bounds", {"sigma_min": -0.1}, "bounds.sigma_min"),
        ("bounds", {"sigma_max_deg": 190}, "bounds.sigma_min/sigma_max"),
        ("avoidance", {"stop_threshold": 0.0}, "avoidance.stop_threshold"),
        ("avoidance", {"sigma_ref_deg": 90}, "avoidance.sigma_ref"),
        ("bounds", {"thrust_max_ratio": 0.9}, "thrust"),
        ("bounds", {"yaw_rate_cmd_min": 0.5}, "yaw_rate_cmd"),
        ("model", {"mass_kg": -1}, "model.mass_kg"),
    ],
)
def test_bad_settings_are_refused_with_the_field_name(section, values, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.").replace("/", "/")):
        VpcSettings.from_dict({section: values})


def test_unknown_setting_is_refused():
    with pytest.raises(ConfigError, match=r"unknown setting cost\.q"):
        VpcSettings.from_dict({"cost": {"q": [1, 1, 1, 1, 1]}})
    with pytest.raises(ConfigError, match="wrong type"):
        VpcSettings.from_dict({"solver": {"horizon": 2.5}})


def test_yaml_round_trip(tmp_path):
    path = tmp_path / "vpc.yaml"
    path.write_text("solver:\n  horizon: 12\navoidance:\n  gamma_ref_deg: 120\n")
    s = VpcSettings.from_yaml(path)
    assert s.solver.horizon == 12
    assert s.avoidance.gamma_ref == pytest.approx(math.radians(120))
