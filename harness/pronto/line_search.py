"""Armijo backtracking on g(xi + gamma zeta) = h(P(xi + gamma zeta)), then the projection.

Accept the first gamma in gamma_0, beta gamma_0, beta^2 gamma_0, ... (gamma_0 = 1, or with a barrier the
fraction-to-the-boundary step of barrier.BarrierCost.max_step) with g(xi + gamma zeta) <= g(xi) + c gamma Dg.zeta;
a projection that leaves the model's domain (or, with constraints, fails a guard) counts as g = +inf, and
so does, with a barrier cost (barrier.py) and a strictly feasible trajectory xi, a trial whose projection
is not strictly feasible: once inside the constraints the iterates stay inside (an interior method; only
an infeasible initial trajectory lets the approximate barrier's continuation below delta be used).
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


def trial_cost(model: DiscreteModel, cost, x0: np.ndarray, trial: Trajectory, K: np.ndarray, constraints=None,
               keep_feasible: bool = False) -> tuple[Trajectory | None, float]:
    """(P(trial), g(P(trial))), or (None, inf) if the projection left the domain, or (keep_feasible) the
    barrier's strict feasibility."""
    try:
        eta = project(model, cost.h, x0, trial, K, constraints)
    except ProjectionError:
        return None, np.inf
    if keep_feasible and not cost.feasible(eta.X, eta.U):
        return None, np.inf
    return eta, cost.value(eta.X, eta.U)


def starts_feasible(cost, traj: Trajectory) -> bool:
    """With a barrier cost: whether traj is strictly feasible (the line searches then keep it so)."""
    return hasattr(cost, "feasible") and cost.feasible(traj.X, traj.U)


def armijo(model: DiscreteModel, cost: LeastSquaresCost, x0: np.ndarray, traj: Trajectory, g0: float,
           zeta: Trajectory, dg: float, K: np.ndarray, *, c: float = 0.4, beta: float = 0.7,
           max_backtracks: int = 30, constraints=None) -> LineSearchResult:
    gamma, failures = 1.0, 0
    keep = starts_feasible(cost, traj)
    if keep:     # fraction to the boundary: start where the linearized constraints keep (1 - tau) c
        gamma = cost.max_step(traj, zeta) or 1.0
    for j in range(max_backtracks + 1):
        trial = Trajectory(traj.X + gamma * zeta.X, traj.U + gamma * zeta.U)
        eta, g = trial_cost(model, cost, x0, trial, K, constraints, keep)
        if eta is None:
            failures += 1
        if np.isfinite(g) and g <= g0 + c * gamma * dg:
            return LineSearchResult(gamma, eta, g, j, failures)
        gamma *= beta
    return LineSearchResult(0.0, None, g0, max_backtracks + 1, failures)
