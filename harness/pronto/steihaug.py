"""Trust-region steps where the second-order model is indefinite (fallback="tr"): truncated conjugate
gradients (Steihaug-Toint) on the second-order model over the tangent space.

The tangent space z_{k+1} = A_k z_k + B_k v_k, z_0 = 0, is parametrized by the inputs v, so the model
m(v) = Dg.zeta + 1/2 zeta^T M zeta (M the exact second variation, search_direction.py) is a quadratic in v
with gradient b_k = r_k + B_k^T p_{k+1} (p the open-loop costate of (q, qN)) and Hessian H (the reduced
second variation). H is never formed: H v is one forward sweep (z from v), the stage products
M_k [z_k; v_k] and one costate sweep, linear in the number of grid points.

Preconditioner and metric: a positive definite LQ problem with stage Hessians Wp (the second-order model
plus lambda D, D = h_k I on the input blocks, lambda the smallest of the Levenberg-Marquardt grid
lambda_min * 4^j whose Riccati sweep succeeds; or the cost's Gauss-Newton blocks); its Riccati solve
applies P^{-1}. The first conjugate-gradient step is the Levenberg-Marquardt step (trust_region.py) at
that lambda, cut at the model's minimum along it; the later ones add the Newton components of the
second-order model that the regularization damped, until the residual is small (an inexact Newton step),
the P-norm of the step reaches the radius Delta, or a direction of negative curvature of M appears (then
the step follows it to the boundary). Every iterate decreases the model, so zeta is a descent direction.

The step is judged by rho = actual / predicted decrease (predicted by the exact second-order model);
rho >= eta accepts it; Delta shrinks after a poor ratio and grows after a good one whose step reached
the boundary (Nocedal & Wright, Algorithm 4.1). A rejected step re-runs the conjugate gradients with the
smaller radius (sweeps only, no new second derivatives).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import lq
from .line_search import LineSearchResult, starts_feasible, trial_cost
from .projection import Trajectory
from .trust_region import LmStep, scaling_blocks

TRUST_REGION = "second-order-trust-region"


@dataclass
class TrState:
    radius: float = 0.0   # the trust-region radius in the preconditioner's norm (0: none yet)
    lam: float = 0.0      # the last preconditioner lambda


@dataclass
class TrOptions:
    preconditioner: str = "lm"   # "lm": the second-order model + lambda D; "gauss-newton": the cost's blocks
    scaling: str = "identity"    # of D (trust_region.scaling_blocks): "identity", "cost" or "indefinite"
    lam_min: float = 1e-3
    lam_max: float = 1e10
    eta: float = 1e-4            # smallest accepted ratio of actual to predicted decrease
    cg_rtol: float = 1e-3        # relative residual (P^{-1} norm) ending the conjugate gradients
    cg_max: int = 60
    max_trials: int = 12         # projections per iteration
    grow: float = 2.5
    init_radius: float = 1.0

    def __post_init__(self) -> None:
        if self.preconditioner not in ("lm", "gauss-newton"):
            raise ValueError(f"preconditioner must be 'lm' or 'gauss-newton', got {self.preconditioner!r}")
        if not (0 < self.lam_min <= self.lam_max and 0 < self.eta < 0.25 and 0 < self.cg_rtol < 1
                and self.cg_max >= 1 and self.max_trials >= 1 and self.grow > 1):
            raise ValueError("invalid trust-region options")


class ReducedModel:
    """The second-order model over the tangent space in the input coordinates v (n, nu)."""

    def __init__(self, Fz: np.ndarray, W2: np.ndarray, PN: np.ndarray, q: np.ndarray, r: np.ndarray):
        self.Fz, self.W2, self.PN = Fz, W2, PN
        self.n, self.nx, nz = Fz.shape
        self.nu = nz - self.nx
        self.zeroK = np.zeros((self.n, self.nu, self.nx))
        self.q, self.r = q, r
        self.b = self._adjoint(q[:self.n], r, q[self.n])

    def _adjoint(self, qz: np.ndarray, rv: np.ndarray, qN: np.ndarray) -> np.ndarray:
        p = lq.costate(self.Fz, self.zeroK, qz, rv, qN)
        return rv + np.einsum("kij,ki->kj", self.Fz[:, :, self.nx:], p[1:])

    def states(self, V: np.ndarray) -> np.ndarray:
        Z, _ = lq.forward(self.Fz, lq.LqSolution(self.zeroK, -V, None, None))
        return Z

    def hess(self, V: np.ndarray) -> np.ndarray:
        Z = self.states(V)
        Y = np.einsum("kij,kj->ki", self.W2, np.hstack([Z[:-1], V]))
        return self._adjoint(Y[:, :self.nx], Y[:, self.nx:], self.PN @ Z[-1])


class Preconditioner:
    """v = P^{-1} res by a Riccati solve of the positive definite LQ problem with stage Hessians Wp."""

    def __init__(self, Fz: np.ndarray, Wp: np.ndarray, PNp: np.ndarray):
        self.Fz, self.Wp, self.PNp = Fz, Wp, PNp
        n, nx, _ = Fz.shape
        self.zq, self.zN = np.zeros((n, nx)), np.zeros(nx)
        lq.backward(Fz, Wp, self.zq, np.zeros((n, Fz.shape[2] - nx)), PNp, self.zN)   # NotPositiveDefinite

    def solve(self, res: np.ndarray) -> np.ndarray:
        sol = lq.backward(self.Fz, self.Wp, self.zq, -res, self.PNp, self.zN)
        return lq.forward(self.Fz, sol)[1]


def _boundary(xPx: float, xPd: float, dPd: float, radius: float) -> float:
    """tau >= 0 with ||x + tau d||_P = radius."""
    disc = xPd * xPd + dPd * (radius * radius - xPx)
    return (-xPd + np.sqrt(max(disc, 0.0))) / dPd


def steihaug(model: ReducedModel, prec: Preconditioner, radius: float, rtol: float,
             max_iter: int) -> tuple[np.ndarray, str, int, float]:
    """Truncated preconditioned conjugate gradients on min b.v + 1/2 v^T H v, ||v||_P <= radius:
    (v, how it ended, iterations, ||v||_P)."""
    x = np.zeros_like(model.b)
    res = model.b.copy()
    y = prec.solve(res)
    d = -y
    ry = float(np.sum(res * y))
    ry0 = ry
    if not ry0 > 0:               # a stationary point of the model's linear part: no step
        return x, "zero gradient", 0, 0.0
    xPx, xPd, dPd = 0.0, 0.0, ry
    for j in range(max_iter):
        Hd = model.hess(d)
        kappa = float(np.sum(d * Hd))
        if kappa <= 0:
            tau = _boundary(xPx, xPd, dPd, radius)
            return x + tau * d, "negative curvature", j + 1, radius
        alpha = ry / kappa
        xPx_new = xPx + 2 * alpha * xPd + alpha * alpha * dPd
        if xPx_new >= radius * radius:
            tau = _boundary(xPx, xPd, dPd, radius)
            return x + tau * d, "boundary", j + 1, radius
        x = x + alpha * d
        xPx = xPx_new
        res = res + alpha * Hd
        y = prec.solve(res)
        ry_new = float(np.sum(res * y))
        if ry_new <= rtol * rtol * ry0:
            return x, "converged", j + 1, float(np.sqrt(xPx))
        beta = ry_new / ry
        xPd = beta * (xPd + alpha * dPd)
        dPd = ry_new + beta * beta * dPd
        d = -y + beta * d
        ry = ry_new
    return x, "iteration limit", max_iter, float(np.sqrt(xPx))


def tr_step(model, cost, x0, traj: Trajectory, g0: float, Fz, K, W2, PN, q, r, state: TrState,
            opts: TrOptions | None = None, constraints=None) -> LmStep | None:
    """The accepted trust-region step from traj, or None if none was found within max_trials."""
    from .search_direction import _quadratic
    opts = opts or TrOptions()
    n, nx, nz = Fz.shape
    red = ReducedModel(Fz, W2, PN, q, r)
    sweeps = 0
    if opts.preconditioner == "lm":
        D, DN = scaling_blocks(cost, traj, nx, opts.scaling, W2)
        if not np.any(D):
            D, DN = scaling_blocks(cost, traj, nx)
        lam = max(state.lam / 4.0, opts.lam_min)
        prec = None
        while lam <= opts.lam_max:
            sweeps += 1
            try:
                prec = Preconditioner(Fz, W2 + lam * D, PN + lam * DN)
                break
            except lq.NotPositiveDefinite:
                lam *= 4.0
        if prec is None:
            return None
        state.lam = lam
        what = f"preconditioner model + {lam:.3g} D"
    else:
        W, PNw = cost.hessian_blocks(traj.X, traj.U)
        prec = Preconditioner(Fz, W, PNw)
        what = "Gauss-Newton preconditioner"
    if state.radius > 0:
        radius = state.radius
    else:   # first: the P-norm of the preconditioned gradient step (at "lm", the LM step) times init_radius
        radius = opts.init_radius * float(np.sqrt(np.sum(red.b * prec.solve(red.b))))
    keep = starts_feasible(cost, traj)
    trials = failures = 0
    while trials < opts.max_trials:
        V, how, cg_its, norm = steihaug(red, prec, radius, opts.cg_rtol, opts.cg_max)
        Z = red.states(V)
        if keep:    # fraction to the boundary of the barrier's linearized constraints (as the Armijo search)
            frac = cost.max_step(traj, Trajectory(Z, V)) or 1.0
            if frac < 1.0:
                Z, V, norm, how = frac * Z, frac * V, frac * norm, how + f", cut to {frac:.3g} (fraction to the boundary)"
        dg = float(np.sum(q[:n] * Z[:-1]) + q[n] @ Z[-1] + np.sum(r * V))
        d2 = _quadratic(W2, PN, Z, V)
        pred = -(dg + 0.5 * d2)
        if not (dg < 0 and pred > 0):
            return None
        trials += 1
        eta, g1 = trial_cost(model, cost, x0, Trajectory(traj.X + Z, traj.U + V), K, constraints, keep)
        failures += eta is None
        rho = (g0 - g1) / pred if np.isfinite(g1) else -np.inf
        if rho < 0.25:
            radius = 0.25 * norm
        elif rho > 0.75 and how.startswith(("boundary", "negative curvature")):
            radius = opts.grow * norm
        if rho >= opts.eta:
            state.radius = radius
            note = (f"trust-region step ({what}): {how} after {cg_its} conjugate-gradient iteration(s), "
                    f"ratio actual/predicted decrease {rho:.3g}, radius now {radius:.3g}, {trials} trial projection(s)")
            return LmStep(Trajectory(Z, V), dg, d2, lam if opts.preconditioner == "lm" else 0.0, rho,
                          LineSearchResult(1.0, eta, g1, trials - 1, failures), note)
    state.radius = radius
    return None
