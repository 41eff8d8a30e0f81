"""Regularized Newton steps where the second-order model is indefinite (fallback="lm").

At xi_i the second-order LQ problem min Dg.zeta + 1/2 D2g(zeta, zeta) is tried first as it is: where it is
positive definite (its Riccati recursion succeeds) and zeta a descent direction, the step is the exact
Newton step with the Armijo line search (line_search.py), so the local quadratic convergence is kept.
Where it is not, a Levenberg-Marquardt step: zeta_lambda minimizes Dg.zeta + 1/2 zeta^T (M + lambda D) zeta,
M the exact second variation and D = h_k I on the input blocks (as IPOPT's inertia correction;
LmOptions.scaling="cost": h_k R, R the cost's input weight; "indefinite": h_k times the projector onto
the negative eigenvectors of the stage's own input block of M, zero at the stages where that block is
positive semidefinite, and "identity" for the rest of the iteration if that does not make the sweep succeed
up to lambda = local_lam_max). M + lambda D is positive definite on the
tangent space once lambda is large enough (it exceeds M by lambda sum h_k v_k^T v_k); lambda is raised
x4 until the Riccati sweep succeeds. The full step P(xi + zeta_lambda) is judged by the ratio

    rho = (g(xi) - g(P(xi + zeta_lambda))) / pred,   pred = -(Dg.zeta + 1/2 zeta^T M zeta) > 0

of the actual to the predicted decrease (pred = 1/2 zeta^T (M + lambda D) zeta + 1/2 lambda zeta^T D zeta > 0).
rho >= eta accepts the step and updates lambda <- lambda max(1/3, 1 - (2 rho - 1)^3) (Nielsen's rule: smaller after
good agreement, up to twice as large after poor); rho < eta (or a trial that leaves the domain) rejects it and re-solves
with lambda <- nu lambda, nu <- 2 nu. A re-solve costs one Riccati sweep and one projection, no new
second derivatives. lambda is remembered across iterations (LmState). Where the model agrees well
(rho >= 0.75) the step is extended along the same direction, gamma = 2, 4, ... 16, while g keeps falling
and the ratio against the model's decrease along the ray, -(gamma Dg.zeta + gamma^2/2 zeta^T M zeta), stays
>= eta: at the tire limit lambda is set by the positive definiteness of M + lambda D rather than by the
ratio (measured: rho ~ 1 at every step), and the regularized step alone is short.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import lq
from .line_search import LineSearchResult, starts_feasible, trial_cost
from .projection import Trajectory

REGULARIZED = "second-order-regularized"
SCALINGS = ("identity", "cost", "indefinite")


@dataclass
class LmState:
    lam: float = 0.0     # the last accepted lambda (0: none yet)
    nu: float = 2.0


@dataclass
class LmOptions:
    lam_min: float = 1e-3
    lam_max: float = 1e10
    eta: float = 1e-4          # smallest accepted ratio of actual to predicted decrease
    max_trials: int = 25       # projections per iteration
    # after an accepted step with rho >= expand_rho, gamma = 2, 4, ... up to max_expand along zeta_lambda
    # while g keeps falling and the ratio against the model along the ray stays >= eta
    expand_rho: float = 0.75
    max_expand: float = 16.0
    # the regularization on the input blocks: "identity" (lambda h_k I, as IPOPT's inertia correction) or
    # "cost" (lambda h_k R, R the cost's input weight)
    scaling: str = "identity"
    # scaling="indefinite": above this lambda (the local regularization did not make the model positive
    # definite) the iteration continues with "identity"
    local_lam_max: float = 1e6

    def __post_init__(self) -> None:
        if self.scaling not in SCALINGS:
            raise ValueError(f"LM scaling must be one of {SCALINGS}, got {self.scaling!r}")
        if not (0 < self.lam_min <= self.lam_max and 0 < self.eta < 1 and self.max_trials >= 1):
            raise ValueError("invalid LM options: need 0 < lam_min <= lam_max, 0 < eta < 1, max_trials >= 1")


def update_lambda(lam: float, rho: float) -> float:
    """Nielsen's update after an accepted step with ratio rho."""
    return lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)


def scaling_blocks(cost, traj: Trajectory, nx: int, scaling: str = "identity",
                   W2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(D (n, nz, nz), D_N (nx, nx)) of the regularization lambda D: nonzero on the input blocks only.
    "indefinite": h_k times the projector onto the eigenvectors of negative eigenvalues of the input block
    of the second-order model's stage Hessian W2_k (zero at the stages where that block is positive
    semidefinite)."""
    if scaling not in SCALINGS:
        raise ValueError(f"LM scaling must be one of {SCALINGS}, got {scaling!r}")
    base = getattr(cost, "base", cost)
    n, nz = len(cost.h), nx + base.nu
    D = np.zeros((n, nz, nz))
    if scaling == "indefinite":
        w, E = np.linalg.eigh(W2[:, nx:, nx:])
        D[:, nx:, nx:] = cost.h[:, None, None] * np.einsum("kij,kj,klj->kil", E, (w < 0).astype(float), E)
        return D, np.zeros((nx, nx))
    M = base.R if scaling == "cost" else np.eye(base.nu)
    D[:, nx:, nx:] = cost.h[:, None, None] * M[None, :, :]
    return D, np.zeros((nx, nx))


@dataclass
class LmStep:
    zeta: Trajectory
    dg: float
    d2g: float          # exact second variation along zeta
    lam: float
    rho: float
    result: LineSearchResult
    note: str


def lm_step(model, cost, x0, traj: Trajectory, g0: float, Fz, K, W2, PN, q, r, state: LmState,
            opts: LmOptions | None = None, constraints=None, feedback: str = "regulator") -> LmStep | None:
    """The accepted regularized step from traj, or None if no lambda up to lam_max gave one. Trials are
    projected with K (feedback="regulator") or with the feedback G of the regularized LQ problem's own
    Riccati solution (feedback="lq"; solver.ProntoOptions.trial_feedback)."""
    if feedback not in ("lq", "regulator"):
        raise ValueError(f"feedback must be 'lq' or 'regulator', got {feedback!r}")
    from .search_direction import _quadratic
    opts = opts or LmOptions()
    n, nx, nz = Fz.shape
    scaling = opts.scaling
    D, DN = scaling_blocks(cost, traj, nx, scaling, W2)
    if scaling == "indefinite" and not np.any(D):
        scaling = "identity"
        D, DN = scaling_blocks(cost, traj, nx, scaling)
    lam = max(state.lam, opts.lam_min)
    trials = failures = sweeps = 0
    keep = starts_feasible(cost, traj)
    while lam <= opts.lam_max and trials < opts.max_trials:
        Wd = W2 + lam * D
        sweeps += 1
        try:
            sol = lq.backward(Fz, Wd, q[:n], r, PN + lam * DN, q[n])
        except lq.NotPositiveDefinite:
            lam = max(4.0 * lam, opts.lam_min)
            if scaling == "indefinite" and lam > opts.local_lam_max:
                # the stages' own negative curvature is not all of it: the whole input blocks from here
                scaling = "identity"
                D, DN = scaling_blocks(cost, traj, nx, scaling)
                lam = max(state.lam, opts.lam_min)
            continue
        Z, V = lq.forward(Fz, sol)
        dg = float(np.sum(q[:n] * Z[:-1]) + q[n] @ Z[-1] + np.sum(r * V))
        if not dg < 0:
            lam = max(4.0 * lam, opts.lam_min)
            continue
        d2 = _quadratic(W2, PN, Z, V)
        pred = -(dg + 0.5 * d2)
        trials += 1
        Kt = sol.G if feedback == "lq" else K
        eta, g1 = trial_cost(model, cost, x0, Trajectory(traj.X + Z, traj.U + V), Kt, constraints, keep)
        failures += eta is None
        rho = (g0 - g1) / pred if np.isfinite(g1) else -np.inf
        if rho >= opts.eta:
            gamma, best, rejected = 1.0, (eta, g1, rho), trials - 1
            while rho >= opts.expand_rho and gamma < opts.max_expand:   # exploit a model that agrees
                gt = 2.0 * gamma
                pred_t = -(gt * dg + 0.5 * gt * gt * d2)
                eta_t, g_t = trial_cost(model, cost, x0, Trajectory(traj.X + gt * Z, traj.U + gt * V), Kt,
                                        constraints, keep)
                trials += 1
                if eta_t is None or not g_t < best[1] or not pred_t > 0 or (g0 - g_t) / pred_t < opts.eta:
                    break
                gamma, best = gt, (eta_t, g_t, (g0 - g_t) / pred_t)
            eta, g1 = best[0], best[1]
            state.lam, state.nu = update_lambda(lam, rho), 2.0
            note = (f"Levenberg-Marquardt step: model + {lam:.3g} D ({scaling}), ratio actual/predicted decrease "
                    f"{rho:.3g}, step length {gamma:g}, {trials} trial projection(s), {sweeps} Riccati sweep(s)")
            return LmStep(Trajectory(gamma * Z, gamma * V), gamma * dg, gamma * gamma * d2, lam, rho,
                          LineSearchResult(gamma, eta, g1, rejected, failures), note)
        lam = max(lam * state.nu, opts.lam_min)
        state.nu *= 2.0
    state.nu = 2.0
    state.lam = min(lam, opts.lam_max)
    return None
