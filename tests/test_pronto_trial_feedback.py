"""The feedback projecting PRONTO's trial curves (ProntoOptions.trial_feedback): the regulator's K or the
search direction's own LQ feedback G. No FMU: a pendulum driven by a saturating input."""
from __future__ import annotations

import numpy as np
import pytest

from harness.pronto import lq
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.model import VectorizedModel
from harness.pronto.projection import Trajectory, project
from harness.pronto.regulator import RegulatorWeights, lqr_gains
from harness.pronto.search_direction import SECOND_ORDER, search_direction
from harness.pronto.solver import ProntoOptions, pronto
from harness.pronto.trust_region import LmState, lm_step

N = 81
T = np.linspace(0.0, 4.0, N)


def pendulum():
    """theta' = omega, omega' = -sin(theta) + 2 sin(u): nonlinear in the state and (saturating) in the input."""
    def f(X, U):
        return np.column_stack([X[:, 1], -np.sin(X[:, 0]) + 2.0 * np.sin(U[:, 0])])

    def jac(X, U):
        J = np.zeros((len(X), 2, 3))
        J[:, 0, 1] = 1.0
        J[:, 1, 0] = -np.cos(X[:, 0])
        J[:, 1, 2] = 2.0 * np.cos(U[:, 0])
        return J
    return VectorizedModel(2, 1, f, jac)


def swing_problem():
    """Track theta_d = 1.2 sin(pi t / 4) from the curve at rest with u = 0.9 (near the input's saturation)."""
    xd = np.column_stack([1.2 * np.sin(np.pi * T / 4), 1.2 * np.pi / 4 * np.cos(np.pi * T / 4)])
    cost = LeastSquaresCost(T, xd, np.zeros((N, 1)), np.diag([1.0, 0.1]), [[1e-3]], np.diag([1.0, 0.1]))
    init = Trajectory(np.zeros((N, 2)), np.full((N - 1, 1), 0.9))
    return cost, init, RegulatorWeights(np.diag([10.0, 1.0]), np.eye(1))


def newton_direction(model, cost, reg, init):
    x0 = np.zeros(2)
    _, Fz = model.linearize(cost.h, init.X[:-1], init.U)
    xi = project(model, cost.h, x0, init, lqr_gains(Fz, cost.h, reg))
    _, Fz = model.linearize(cost.h, xi.X[:-1], xi.U)
    K = lqr_gains(Fz, cost.h, reg)
    return xi, Fz, K, search_direction(model, cost, xi, Fz, K, fallback="lm")


def test_any_feedback_projects_a_tangent_step_to_first_order():
    """P(xi + gamma zeta) - (xi + gamma zeta) = O(gamma^2) with the regulator's K and with the LQ feedback
    G alike (a tangent zeta is a fixed point of DP whatever the feedback), so Dg.zeta is the same for both;
    the second-order terms differ."""
    model = pendulum()
    cost, init, reg = swing_problem()
    xi, Fz, K, d = newton_direction(model, cost, reg, init)
    W2, PN, q, r = d.blocks          # a regularized (positive definite) LQ problem: its step and feedback
    sol = lq.backward(Fz, W2 + 10.0 * np.eye(3)[None] * cost.h[:, None, None], q[:-1], r, PN, q[-1])
    Z, V = lq.forward(Fz, sol)
    G = sol.G
    off = {}
    for name, gain in (("K", K), ("G", G)):
        e = []
        for gamma in (1e-2, 5e-3):
            trial = Trajectory(xi.X + gamma * Z, xi.U + gamma * V)
            eta = project(model, cost.h, np.zeros(2), trial, gain)
            e.append(np.abs(eta.X - trial.X).max())
        assert e[0] > 0 and 3.5 < e[0] / e[1] < 4.5, (name, e)     # quadratic in gamma
        off[name] = e[0]
    assert abs(off["K"] - off["G"]) > 1e-3 * off["K"]                # the feedback matters at second order


def test_the_newton_direction_carries_its_riccati_feedback():
    """Where the second-order model is positive definite the direction's feedback is the LQ problem's G:
    the direction itself follows v_k = -G_k z_k - g_k."""
    model = pendulum()
    cost, init, reg = swing_problem()
    xi, Fz, K, d = _positive_definite_iterate(model, cost, reg, init)
    assert d.kind == SECOND_ORDER and d.feedback is not None and d.feedback.shape == (N - 1, 1, 2)
    W2, PN, q, r = d.blocks
    sol = lq.backward(Fz, W2, q[:-1], r, PN, q[-1])
    np.testing.assert_allclose(d.feedback, sol.G, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.zeta.U, -np.einsum("kij,kj->ki", sol.G, d.zeta.X[:-1]) - sol.g, atol=1e-10)
    assert np.abs(d.feedback - K).max() > 1e-3          # not the regulator


def _positive_definite_iterate(model, cost, reg, init):
    xi, Fz, K, d = newton_direction(model, cost, reg, init)
    for _ in range(6):           # a few iterations from the start, until the model is positive definite
        if d.kind == SECOND_ORDER:
            return xi, Fz, K, d
        xi = pronto(model, cost, np.zeros(2), xi, reg, ProntoOptions(max_iter=1, fallback="lm")).traj
        _, Fz = model.linearize(cost.h, xi.X[:-1], xi.U)
        K = lqr_gains(Fz, cost.h, reg)
        d = search_direction(model, cost, xi, Fz, K, fallback="lm")
    raise AssertionError("no positive definite iterate")


def test_the_solver_projects_newton_and_lm_trials_with_the_lq_feedback():
    """The accepted trajectory is P(xi + gamma zeta) with the direction's G ("lq"), or with K ("regulator")."""
    model = pendulum()
    cost, init, reg = swing_problem()
    xi, Fz, K, d = _positive_definite_iterate(model, cost, reg, init)
    for fb, gain in (("lq", d.feedback), ("regulator", K)):
        res = pronto(model, cost, np.zeros(2), xi, reg, ProntoOptions(max_iter=1, fallback="lm", trial_feedback=fb))
        rec = res.log[0]
        assert rec.direction == SECOND_ORDER and rec.step > 0
        want = project(model, cost.h, np.zeros(2), Trajectory(xi.X + rec.step * d.zeta.X, xi.U + rec.step * d.zeta.U),
                       gain)
        np.testing.assert_allclose(res.traj.X, want.X, rtol=0, atol=1e-12)
    # a Levenberg-Marquardt step: its trial projected with the regularized problem's own feedback
    xi, Fz, K, d = newton_direction(model, cost, reg, init)
    W2, PN, q, r = d.blocks
    st = lm_step(model, cost, np.zeros(2), xi, cost.value(xi.X, xi.U), Fz, K, W2, PN, q, r, LmState(), feedback="lq")
    assert st is not None and st.lam > 0
    D = np.zeros_like(W2)
    D[:, 2:, 2:] = cost.h[:, None, None]
    G = lq.backward(Fz, W2 + st.lam * D, q[:-1], r, PN, q[-1]).G
    want = project(model, cost.h, np.zeros(2), xi + st.zeta, G)
    np.testing.assert_allclose(st.result.traj.X, want.X, rtol=0, atol=1e-12)
    other = project(model, cost.h, np.zeros(2), xi + st.zeta, K)
    assert np.abs(other.X - want.X).max() > 1e-6


@pytest.mark.parametrize("fallback", ["lm", "lm-best", "best"])
def test_lq_trial_feedback_converges_with_newton_tail(fallback):
    """From an indefinite start (u near the saturation) both feedbacks converge to the same optimum, the
    default ("lq") with a quadratically converging exact-Newton tail."""
    model = pendulum()
    cost, init, reg = swing_problem()
    out = {}
    for fb in ("lq", "regulator"):
        res = pronto(model, cost, np.zeros(2), init, reg,
                     ProntoOptions(tol=1e-14, max_iter=40, fallback=fallback, trial_feedback=fb))
        assert res.converged, (fb, res.status)
        out[fb] = res
    lqr = out["lq"]
    assert lqr.cost == pytest.approx(out["regulator"].cost, rel=1e-8)
    tail = lqr.log[-3:]
    assert all(r.direction == SECOND_ORDER for r in tail)
    dg = [-r.dg_zeta for r in tail]
    assert dg[2] < dg[1] ** 1.5 and dg[1] < dg[0] ** 1.5, dg


def test_trial_feedback_is_validated():
    with pytest.raises(ValueError, match="trial_feedback must be one of"):
        ProntoOptions(trial_feedback="optimal")
    model = pendulum()
    cost, init, reg = swing_problem()
    xi, Fz, K, d = newton_direction(model, cost, reg, init)
    W2, PN, q, r = d.blocks
    with pytest.raises(ValueError, match="feedback must be"):
        lm_step(model, cost, np.zeros(2), xi, cost.value(xi.X, xi.U), Fz, K, W2, PN, q, r, LmState(), feedback="G")
