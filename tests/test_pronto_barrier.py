"""Constraints inside PRONTO (harness/pronto/barrier.py) and the Levenberg-Marquardt steps
(harness/pronto/trust_region.py), on small problems with known answers and a short LT-CAR section."""
from __future__ import annotations

import numpy as np
import pytest
from pronto_problems import linear_model, linear_quadratic_cost

from harness.fmi import DEFAULT_FMU
from harness.pronto.barrier import (
    LINEAR,
    WHEEL_SPEED,
    BarrierCost,
    Constraint,
    ConstraintSet,
    approximate_log_barrier,
    bounds_constraints,
)
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.model import OutsideConstraints, VectorizedModel
from harness.pronto.projection import Trajectory
from harness.pronto.regulator import RegulatorWeights
from harness.pronto.search_direction import SECOND_ORDER
from harness.pronto.solver import ProntoOptions, pronto
from harness.pronto.trust_region import REGULARIZED, update_lambda

needs_fmu = pytest.mark.skipif(not DEFAULT_FMU.is_file(), reason="build the FMU with `make fmu`")


def integrator():
    """x' = u."""
    return VectorizedModel(1, 1, lambda X, U: U.copy(),
                           lambda X, U: np.stack([np.zeros((len(X), 1)), np.ones((len(X), 1))], axis=2))


def saturating_model():
    """x' = sin(u): d2f/du2 = -sin(u), the second-order model indefinite near u = pi/2."""
    return VectorizedModel(1, 1, lambda X, U: np.sin(U),
                           lambda X, U: np.stack([np.zeros((len(X), 1)), np.cos(U)], axis=2))


def test_approximate_barrier_is_c2_and_exact_above_delta():
    d = 0.1
    c = np.array([d - 1e-9, d + 1e-9, 0.5, -1.0])
    b, d1, d2 = approximate_log_barrier(c, d)
    np.testing.assert_allclose(b[:2], -np.log(d), atol=1e-7)
    np.testing.assert_allclose(d1[:2], -1 / d, rtol=1e-6)
    np.testing.assert_allclose(d2[:2], 1 / d**2, rtol=1e-6)
    assert b[2] == pytest.approx(-np.log(0.5)) and np.isfinite(b[3])
    assert np.isinf(approximate_log_barrier(np.array([0.0]), 0.0)[0][0])


def test_constraint_derivatives_match_finite_differences():
    rng = np.random.default_rng(1)
    Z = rng.normal(size=(5, 4)) + np.array([10.0, 0.5, 0.2, 0.3])
    c = Constraint("wheel", WHEEL_SPEED, 0, 1.0, 2.0, ia=3, i2=1, i3=2, lever=2.5)
    val, G, H = c.derivatives(Z)
    for j in range(4):
        e = np.zeros(4)
        e[j] = 1e-6
        vp, Gp, _ = c.derivatives(Z + e)
        vm, Gm, _ = c.derivatives(Z - e)
        np.testing.assert_allclose(G[:, j], (vp - vm) / 2e-6, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(H[:, :, j], (Gp - Gm) / 2e-6, rtol=1e-5, atol=1e-7)


def test_constrained_projection_saturates_inputs_and_stops_at_a_guard():
    model = integrator()
    h = np.full(10, 0.1)
    K = np.zeros((10, 1, 1))
    cs = ConstraintSet(1, 1, [-0.5], [0.5], guards=(Constraint("x >= -0.2", LINEAR, 0, -0.2),))
    X, U = model.project_constrained(h, np.zeros(1), np.zeros((11, 1)), np.full((10, 1), 3.0), K,
                                     cs.u_lo, cs.u_hi, cs.guard_array())
    assert np.all(U == 0.5) and X[-1, 0] == pytest.approx(0.5)
    with pytest.raises(OutsideConstraints) as exc:     # x' = -0.5 crosses x = -0.2 in the 5th interval
        model.project_constrained(h, np.zeros(1), np.zeros((11, 1)), np.full((10, 1), -3.0), K,
                                  cs.u_lo, cs.u_hi, cs.guard_array())
    assert exc.value.k == 4


def test_barrier_converges_to_the_constrained_optimum_keeping_feasibility():
    """x' = u, u <= 0.5, tracking x_d = 2 t with a light input weight: the unconstrained optimum has
    u near 2, the constrained one u = 0.5 on the whole horizon (more u always lowers the cost). Every
    iterate stays strictly feasible, the barrier parameter decreases to its minimum, and the result is
    the constrained optimum to the barrier's perturbation (eps_min / (d cost / du))."""
    model = integrator()
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, 2 * t[:, None], np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    cs = bounds_constraints(1, 1, [-0.5], [0.5])
    margins = []     # the bound's margin at every iterate (the gradients are evaluated once at each)
    original = BarrierCost.gradients

    def recording(self, X, U):
        margins.append(float((0.5 - U).min()))
        return original(self, X, U)

    opts = ProntoOptions(tol=1e-12, fallback="lm", constraints=cs, max_iter=60, barrier_eps0=1e-3,
                         barrier_eps_min=1e-8)
    BarrierCost.gradients = recording
    try:
        res = pronto(model, cost, np.zeros(1), Trajectory(np.zeros((51, 1)), np.zeros((50, 1))),
                     RegulatorWeights(np.eye(1), np.eye(1)), opts)
    finally:
        BarrierCost.gradients = original
    assert res.converged, res.status
    assert len(margins) > res.iterations and min(margins) > 0
    assert res.barrier_eps == 1e-8
    assert np.all(res.traj.U < 0.5) and np.abs(res.traj.U - 0.5).max() < 1e-4
    eps_notes = [r.note for r in res.log if "barrier parameter decreased" in r.note]
    values = [float(n.split("decreased to ")[1].split()[0].rstrip(";")) for n in eps_notes]
    assert len(values) >= 2 and all(b < a for a, b in zip(values, values[1:]))
    # unconstrained, the same problem goes well beyond the bound
    free = pronto(model, cost, np.zeros(1), Trajectory(np.zeros((51, 1)), np.zeros((50, 1))),
                  RegulatorWeights(np.eye(1), np.eye(1)), ProntoOptions(tol=1e-12))
    assert free.traj.U.max() > 1.5


def test_barrier_cost_gradient_matches_finite_differences():
    t = np.linspace(0.0, 1.0, 11)
    base = LeastSquaresCost(t, np.zeros((11, 1)), np.zeros((11, 1)), [[1.0]], [[0.1]], [[1.0]])
    cost = BarrierCost(base, bounds_constraints(1, 1, [-1.0], [1.0]), 1e-2, 0.05)
    rng = np.random.default_rng(0)
    X, U = rng.normal(size=(11, 1)), rng.uniform(-0.99, 0.99, (10, 1))
    q, r = cost.gradients(X, U)
    for k in (0, 3, 9):
        e = np.zeros_like(U)
        e[k, 0] = 1e-7
        fd = (cost.value(X, U + e) - cost.value(X, U - e)) / 2e-7
        assert r[k, 0] == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_lambda_update_follows_the_ratio():
    assert update_lambda(1.0, 1.0) == pytest.approx(1 / 3)        # model agrees: smaller
    assert update_lambda(1.0, 0.5) == pytest.approx(1.0)          # half: unchanged
    assert update_lambda(1.0, 0.01) > 1.9                         # poor agreement: about twice


def test_lm_steps_where_indefinite_exact_newton_where_positive_definite():
    """x' = sin u from u = 1.4 with a light input weight: the second-order model is indefinite at first,
    so the iterations are Levenberg-Marquardt steps (lambda > 0, ratio in the note, full or extended step); once it
    is positive definite they are exact Newton steps (no regularization) with quadratic convergence."""
    model = saturating_model()
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, np.zeros((51, 1)), np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    init = Trajectory(np.zeros((51, 1)), np.full((50, 1), 1.4))
    res = pronto(model, cost, np.zeros(1), init, RegulatorWeights(np.eye(1), np.eye(1)),
                 ProntoOptions(tol=1e-20, fallback="lm", max_iter=30))
    assert res.converged
    assert res.log[0].direction == REGULARIZED and res.log[0].shift > 0 and "ratio" in res.log[0].note
    assert all(r.step >= 1.0 for r in res.log if r.direction == REGULARIZED)   # full steps, or extended
    tail = res.log[-3:]
    assert all(r.direction == SECOND_ORDER and r.shift == 0.0 for r in tail)
    dg = [-r.dg_zeta for r in tail]
    assert dg[2] < dg[1] ** 1.5 and dg[1] < dg[0] ** 1.5, dg
    assert np.abs(res.traj.U).max() < 1e-8


def test_lm_best_compares_the_lm_step_with_the_first_order_direction():
    model = saturating_model()
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, np.zeros((51, 1)), np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    init = Trajectory(np.zeros((51, 1)), np.full((50, 1), 1.4))
    res = pronto(model, cost, np.zeros(1), init, RegulatorWeights(np.eye(1), np.eye(1)),
                 ProntoOptions(tol=1e-20, fallback="lm-best", max_iter=30))
    assert res.converged and np.abs(res.traj.U).max() < 1e-8
    assert "first-order" in res.log[0].note and "chosen over" in res.log[0].note
    assert res.log[-2].direction == SECOND_ORDER


def test_lm_keeps_exact_newton_on_a_positive_definite_problem():
    """A linear-quadratic problem: one exact Newton step, never a regularized one."""
    model, cost = linear_model(), linear_quadratic_cost()
    res = pronto(model, cost, np.zeros(2), Trajectory(np.zeros((101, 2)), np.zeros((100, 1))),
                 RegulatorWeights(np.eye(2), np.eye(1)), ProntoOptions(tol=1e-12, fallback="lm"))
    assert res.converged and res.iterations == 1 and res.log[0].direction == SECOND_ORDER
    assert res.log[0].step == 1.0 and res.log[0].shift == 0.0


@needs_fmu
def test_vehicle_hairpin_section_beyond_the_fold_without_fmu_refusals():
    """A 60 m section of the hairpin circuit through the R 10 m hairpin at 11.2 m/s (desired a_lat
    12.5 m/s^2, beyond the LT-CAR fold near 11.06), started from the quasi-static curve: with the vehicle
    constraints the FMU refuses no evaluation (without them, 40 iterations of the same start with
    fallback="best" made it refuse 319 times), every iterate keeps |kappa| <= 1 (saturated) and the speed guards,
    and the cost decreases. (The
    steering limit is a barrier term only; this start steers beyond it, and 8 iterations do not bring it
    back inside.) (With trial_feedback="regulator" this start does not converge in 40 iterations with either
    fallback; with the default "lq" and fallback="lm" it converges in 21: see docs/pronto.md.)"""
    from harness.exploration import controlled_inputs, hairpin_circuit_path, quasi_static_curve
    from harness.exploration_studies import REG_Q, REG_R, TRACK_Q, TRACK_R, input_weights
    from harness.manoeuvres import constant_speed
    from harness.presets import resolve_car
    from harness.pronto.barrier import vehicle_constraints
    from harness.pronto.fmi_model import FmiModel
    from harness.quasi_static import QuasiStaticSolver
    car = resolve_car("sports")
    path = hairpin_circuit_path()
    k = np.flatnonzero(np.abs(path.kappa) > 0.099)
    s0 = float(path.s[k[0]]) - 20.0
    with QuasiStaticSolver(car, variant="lt2_car") as lt2:
        curve = quasi_static_curve("hairpin", path, constant_speed(path, 11.2), s0, s0 + 60.0, 0.05, lt2)
    names = controlled_inputs(car.driven_axle)
    model = FmiModel(parameters={**car.parameters, "variant": "lt_car"}, inputs=names)
    try:
        cols = [("delta", "kappa_front", "kappa_rear").index(n) for n in names]
        R = input_weights(TRACK_R, names, car.driven_axle)
        cost = LeastSquaresCost(curve.t, curve.xd, curve.ud[:, cols], TRACK_Q, R, TRACK_Q)
        reg = RegulatorWeights(REG_Q, input_weights(REG_R, names, car.driven_axle))
        res = pronto(model, cost, curve.x0, Trajectory(curve.xd, curve.ud[:-1, cols]), reg,
                     ProntoOptions(tol=1e-7, max_iter=8, fallback="lm", constraints=vehicle_constraints))
        refusals = [m for s, m in model._log.messages if s >= 3]
        assert not refusals, refusals[:3]
        costs = [r.cost for r in res.log]
        # every step decreases g; a record whose barrier parameter was just decreased starts a new g
        same_eps = [(a.cost, b.cost) for a, b in zip(res.log, res.log[1:]) if "barrier parameter decreased" not in b.note]
        assert len(costs) == 9 and len(same_eps) >= 7 and all(b < a for a, b in same_eps) and costs[-1] < 0.1 * costs[0]
        m = res.constraint_margins
        assert m["kappa_rear >= -1"] >= 0 and m["kappa_rear <= 1"] >= 0, m        # saturated in the projection
        assert all(v > 0 for name, v in m.items() if "speed" in name or "v_x" in name), m   # the guards
    finally:
        model.close()



def test_the_record_at_the_iteration_cap_of_a_regularized_run_is_finite():
    """Stopped by max_iter while the model is still indefinite: the last record carries the previous step's
    Dg.zeta (no Levenberg-Marquardt direction is computed there), never NaN."""
    model = saturating_model()
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, np.zeros((51, 1)), np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    init = Trajectory(np.zeros((51, 1)), np.full((50, 1), 1.4))
    res = pronto(model, cost, np.zeros(1), init, RegulatorWeights(np.eye(1), np.eye(1)),
                 ProntoOptions(tol=1e-20, fallback="lm", max_iter=1))
    assert not res.converged and res.status == "maximum iterations"
    assert all(np.isfinite(r.dg_zeta) for r in res.log), [r.dg_zeta for r in res.log]
