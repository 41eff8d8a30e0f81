"""The projection operator P of (19): x' = f(x, u), x(0) = x0, u = mu + K (alpha - x).

P maps a state-input curve xi = (alpha, mu) to a trajectory eta = (x, u) of the system; a curve
that is already a trajectory is a fixed point. Integrated with the RK4 map, the input held over
each grid interval, through the model (the FMU).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import DiscreteModel, ModelEvaluationError


@dataclass
class Trajectory:
    """States at t_0..t_N and held inputs on [t_k, t_{k+1}), k < N."""

    X: np.ndarray  # (N+1, nx)
    U: np.ndarray  # (N, nu)

    def __add__(self, other: "Trajectory") -> "Trajectory":
        return Trajectory(self.X + other.X, self.U + other.U)

    def scaled(self, gamma: float) -> "Trajectory":
        return Trajectory(gamma * self.X, gamma * self.U)


class ProjectionError(RuntimeError):
    """The closed-loop integration left the model's domain."""


def project(model: DiscreteModel, h: np.ndarray, x0: np.ndarray, curve: Trajectory, K: np.ndarray,
            constraints=None) -> Trajectory:
    """eta = P(curve): equation (19) with (alpha, mu) = (curve.X, curve.U). With a barrier.ConstraintSet,
    the tracking law is saturated to its input bounds and its guards are checked at every stage point
    (a failed guard is a ProjectionError; the model is not evaluated outside them)."""
    n = len(h)
    if curve.X.shape != (n + 1, model.nx) or curve.U.shape[0] < n or curve.U.shape[1] != model.nu:
        raise ValueError(f"curve shapes {curve.X.shape}, {curve.U.shape} do not match a grid of {n + 1} points")
    if K.shape != (n, model.nu, model.nx):
        raise ValueError(f"gain shape {K.shape} does not match ({n}, {model.nu}, {model.nx})")
    try:
        if constraints is None:
            X, U = model.project(h, np.asarray(x0, float), curve.X, curve.U[:n], K)
        else:
            X, U = model.project_constrained(h, np.asarray(x0, float), curve.X, curve.U[:n], K, constraints.u_lo,
                                             constraints.u_hi, constraints.guard_array())
    except ModelEvaluationError as exc:
        raise ProjectionError(str(exc)) from exc
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        raise ProjectionError("projection gave non-finite values")
    return Trajectory(X, U)


def dynamics_residual(model: DiscreteModel, h: np.ndarray, traj: Trajectory) -> float:
    """max_k |x_{k+1} - F(x_k, u_k)|: zero (to round-off) for a trajectory."""
    Xn = model.step_all(h, traj.X[:-1], traj.U[: len(h)])
    return float(np.abs(Xn - traj.X[1:]).max())
