"""The trust-region fallback (harness/pronto/steihaug.py): the reduced second-order model over the tangent
space, truncated conjugate gradients, and fallback="tr" in the solver."""
import numpy as np
import pytest
from pronto_problems import input_limited_problem, linear_model, linear_quadratic_cost

from harness.pronto import lq
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.model import VectorizedModel
from harness.pronto.projection import Trajectory
from harness.pronto.regulator import RegulatorWeights, lqr_gains
from harness.pronto.search_direction import SECOND_ORDER, _quadratic
from harness.pronto.solver import ProntoOptions, pronto
from harness.pronto.steihaug import TRUST_REGION, Preconditioner, ReducedModel, TrOptions, steihaug


def _problem(seed: int, indefinite: bool):
    """A random LQ problem (n stages, 3 states, 2 inputs); indefinite: input blocks with negative curvature."""
    rng = np.random.default_rng(seed)
    n, nx, nu = 40, 3, 2
    Fz = np.concatenate([np.eye(nx) + 0.1 * rng.normal(size=(n, nx, nx)), 0.3 * rng.normal(size=(n, nx, nu))], axis=2)
    L = rng.normal(size=(n, nx + nu, nx + nu))
    W = np.einsum("kij,klj->kil", L, L) * 0.1 + np.eye(nx + nu) * 0.05
    if indefinite:
        W[:, nx:, nx:] -= 2.0 * np.eye(nu)
    PN = np.eye(nx)
    q, r = rng.normal(size=(n + 1, nx)), rng.normal(size=(n, nu))
    return Fz, W, PN, q, r


def test_reduced_model_matches_the_stagewise_quadratic():
    Fz, W, PN, q, r = _problem(0, indefinite=True)
    red = ReducedModel(Fz, W, PN, q, r)
    V = np.random.default_rng(1).normal(size=r.shape)
    Z = red.states(V)
    n = len(r)
    assert np.sum(red.b * V) == pytest.approx(np.sum(q[:n] * Z[:-1]) + q[n] @ Z[-1] + np.sum(r * V), rel=1e-12)
    assert np.sum(V * red.hess(V)) == pytest.approx(_quadratic(W, PN, Z, V), rel=1e-10)
    V2 = np.random.default_rng(2).normal(size=r.shape)
    assert np.sum(V2 * red.hess(V)) == pytest.approx(np.sum(V * red.hess(V2)), rel=1e-10)   # symmetric


def test_conjugate_gradients_reach_the_newton_step_of_a_positive_definite_model():
    """With a large radius and the Gauss-Newton-like preconditioner, the truncated CG ends at the Riccati
    solution of the same (positive definite) LQ problem; with a small radius it stops on the boundary."""
    Fz, W, PN, q, r = _problem(3, indefinite=False)
    n = len(r)
    sol = lq.backward(Fz, W, q[:n], r, PN, q[n])
    _, V_newton = lq.forward(Fz, sol)
    red = ReducedModel(Fz, W, PN, q, r)
    Wp = W.copy()
    Wp[:, 3:, 3:] += np.eye(2)          # a different positive definite preconditioner
    prec = Preconditioner(Fz, Wp, PN)
    V, how, its, _ = steihaug(red, prec, 1e9, 1e-10, 200)
    assert how == "converged" and np.abs(V - V_newton).max() < 1e-6 * np.abs(V_newton).max()
    V, how, _, norm = steihaug(red, prec, 0.1, 1e-10, 200)
    assert how == "boundary" and norm == 0.1
    Pv = np.sum(V * (ReducedModel(Fz, Wp, PN, q, r).hess(V)))
    assert np.sqrt(Pv) == pytest.approx(0.1, rel=1e-6)           # the radius is the preconditioner's norm
    assert np.sum(red.b * V) + 0.5 * np.sum(V * red.hess(V)) < 0


def test_conjugate_gradients_follow_negative_curvature_to_the_boundary():
    Fz, W, PN, q, r = _problem(4, indefinite=True)
    n = len(r)
    with pytest.raises(lq.NotPositiveDefinite):
        lq.backward(Fz, W, q[:n], r, PN, q[n])
    red = ReducedModel(Fz, W, PN, q, r)
    Wp = W.copy()
    Wp[:, 3:, 3:] += 10.0 * np.eye(2)
    V, how, _, norm = steihaug(red, Preconditioner(Fz, Wp, PN), 2.0, 1e-8, 200)
    assert how in ("negative curvature", "boundary") and norm == 2.0
    assert np.sum(red.b * V) + 0.5 * np.sum(V * red.hess(V)) < 0


def test_trust_region_fallback_then_exact_newton_steps():
    """x' = sin u from u = 1.4 with a light input weight (indefinite at first): trust-region steps (ratio
    in the note), then exact Newton steps with quadratic convergence."""
    model = VectorizedModel(1, 1, lambda X, U: np.sin(U),
                            lambda X, U: np.stack([np.zeros((len(X), 1)), np.cos(U)], axis=2))
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, np.zeros((51, 1)), np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    init = Trajectory(np.zeros((51, 1)), np.full((50, 1), 1.4))
    for fallback in ("tr", "tr-best"):
        res = pronto(model, cost, np.zeros(1), init, RegulatorWeights(np.eye(1), np.eye(1)),
                     ProntoOptions(tol=1e-20, fallback=fallback, max_iter=30))
        assert res.converged and np.abs(res.traj.U).max() < 1e-8, (fallback, res.status)
        assert "not positive definite" in res.log[0].note and res.log[0].dg_zeta < 0
        if fallback == "tr":
            assert res.log[0].direction == TRUST_REGION and "ratio actual/predicted" in res.log[0].note
        tail = res.log[-3:]
        assert all(r.direction == SECOND_ORDER and r.shift == 0.0 for r in tail)
        dg = [-r.dg_zeta for r in tail]
        assert dg[2] < dg[1] ** 1.5 and dg[1] < dg[0] ** 1.5, dg


def test_iterations_keep_the_regulator_scale_of_the_initial_projection():
    """regulator_from_initial: K of the iterations is designed with Q, P1 scaled as in the initial projection."""
    model, cost = linear_model(), linear_quadratic_cost()
    reg = RegulatorWeights(np.eye(2), np.eye(1), np.eye(2))
    init = Trajectory(np.zeros((101, 2)), np.zeros((100, 1)))
    for from_initial, s in ((False, 1.0), (True, 0.1)):
        res = pronto(model, cost, np.zeros(2), init, reg,
                     ProntoOptions(tol=1e-12, initial_regulator_scales=(0.1,), regulator_from_initial=from_initial))
        assert res.converged
        _, Fz = model.linearize(cost.h, res.traj.X[:-1], res.traj.U)
        K = lqr_gains(Fz, cost.h, RegulatorWeights(s * reg.Q, reg.R, s * reg.P1))
        assert np.abs(res.K - K).max() < 1e-12


def test_bad_trust_region_options_are_errors():
    with pytest.raises(ValueError, match="preconditioner"):
        TrOptions(preconditioner="none")
    with pytest.raises(ValueError, match="trust-region"):
        TrOptions(cg_rtol=0.0)


def test_indefinite_scaling_regularizes_only_the_negative_curvature_of_the_input_blocks():
    """LmOptions.scaling="indefinite": D_k = h_k times the projector onto the negative eigenvectors of the
    stage's input block; zero where that block is positive semidefinite."""
    from harness.pronto.trust_region import scaling_blocks
    Fz, W, PN, q, r = _problem(5, indefinite=False)
    n, nx = len(r), 3
    t = np.linspace(0.0, 2.0, n + 1)
    cost = LeastSquaresCost(t, np.zeros((n + 1, nx)), np.zeros((n + 1, 2)), np.eye(nx), np.eye(2), np.eye(nx))
    W2 = W.copy()
    W2[7, nx:, nx:] = [[1.0, 0.0], [0.0, -3.0]]
    D, DN = scaling_blocks(cost, None, nx, "indefinite", W2)
    expect = np.zeros_like(W)
    expect[7, nx + 1, nx + 1] = cost.h[7]
    assert np.abs(D - expect).max() < 1e-12 and not np.any(DN)
    lam = 3.0 / cost.h[7] + 1.0        # lifts exactly that eigenvalue above zero, nothing else changes
    assert np.all(np.linalg.eigvalsh((W2 + lam * D)[7, nx:, nx:]) > 0)
    assert np.array_equal((W2 + lam * D)[:7], W2[:7])


def test_conjugate_gradients_at_a_zero_gradient_take_no_step():
    Fz, W, PN, q, r = _problem(6, indefinite=True)
    red = ReducedModel(Fz, W, PN, np.zeros_like(q), np.zeros_like(r))
    Wp = W.copy()
    Wp[:, 3:, 3:] += 10.0 * np.eye(2)
    V, how, its, norm = steihaug(red, Preconditioner(Fz, Wp, PN), 1.0, 1e-8, 50)
    assert how == "zero gradient" and its == 0 and norm == 0.0 and not np.any(V)


def test_initial_feasible_takes_the_stiffest_regulator_whose_projection_is_strictly_feasible():
    """x' = u with the barrier constraint u <= 1 (not saturated), started from the curve x = 3 t, u = 0:
    tracked stiffly, the projection needs u near 3; with initial_feasible the initial projection falls back
    to the first regulator scale whose projection keeps u < 1 (here 0.001), and says so."""
    model, cost, cs, init, reg = input_limited_problem()
    notes = {}
    for feasible in (False, True):
        res = pronto(model, cost, np.zeros(1), init, reg,
                     ProntoOptions(tol=1e-10, constraints=cs, max_iter=2, initial_feasible=feasible,
                                   initial_margin=0.0))
        notes[feasible] = res.log[0].note
    assert "scaled by" not in notes[False]
    assert "scaled by 0.001 (stiffer projections left the model's domain or the constraints)" in notes[True]


def test_initial_margin_asks_the_initial_projection_to_stay_that_far_inside():
    """The same start with initial_margin: no scale keeps u <= 1 - 0.9 (u exceeds 0.1 even at scale 0.001:
    checked below), so the first projection inside the model's domain is taken, and the log says so."""
    from harness.pronto.barrier import BarrierCost
    model, cost, cs, init, reg = input_limited_problem()
    res = pronto(model, cost, np.zeros(1), init, reg,
                 ProntoOptions(tol=1e-10, constraints=cs, max_iter=0, initial_regulator_scales=(0.001,)))
    assert 0 < BarrierCost(cost, cs, 1e-4, 0.0).margin(res.traj.X, res.traj.U) < 0.9
    res = pronto(model, cost, np.zeros(1), init, reg,
                 ProntoOptions(tol=1e-10, constraints=cs, max_iter=1, initial_feasible=True, initial_margin=0.9))
    assert "no initial projection strictly feasible" in res.log[0].note and "scaled by" not in res.log[0].note
    with pytest.raises(ValueError, match="initial_margin"):
        ProntoOptions(initial_margin=-1.0)
