"""Small PRONTO test problems shared by the PRONTO test modules (no FMU)."""
from __future__ import annotations

import numpy as np

from harness.pronto.barrier import LINEAR, Constraint, ConstraintSet
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.model import VectorizedModel
from harness.pronto.projection import Trajectory
from harness.pronto.regulator import RegulatorWeights


def linear_model() -> VectorizedModel:
    """x' = A x + B u, a damped oscillator driven by one input."""
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    return VectorizedModel(2, 1, lambda X, U: X @ A.T + U @ B.T,
                           lambda X, U: np.broadcast_to(np.hstack([A, B]), (len(X), 2, 3)).copy())


def linear_quadratic_cost() -> LeastSquaresCost:
    """Tracking (sin t, cos t) over [0, 5] s on 101 points with the linear model: an LQ problem."""
    t = np.linspace(0.0, 5.0, 101)
    return LeastSquaresCost(t, np.column_stack([np.sin(t), np.cos(t)]), np.zeros((101, 1)), np.diag([10.0, 1.0]),
                            [0.1], np.diag([5.0, 5.0]))


def input_limited_problem():
    """x' = u with the barrier constraint u <= 1, asked to follow x = 3 t from the curve x = 3 t, u = 0:
    (model, cost, constraints, initial curve, regulator). Tracked stiffly, the projection needs u near 3."""
    model = VectorizedModel(1, 1, lambda X, U: U.copy(),
                            lambda X, U: np.stack([np.zeros((len(X), 1)), np.ones((len(X), 1))], axis=2))
    t = np.linspace(0.0, 1.0, 51)
    cost = LeastSquaresCost(t, 3 * t[:, None], np.zeros((51, 1)), [[1.0]], [[1e-3]], [[1.0]])
    cs = ConstraintSet(1, 1, np.array([-np.inf]), np.array([np.inf]), (Constraint("u <= 1", LINEAR, 1, 1.0, 1.0, -1.0),))
    init = Trajectory(3 * t[:, None], np.zeros((50, 1)))
    reg = RegulatorWeights(np.array([[100.0]]), np.array([[1.0]]))
    return model, cost, cs, init, reg
