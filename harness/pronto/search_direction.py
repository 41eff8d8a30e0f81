"""The descent direction of Algorithm 2: zeta = argmin Dg(xi).zeta + 1/2 D2g(xi)(zeta, zeta) over the
tangent space z_{k+1} = A_k z_k + B_k v_k, z_0 = 0 (a linear-quadratic optimal control problem).

At a trajectory xi, Dg(xi).zeta = Dh(xi).zeta and (Hauser 2002)
D2g(xi)(zeta, zeta) = D2h(zeta, zeta) + sum_k lam_{k+1}^T D2F(x_k, u_k)(zeta_k, zeta_k),
with lam the costate of the *closed-loop* (projection) dynamics: the second variation of
x_{k+1} = F(x_k, mu_k + K_k (alpha_k - x_k)) along a tangent zeta = (z, v) is driven by the open-loop
second derivative D2F(zeta_k, zeta_k) (the first variation of the input is v_k, K only feeds back the
second variation), and Dh applied to it sums to the closed-loop costate. tests/test_pronto_core.py
checks this quadratic model against finite differences of g = h(P(.)).

The LQ problem is solvable iff its Riccati recursion stays positive definite, i.e. iff D2g(xi) is
positive definite on the tangent space. Where it is not (away from a strict minimum), two options:

- `fallback="first-order"` (default, the issue's rule): the first-order (Gauss-Newton) direction, the
  cost Hessian alone without the dynamics' second derivatives, for that iteration, reported as such.
- `fallback="stagewise"`: a modified Newton direction: the stages whose input block is not positive
  definite in the Riccati sweep are redone without the dynamics' second derivatives (their stage
  Hessian is the cost's, as in the first-order direction), the others keep the exact second-order
  terms. If the sweep then succeeds, the modified quadratic model is positive definite on the tangent
  space (the Riccati recursion's criterion) and zeta a descent direction; the stages and their count
  are reported. Near a nondegenerate minimum no stage is replaced: exact Newton steps. If the sweep
  still fails, the inertia correction below, and if that fails the first-order direction.
- `fallback="best"`: both the stagewise (else shifted) and the first-order direction are computed and
  the solver keeps the one whose Armijo step gives the lower cost (each satisfies the sufficient-decrease
  condition, so the choice keeps the descent method's convergence argument). Costs one more line
  search (projections) on those iterations, little next to the second derivatives.
- `fallback="lm"`: a Levenberg-Marquardt step whose parameter follows the ratio of actual to predicted
  decrease (trust_region.py); the exact Newton step wherever the model is positive definite.
  `"lm-best"`: where the LM step is taken, the first-order direction with Armijo is tried too and the
  lower of the two kept (as "best").
- `fallback="shift"`: inertia correction as in IPOPT (Wachter & Biegler 2006, Sec. 3.1), a
  modified Newton method: the input block of every stage Hessian gets delta * h_k * I, delta the
  smallest of delta_min, 8 delta, 64 delta, ... (starting from a third of the previous iteration's delta)
  that makes the Riccati recursion positive definite. The shifted quadratic model is positive definite
  on the tangent space (for v != 0 it exceeds the unshifted one by delta sum h_k |v_k|^2), so zeta is a
  descent direction; delta = 0 is always tried first, so wherever D2g is positive definite, in
  particular near a nondegenerate minimum, the step is the exact Newton step and the local quadratic
  convergence is kept. If no delta up to delta_max works, the first-order direction is used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import lq
from .cost import LeastSquaresCost
from .model import DiscreteModel
from .projection import Trajectory

SECOND_ORDER = "second-order"
SHIFTED = "second-order-shifted"
STAGEWISE = "second-order-stagewise"
FIRST_ORDER = "first-order"
REGULARIZE = "regularize"   # fallback="lm": the solver takes a Levenberg-Marquardt step (trust_region.py)
FALLBACKS = (FIRST_ORDER, "stagewise", "shift", "best", "lm", "lm-best", "tr", "tr-best")
REGULARIZED_FALLBACKS = ("lm", "lm-best", "tr", "tr-best")


@dataclass
class SearchDirection:
    zeta: Trajectory
    dg: float          # Dg(xi) . zeta (negative for a descent direction)
    d2g: float         # the quadratic model's curvature along zeta (of the Hessian used)
    kind: str          # SECOND_ORDER, STAGEWISE, SHIFTED or FIRST_ORDER
    note: str = ""
    shift: float = 0.0  # delta of the inertia correction (0 unless kind == SHIFTED)
    alternatives: tuple = ()  # fallback="best": other descent directions for the solver to try
    blocks: tuple | None = None  # fallback="lm": (W2, PN, q, r) of the second-order model
    feedback: np.ndarray | None = None  # SECOND_ORDER: the LQ problem's feedback G (n, nu, nx), v = -G z - g


def _quadratic(W, PN, Z, V):
    ZV = np.hstack([Z[:-1], V])
    return float(np.einsum("ki,kij,kj->", ZV, W, ZV) + Z[-1] @ PN @ Z[-1])


def _solve(Fz, W, q, r, PN, qN, W1=None):
    sol = lq.backward(Fz, W, q, r, PN, qN, W1)
    Z, V = lq.forward(Fz, sol)
    return Z, V, float(np.sum(q * Z[:-1]) + qN @ Z[-1] + np.sum(r * V)), sol.replaced


def search_direction(model: DiscreteModel, cost: LeastSquaresCost, traj: Trajectory, Fz: np.ndarray,
                     K: np.ndarray, *, kind: str = SECOND_ORDER, rel_step: float | None = None,
                     central: bool = False, fallback: str = FIRST_ORDER, shift_prev: float = 0.0,
                     shift_min: float = 1e-4, shift_max: float = 1e6) -> SearchDirection:
    if fallback not in FALLBACKS:
        raise ValueError(f"fallback must be one of {FALLBACKS}, got {fallback!r}")
    h = cost.h
    n = len(h)
    nx, nu = Fz.shape[1], Fz.shape[2] - Fz.shape[1]
    q, r = cost.gradients(traj.X, traj.U)
    W, PN = cost.hessian_blocks(traj.X, traj.U)
    note = ""

    def descent(Z, V, dg, what):
        nonlocal note
        if dg < 0:
            return True
        note += f"; {what} direction not a descent direction (Dg.zeta = {dg:.3g})"
        return False

    if kind == SECOND_ORDER:
        lam = lq.costate(Fz, K, q[:n], r, q[n])                         # closed-loop costate
        W2 = W + model.weighted_hessians(h, traj.X[:n], traj.U, lam[1:], rel_step, central)
        try:                                                            # the exact Newton direction
            sol = lq.backward(Fz, W2, q[:n], r, PN, q[n])
            Z, V = lq.forward(Fz, sol)
            dg = float(np.sum(q[:n] * Z[:-1]) + q[n] @ Z[-1] + np.sum(r * V))
            if descent(Z, V, dg, "second-order"):
                return SearchDirection(Trajectory(Z, V), dg, _quadratic(W2, PN, Z, V), SECOND_ORDER,
                                       blocks=(W2, PN, q, r) if fallback in REGULARIZED_FALLBACKS else None,
                                       feedback=sol.G)
        except lq.NotPositiveDefinite as exc:
            note = f"second-order LQ problem not positive definite at grid index {exc.k} (t = {cost.t[exc.k]:.3f} s)"
        if fallback in REGULARIZED_FALLBACKS:
            return SearchDirection(None, float("nan"), float("nan"), REGULARIZE, note.strip("; "),
                                   blocks=(W2, PN, q, r))
        modified = None
        if fallback in ("stagewise", "best"):                           # first-order only where needed
            try:
                Z, V, dg, rep = _solve(Fz, W2, q[:n], r, PN, q[n], W1=W)
                ks = np.flatnonzero(rep)
                if descent(Z, V, dg, "stagewise"):
                    Wm = W2.copy()
                    Wm[ks] = W[ks]
                    note += (f"; {len(ks)} stage(s) without the dynamics' second derivatives "
                             f"(grid indices {ks.min()}..{ks.max()})")
                    modified = SearchDirection(Trajectory(Z, V), dg, _quadratic(Wm, PN, Z, V), STAGEWISE,
                                               note.strip("; "))
            except lq.NotPositiveDefinite as exc:
                note += f"; not positive definite either with those stages first-order (grid index {exc.k})"
        if modified is None and fallback in ("stagewise", "shift", "best"):   # inertia correction
            delta = max(shift_min, shift_prev / 3.0)
            while delta <= shift_max:
                Wd = W2.copy()
                Wd[:, nx:, nx:] += delta * h[:, None, None] * np.eye(nu)
                try:
                    Z, V, dg, _ = _solve(Fz, Wd, q[:n], r, PN, q[n])
                except lq.NotPositiveDefinite:
                    delta *= 8.0
                    continue
                if descent(Z, V, dg, "shifted"):
                    note += f"; input Hessian shifted by {delta:.3g} h I"
                    modified = SearchDirection(Trajectory(Z, V), dg, _quadratic(Wd, PN, Z, V), SHIFTED,
                                               note.strip("; "), delta)
                break
            else:
                note += f"; no input-Hessian shift up to {shift_max:g} made it positive definite"
        if modified is not None and fallback != "best":
            return modified
    Z, V, dg, _ = _solve(Fz, W, q[:n], r, PN, q[n])
    first = SearchDirection(Trajectory(Z, V), dg, _quadratic(W, PN, Z, V), FIRST_ORDER, note.strip("; "))
    if kind == SECOND_ORDER and fallback == "best" and modified is not None:
        modified.alternatives = (first,)
        return modified
    return first


def optimality_residual(cost: LeastSquaresCost, traj: Trajectory, Fz: np.ndarray) -> float:
    """max_k |B_k^T p_{k+1} + r_k| / h_k with p the open-loop costate: the reduced gradient of h over the
    trajectory manifold, in continuous-time units (zero at a stationary trajectory)."""
    n = len(cost.h)
    q, r = cost.gradients(traj.X, traj.U)
    nx = Fz.shape[1]
    p = lq.costate(Fz, np.zeros((n, Fz.shape[2] - nx, nx)), q[:n], r, q[n])
    grad = np.einsum("kij,ki->kj", Fz[:, :, nx:], p[1:]) + r
    return float(np.abs(grad / cost.h[:, None]).max())
