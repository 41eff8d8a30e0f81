"""Armijo backtracking on g(xi + gamma zeta) = h(P(xi + gamma zeta)), then the projection.

Accept the first gamma in 1, beta, beta^2, ... with g(xi + gamma zeta) <= g(xi) + c gamma Dg.zeta;
a projection that leaves the model's domain counts as g = +inf.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cost import LeastSquaresCost
from .model import DiscreteModel
from .projection import ProjectionError, Trajectory, project


@dataclass
class LineSearchResult:
    gamma: float
    traj: Trajectory | None   # P(xi + gamma zeta), None if no step was accepted
    cost: float
    backtracks: int
    failures: int             # trial projections that left the model's domain


def armijo(model: DiscreteModel, cost: LeastSquaresCost, x0: np.ndarray, traj: Trajectory, g0: float,
           zeta: Trajectory, dg: float, K: np.ndarray, *, c: float = 0.4, beta: float = 0.7,
           max_backtracks: int = 30) -> LineSearchResult:
    gamma, failures = 1.0, 0
    for j in range(max_backtracks + 1):
        trial = Trajectory(traj.X + gamma * zeta.X, traj.U + gamma * zeta.U)
        try:
            eta = project(model, cost.h, x0, trial, K)
            g = cost.value(eta.X, eta.U)
        except ProjectionError:
            g, eta, failures = np.inf, None, failures + 1
        if np.isfinite(g) and g <= g0 + c * gamma * dg:
            return LineSearchResult(gamma, eta, g, j, failures)
        gamma *= beta
    return LineSearchResult(0.0, None, g0, max_backtracks + 1, failures)
