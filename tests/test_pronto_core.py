"""PRONTO (harness/pronto) on problems with known answers, on the LT-CAR FMU and on its bicycle variant."""
from __future__ import annotations

import numpy as np
import pytest
from pronto_problems import linear_model

from harness.fmi import DEFAULT_FMU
from harness.presets import resolve_car
from harness.pronto import lq
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.model import VectorizedModel
from harness.pronto.projection import Trajectory, dynamics_residual, project
from harness.pronto.regulator import RegulatorWeights
from harness.pronto.search_direction import FIRST_ORDER, SECOND_ORDER
from harness.pronto.solver import ProntoOptions, pronto

needs_fmu = pytest.mark.skipif(not DEFAULT_FMU.is_file(), reason="build the FMU with `make fmu`")


def test_linear_quadratic_problem_converges_in_one_newton_step():
    model = linear_model()
    t = np.linspace(0.0, 5.0, 101)
    xd = np.column_stack([np.sin(t), np.cos(t)])
    cost = LeastSquaresCost(t, xd, np.zeros((101, 1)), np.diag([10.0, 1.0]), [0.1], np.diag([5.0, 5.0]))
    res = pronto(model, cost, np.zeros(2), Trajectory(np.zeros((101, 2)), np.zeros((100, 1))),
                 RegulatorWeights(np.eye(2), np.eye(1)), ProntoOptions(tol=1e-12))
    assert res.converged and res.iterations == 1
    assert res.log[0].step == 1.0 and res.log[0].direction == SECOND_ORDER
    assert -res.log[1].dg_zeta < 1e-20 * abs(res.log[0].dg_zeta) + 1e-25
    # the optimum of the LQ problem: solve it independently as one linear least-squares problem
    n = 100
    _, Fz = model.linearize(cost.h, np.zeros((n, 2)), np.zeros((n, 1)))
    A, B = Fz[0, :, :2], Fz[0, :, 2:]
    # x = S u (x_0 = 0): stack the state sequence as a linear map of the inputs
    S = np.zeros((n + 1, 2, n))
    for k in range(n):
        S[k + 1] = A @ S[k]
        S[k + 1][:, k] += B[:, 0]
    Wx = np.sqrt(cost.wx)[:, None, None] * np.sqrt(np.diag(cost.Q))[None, :, None]
    rows = [(Wx * S).reshape(-1, n), np.sqrt(cost.h * 0.1)[:, None] * np.eye(n),
            np.sqrt(5.0) * S[-1]]
    rhs = [(Wx[:, :, 0] * xd).ravel(), np.zeros(n), np.sqrt(5.0) * xd[-1]]
    u_opt = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    np.testing.assert_allclose(res.traj.U[:, 0], u_opt, atol=1e-8)


def _numpy_backward(Fz, W, q, r, PN, qN):
    """The Riccati recursion of lq.backward, written independently in numpy (the test's reference)."""
    n, nx, nz = Fz.shape
    nu = nz - nx
    G, g = np.zeros((n, nu, nx)), np.zeros((n, nu))
    P, p = np.zeros((n + 1, nx, nx)), np.zeros((n + 1, nx))
    P[n], p[n] = PN, qN
    for k in range(n - 1, -1, -1):
        A, B = Fz[k, :, :nx], Fz[k, :, nx:]
        Hxx = W[k, :nx, :nx] + A.T @ P[k + 1] @ A
        Huu = W[k, nx:, nx:] + B.T @ P[k + 1] @ B
        Hux = W[k, nx:, :nx] + B.T @ P[k + 1] @ A
        np.linalg.cholesky(Huu)   # raises where the input block is not positive definite
        G[k] = np.linalg.solve(Huu, Hux)
        g[k] = np.linalg.solve(Huu, r[k] + B.T @ p[k + 1])
        P[k] = Hxx - Hux.T @ G[k]
        p[k] = q[k] + A.T @ p[k + 1] - Hux.T @ g[k]
    return G, g


def _numpy_forward(Fz, G, g):
    n, nx, nz = Fz.shape
    Z, V = np.zeros((n + 1, nx)), np.zeros((n, nz - nx))
    for k in range(n):
        V[k] = -G[k] @ Z[k] - g[k]
        Z[k + 1] = Fz[k, :, :nx] @ Z[k] + Fz[k, :, nx:] @ V[k]
    return Z, V


def _numpy_costate(Fz, K, q, r, qN):
    n, nx, _ = Fz.shape
    lam = np.zeros((n + 1, nx))
    lam[n] = qN
    for k in range(n - 1, -1, -1):
        A, B = Fz[k, :, :nx], Fz[k, :, nx:]
        lam[k] = A.T @ lam[k + 1] + q[k] - K[k].T @ (B.T @ lam[k + 1] + r[k])
    return lam


def test_lq_sweeps_of_the_c_kernel_match_numpy():
    rng = np.random.default_rng(3)
    n, nx, nu = 20, 4, 2
    Fz = rng.normal(0, 0.5, (n, nx, nx + nu)) + np.hstack([np.eye(nx), np.zeros((nx, nu))])
    M = rng.normal(size=(n, nx + nu, nx + nu))
    W = np.einsum("kij,klj->kil", M, M) + 0.1 * np.eye(nx + nu)
    q, r, qN, PN = rng.normal(size=(n, nx)), rng.normal(size=(n, nu)), rng.normal(size=nx), np.eye(nx)
    K = rng.normal(size=(n, nu, nx))
    c_sol = lq.backward(Fz, W, q, r, PN, qN)
    G, g = _numpy_backward(Fz, W, q, r, PN, qN)
    np.testing.assert_allclose(c_sol.G, G, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(c_sol.g, g, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(lq.forward(Fz, c_sol)[1], _numpy_forward(Fz, G, g)[1], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(lq.costate(Fz, K, q, r, qN), _numpy_costate(Fz, K, q, r, qN), rtol=1e-10,
                               atol=1e-12)
    W_bad = W.copy()
    W_bad[7, nx:, nx:] = -50.0 * np.eye(nu)
    with pytest.raises(lq.NotPositiveDefinite):
        lq.backward(Fz, W_bad, q, r, PN, qN)


def test_a_missing_kernel_is_an_error_naming_the_build_command(tmp_path, monkeypatch):
    from harness import kernels
    monkeypatch.setenv("LTCAR_KERNEL_DIR", str(tmp_path))
    monkeypatch.setattr(kernels, "_loaded", {})
    with pytest.raises(kernels.KernelError, match="make kernels"):
        kernels.load_kernel("pronto_fmi_kernels")


# ------------------------------------------------------------------------------- the vehicle

def lane_change(v=25.0, T=4.0, n=200):
    t = np.linspace(0.0, T, n + 1)
    s = np.clip((t - 0.5) / 2.5, 0.0, 1.0)
    y = 3.5 * (10 * s**3 - 15 * s**4 + 6 * s**5)        # positive y: east, a right-hand lane change
    psi = np.arctan2(np.gradient(y, t), v)
    xd = np.column_stack([v * t, y, psi, np.full_like(t, v), np.zeros_like(t), np.gradient(psi, t)])
    return t, xd


VEHICLE_Q = np.diag([1.0, 1.0, 1.0, 1.0, 0.01, 0.01])
VEHICLE_REG = RegulatorWeights(np.diag([1.0, 1.0, 10.0, 1.0, 1.0, 1.0]), np.diag([1.0, 10.0, 10.0]))


@pytest.fixture(scope="module")
def sports_model():
    from harness.pronto.fmi_model import FmiModel
    if not DEFAULT_FMU.is_file():
        pytest.skip("build the FMU with `make fmu`")
    m = FmiModel(parameters=resolve_car("sports").parameters)
    yield m
    m.close()


@needs_fmu
def test_fmi_model_derivatives_match_finite_differences(sports_model):
    from harness.fmi import ModelExchangeEvaluator
    m = sports_model
    rng = np.random.default_rng(0)
    n = 12
    X = np.tile([0.0, 0.0, 0.1, 30.0, 0.2, 0.1], (n, 1)) + rng.normal(0, 0.1, (n, 6))
    U = np.tile([0.02, 0.01, 0.02], (n, 1)) + rng.normal(0, 0.005, (n, 3))
    h = np.full(n, 0.02)
    # the C RK4 step against an RK4 step built from the lead's per-point evaluator
    with ModelExchangeEvaluator(parameters=resolve_car("sports").parameters) as ev:
        f = ev.derivatives
        for k in range(3):
            x, u, hk = X[k], U[k], h[k]
            k1 = f(x, u)
            k2 = f(x + hk / 2 * k1, u)
            k3 = f(x + hk / 2 * k2, u)
            k4 = f(x + hk * k3, u)
            np.testing.assert_allclose(m.step_all(h[k:k + 1], X[k:k + 1], U[k:k + 1])[0],
                                       x + hk / 6 * (k1 + 2 * k2 + 2 * k3 + k4), rtol=1e-14, atol=1e-12)
    _, Fz = m.linearize(h, X, U)
    Z = np.hstack([X, U])
    Fd = np.zeros_like(Fz)
    for j in range(9):
        e = 1e-6 * max(1.0, np.abs(Z[:, j]).max())
        Zp, Zm = Z.copy(), Z.copy()
        Zp[:, j] += e
        Zm[:, j] -= e
        Fd[:, :, j] = (m.step_all(h, Zp[:, :6], Zp[:, 6:]) - m.step_all(h, Zm[:, :6], Zm[:, 6:])) / (2 * e)
    np.testing.assert_allclose(Fz, Fd, atol=1e-7)
    lam = rng.normal(size=(n, 6))
    H = m.weighted_hessians(h, X, U, lam)
    def vjp(Zq):
        return np.einsum("ki,kij->kj", lam, m.linearize(h, Zq[:, :6], Zq[:, 6:])[1])
    Hc = np.zeros_like(H)
    for j in range(9):
        e = 1e-5 * max(1.0, np.abs(Z[:, j]).max())
        Zp, Zm = Z.copy(), Z.copy()
        Zp[:, j] += e
        Zm[:, j] -= e
        Hc[:, :, j] = (vjp(Zp) - vjp(Zm)) / (2 * e)
    assert np.abs(H - Hc).max() < 1e-5 * max(1.0, np.abs(H).max())
    assert np.abs(H).max() > 1.0  # the dynamics are nonlinear: the check is not vacuous


def _check_converged_vehicle(model, res, cost, t, xd):
    assert res.converged, res.status
    # the optimum is a trajectory: the dynamics hold to round-off ...
    assert dynamics_residual(model, cost.h, res.traj) < 1e-9
    # ... and first-order optimality holds: the reduced gradient fell by many orders of magnitude
    from harness.pronto.regulator import lqr_gains
    from harness.pronto.search_direction import optimality_residual
    curve = Trajectory(xd, np.zeros((len(t) - 1, 3)))
    _, Fz0 = model.linearize(cost.h, xd[:-1], curve.U)
    xi0 = project(model, cost.h, xd[0], curve, lqr_gains(Fz0, cost.h, VEHICLE_REG))   # the initial iterate
    g0 = optimality_residual(cost, xi0, model.linearize(cost.h, xi0.X[:-1], xi0.U)[1])
    assert g0 > 0 and res.optimality < 1e-5 * g0
    # and no descent direction is left: perturbing the inputs changes g only to second order
    rng = np.random.default_rng(1)
    dmu = np.cumsum(rng.normal(0.0, 1e-3, res.traj.U.shape), axis=0)
    ratios = []
    for eps in (1e-1, 1e-2):
        eta = project(model, cost.h, xd[0], Trajectory(res.traj.X, res.traj.U + eps * dmu), res.K)
        ratios.append((cost.value(eta.X, eta.U) - res.cost) / eps**2)
    assert ratios[0] > 0 and ratios[1] > 0
    assert abs(ratios[0] - ratios[1]) < 0.05 * ratios[1]
    # Newton-like convergence: in the last (second-order) iterations -Dg.zeta falls superlinearly,
    # its successive ratios are small and shrinking (a first-order method's stay roughly constant)
    # (at least the last three records; with the LQ feedback projecting the trials the tail is often that short)
    dg = [-r.dg_zeta for r in res.log]
    assert all(r.direction == SECOND_ORDER for r in res.log[-3:])
    ratios = [dg[i + 1] / dg[i] for i in range(len(dg) - 3, len(dg) - 1)]
    assert max(ratios) < 1e-2 and ratios[-1] < 0.1 * ratios[0], ratios


@needs_fmu
def test_vehicle_lane_change_converges_to_a_stationary_trajectory(sports_model):
    t, xd = lane_change()
    cost = LeastSquaresCost(t, xd, np.zeros((len(t), 3)), VEHICLE_Q, np.full(3, 0.01), VEHICLE_Q)
    res = pronto(sports_model, cost, xd[0], Trajectory(xd, np.zeros((len(t) - 1, 3))), VEHICLE_REG,
                 ProntoOptions(tol=1e-14))
    _check_converged_vehicle(sports_model, res, cost, t, xd)
    assert np.abs(res.traj.X[:, 1] - xd[:, 1]).max() < 0.1   # follows the lane change
    # a first-order-only run (no second derivatives of the dynamics) needs many more iterations
    res1 = pronto(sports_model, cost, xd[0], Trajectory(xd, np.zeros((len(t) - 1, 3))), VEHICLE_REG,
                  ProntoOptions(tol=1e-14, direction=FIRST_ORDER, max_iter=8))
    assert res1.iterations == 8 and not res1.converged
    assert all(r.direction == FIRST_ORDER for r in res1.log)
    d1 = [-r.dg_zeta for r in res1.log]
    assert d1[-1] / d1[-2] > 1e-2 and d1[-1] > 1e3 * -res.log[-1].dg_zeta


@needs_fmu
def test_optimizer_works_on_the_bicycle_variant():
    from harness.pronto.fmi_model import FmiModel
    params = {**resolve_car("sports").parameters, "variant": "bicycle"}
    with_loads = FmiModel(parameters=resolve_car("sports").parameters)
    model = FmiModel(parameters=params)
    try:
        t, xd = lane_change(v=28.0)
        cost = LeastSquaresCost(t, xd, np.zeros((len(t), 3)), VEHICLE_Q, np.full(3, 0.01), VEHICLE_Q)
        res = pronto(model, cost, xd[0], Trajectory(xd, np.zeros((len(t) - 1, 3))), VEHICLE_REG,
                     ProntoOptions(tol=1e-14))
        _check_converged_vehicle(model, res, cost, t, xd)
        # a different model: the LT-CAR does not reproduce the bicycle optimum
        assert dynamics_residual(with_loads, cost.h, res.traj) > 1e-4
    finally:
        model.close()
        with_loads.close()


# ------------------------------------------------------------------------------ bad input

def test_bad_inputs_give_clear_errors():
    t = np.linspace(0, 1, 11)
    xd = np.zeros((11, 2))
    ok = dict(Q=np.eye(2), R=np.eye(1), P1=np.eye(2))
    bad = xd.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN.*grid index 4"):
        LeastSquaresCost(t, bad, np.zeros((11, 1)), **ok)
    with pytest.raises(ValueError, match="R is not positive definite"):
        LeastSquaresCost(t, xd, np.zeros((11, 1)), np.eye(2), np.array([[-1.0]]), np.eye(2))
    with pytest.raises(ValueError, match="Q is not positive semidefinite"):
        LeastSquaresCost(t, xd, np.zeros((11, 1)), np.diag([1.0, -2.0]), np.eye(1), np.eye(2))
    with pytest.raises(ValueError, match="not symmetric"):
        LeastSquaresCost(t, xd, np.zeros((11, 1)), np.array([[1.0, 0.5], [0.0, 1.0]]), np.eye(1), np.eye(2))
    with pytest.raises(ValueError, match="one row per grid point"):
        LeastSquaresCost(t, np.zeros((12, 2)), np.zeros((11, 1)), **ok)
    with pytest.raises(ValueError, match="strictly increasing"):
        LeastSquaresCost(t[::-1], xd, np.zeros((11, 1)), **ok)
    with pytest.raises(ValueError, match="regulator R is not positive definite"):
        RegulatorWeights(np.eye(2), np.zeros((1, 1))).validated(2, 1)
    model = linear_model()
    cost = LeastSquaresCost(t, xd, np.zeros((11, 1)), **ok)
    reg = RegulatorWeights(np.eye(2), np.eye(1))
    with pytest.raises(ValueError, match="do not match the grid"):
        pronto(model, cost, np.zeros(2), Trajectory(np.zeros((10, 2)), np.zeros((10, 1))), reg)
    with pytest.raises(ValueError, match="x0 must be"):
        pronto(model, cost, np.array([0.0, np.nan]), Trajectory(xd, np.zeros((10, 1))), reg)
    cost3 = LeastSquaresCost(t, np.zeros((11, 3)), np.zeros((11, 1)), np.eye(3), np.eye(1), np.eye(3))
    with pytest.raises(ValueError, match="the model 2"):
        pronto(model, cost3, np.zeros(2), Trajectory(xd, np.zeros((10, 1))), reg)


# ----------------------------------------------------------- the second-order model and its fallbacks

def _tangent(Fz, V):
    n, nx = Fz.shape[0], Fz.shape[1]
    Z = np.zeros((n + 1, nx))
    for k in range(n):
        Z[k + 1] = Fz[k, :, :nx] @ Z[k] + Fz[k, :, nx:] @ V[k]
    return Z


@needs_fmu
def test_second_order_model_is_the_second_derivative_of_g(sports_model):
    """Dg.zeta and D2g(zeta, zeta) of the LQ problem (cost Hessian + closed-loop-costate-weighted second
    derivatives of the RK4 map, terminal P1) equal central differences of g(xi + eps zeta) = h(P(xi + eps
    zeta)) along tangent directions, at a trajectory that is not stationary. The open-loop costate (K = 0)
    in place of the closed-loop one, or no second derivatives of the dynamics, miss them by far more."""
    from harness.pronto.regulator import lqr_gains
    m = sports_model
    t, xd = lane_change(v=30.0, T=2.0, n=100)
    xd[:, 1] *= 1.5
    cost = LeastSquaresCost(t, xd, np.zeros((len(t), 3)), VEHICLE_Q, np.full(3, 0.01), 10 * VEHICLE_Q)
    h, n = cost.h, len(cost.h)
    curve = Trajectory(xd, np.zeros((n, 3)))
    _, Fz = m.linearize(h, xd[:-1], curve.U)
    xi = project(m, h, xd[0], curve, lqr_gains(Fz, h, VEHICLE_REG))
    _, Fz = m.linearize(h, xi.X[:-1], xi.U)
    K = lqr_gains(Fz, h, VEHICLE_REG)
    q, r = cost.gradients(xi.X, xi.U)
    W, PN = cost.hessian_blocks()
    lam_cl = lq.costate(Fz, K, q[:n], r, q[n])
    lam_ol = lq.costate(Fz, np.zeros_like(K), q[:n], r, q[n])
    H_cl = m.weighted_hessians(h, xi.X[:n], xi.U, lam_cl[1:], 1e-5, True)
    H_ol = m.weighted_hessians(h, xi.X[:n], xi.U, lam_ol[1:], 1e-5, True)
    g0 = cost.value(xi.X, xi.U)
    rng = np.random.default_rng(4)
    for trial in range(3):
        V = np.cumsum(rng.normal(0.0, 2e-3, (n, 3)), axis=0)
        if trial == 2:   # the last inputs alone: the terminal weight and the terminal costate
            V[: n - 3] = 0.0
        Z = _tangent(Fz, V)
        ZV = np.hstack([Z[:-1], V])
        dg = float(np.sum(q * Z) + np.sum(r * V))
        d2_cost = float(np.einsum("ki,kij,kj->", ZV, W, ZV) + Z[-1] @ PN @ Z[-1])
        d2_cl = d2_cost + float(np.einsum("ki,kij,kj->", ZV, H_cl, ZV))
        d2_ol = d2_cost + float(np.einsum("ki,kij,kj->", ZV, H_ol, ZV))
        eps = 1e-3
        gp, gm = (cost.value(e.X, e.U) for e in
                  (project(m, h, xd[0], Trajectory(xi.X + s * eps * Z, xi.U + s * eps * V), K) for s in (1, -1)))
        fd1, fd2 = (gp - gm) / (2 * eps), (gp - 2 * g0 + gm) / eps**2
        assert abs(fd1 - dg) < 1e-4 * abs(dg)
        assert abs(fd2 - d2_cl) < 1e-3 * abs(d2_cl), (trial, fd2, d2_cl)
        # the dynamics' second derivatives matter here, and the costate must be the closed-loop one
        assert abs(fd2 - d2_cost) > 30 * abs(fd2 - d2_cl)
        assert abs(fd2 - d2_ol) > 30 * abs(fd2 - d2_cl)


def _saturating_model():
    """x' = sin(u): the input's effect saturates at u = pi/2, where d2f/du2 = -1."""
    return VectorizedModel(1, 1, lambda X, U: np.sin(U), lambda X, U: np.stack([np.zeros((len(X), 1)),
                                                                                   np.cos(U)], axis=2))


def test_indefinite_second_order_problem_fallbacks():
    """Started at u = 1.4 (near the saturation of x' = sin u) with x_d = 0 and a light input weight, the
    second-order LQ problem is not positive definite (the costate times sin''(u) < 0 outweighs R). The
    first-order and the stagewise fallbacks (and "best", which tries both) are descent directions, say so
    in the log, and reach the optimum u = x = 0; once the Hessian is positive definite the iterations are exact Newton steps with
    full step length and quadratic convergence. The inertia correction ("shift") also gives a descent
    direction there, with its delta in the log."""
    from harness.pronto.regulator import lqr_gains
    from harness.pronto.search_direction import SHIFTED, STAGEWISE, search_direction
    model = _saturating_model()
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, np.zeros((51, 1)), np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    init = Trajectory(np.zeros((51, 1)), np.full((50, 1), 1.4))
    reg = RegulatorWeights(np.eye(1), np.eye(1))
    for fallback, first_kind in (("first-order", FIRST_ORDER), ("stagewise", STAGEWISE),
                                 ("best", (FIRST_ORDER, STAGEWISE))):
        res = pronto(model, cost, np.zeros(1), init, reg, ProntoOptions(tol=1e-20, fallback=fallback, max_iter=30))
        assert res.converged, (fallback, res.status)
        assert res.log[0].direction in first_kind and "not positive definite" in res.log[0].note
        if fallback == "best":
            assert "chosen over the" in res.log[0].note
        assert res.log[0].dg_zeta < 0
        assert np.abs(res.traj.U).max() < 1e-8 and np.abs(res.traj.X).max() < 1e-8
        tail = res.log[-3:]
        assert all(r.direction == SECOND_ORDER for r in tail) and all(r.step == 1.0 for r in tail[:-1])
        dg = [-r.dg_zeta for r in tail]
        assert dg[2] < dg[1] ** 1.5 and dg[1] < dg[0] ** 1.5, dg   # faster than linear, about quadratic
    # the shifted direction at the first iterate
    h = cost.h
    _, Fz = model.linearize(h, init.X[:-1], init.U)
    xi = project(model, h, np.zeros(1), init, lqr_gains(Fz, h, reg))
    _, Fz = model.linearize(h, xi.X[:-1], xi.U)
    d = search_direction(model, cost, xi, Fz, lqr_gains(Fz, h, reg), fallback="shift")
    assert d.kind == SHIFTED and d.shift > 0 and d.dg < 0 and "shifted by" in d.note
