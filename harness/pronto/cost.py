"""The least-squares trajectory functional h of Section IV-A, on a time grid.

h(xi; xi_d) = 1/2 int_0^T |x - x_d|_Q^2 + |u - u_d|_R^2 dt + 1/2 |x(T) - x_d(T)|_P1^2,
discretized with the trapezoidal rule for the states and the exact integral of the held input
(rectangle rule) for the inputs: x at t_0..t_N, u_k held over [t_k, t_{k+1}).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _matrix(name: str, W, n: int, *, strict: bool) -> np.ndarray:
    W = np.asarray(W, dtype=float)
    if W.ndim == 1:
        W = np.diag(W)
    if W.shape != (n, n):
        raise ValueError(f"weight {name} must be {n}x{n} (or a diagonal of {n} entries), got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError(f"weight {name} has non-finite entries")
    if not np.allclose(W, W.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(W).max())):
        raise ValueError(f"weight {name} is not symmetric")
    ev = np.linalg.eigvalsh(W)
    if strict and not ev.min() > 0:
        raise ValueError(f"weight {name} is not positive definite (smallest eigenvalue {ev.min():.3g})")
    if not strict and ev.min() < -1e-12 * max(1.0, ev.max()):
        raise ValueError(f"weight {name} is not positive semidefinite (smallest eigenvalue {ev.min():.3g})")
    return 0.5 * (W + W.T)


def validate_grid(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError("the time grid must be a 1-D array of at least two points")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("the time grid must be finite and strictly increasing")
    return t


@dataclass
class LeastSquaresCost:
    """h on the grid t (N+1 points) for desired x_d (N+1, nx) and u_d (N+1 or N, nu)."""

    t: np.ndarray
    xd: np.ndarray
    ud: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P1: np.ndarray

    def __post_init__(self) -> None:
        self.t = validate_grid(self.t)
        n1 = len(self.t)
        self.xd = np.asarray(self.xd, dtype=float)
        self.ud = np.asarray(self.ud, dtype=float)
        if self.xd.ndim != 2 or self.xd.shape[0] != n1:
            raise ValueError(f"desired states must have one row per grid point ({n1}), got shape {self.xd.shape}")
        if self.ud.ndim != 2 or self.ud.shape[0] not in (n1, n1 - 1):
            raise ValueError(f"desired inputs must have {n1} (or {n1 - 1}) rows for the grid, got shape {self.ud.shape}")
        self.ud = self.ud[: n1 - 1]
        for name, arr in (("desired states", self.xd), ("desired inputs", self.ud)):
            bad = ~np.isfinite(arr)
            if bad.any():
                k, j = np.argwhere(bad)[0]
                raise ValueError(f"{name} contain NaN or inf (first at grid index {k}, column {j}, t = {self.t[k]:g})")
        nx, nu = self.xd.shape[1], self.ud.shape[1]
        self.Q = _matrix("Q", self.Q, nx, strict=False)
        self.R = _matrix("R", self.R, nu, strict=True)
        self.P1 = _matrix("P1", self.P1, nx, strict=False)
        h = np.diff(self.t)
        self.h = h
        self.wx = np.zeros(n1)  # trapezoidal weights of the state term
        self.wx[:-1] += 0.5 * h
        self.wx[1:] += 0.5 * h

    @property
    def nx(self) -> int:
        return self.xd.shape[1]

    @property
    def nu(self) -> int:
        return self.ud.shape[1]

    def check_model(self, nx: int, nu: int) -> None:
        if (nx, nu) != (self.nx, self.nu):
            raise ValueError(f"the desired curve has {self.nx} states and {self.nu} inputs, the model {nx} and {nu}")

    def value(self, X: np.ndarray, U: np.ndarray) -> float:
        ex, eu = X - self.xd, U - self.ud
        sx = np.einsum("ki,ij,kj->k", ex, self.Q, ex)
        su = np.einsum("ki,ij,kj->k", eu, self.R, eu)
        eT = ex[-1]
        return float(0.5 * (self.wx @ sx + self.h @ su + eT @ self.P1 @ eT))

    def gradients(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (N+1, nx) with the terminal term in q[N], r (N, nu): Dh . (z, v) = sum q.z + sum r.v."""
        q = self.wx[:, None] * ((X - self.xd) @ self.Q)
        q[-1] += self.P1 @ (X[-1] - self.xd[-1])
        r = self.h[:, None] * ((U - self.ud) @ self.R)
        return q, r

    def hessian_blocks(self, X: np.ndarray | None = None, U: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Stage Hessians W (N, nz, nz) for k < N, and the terminal PN (constant: X, U are not used; a
        barrier.BarrierCost's depend on the trajectory)."""
        n, nx, nu = len(self.h), self.nx, self.nu
        W = np.zeros((n, nx + nu, nx + nu))
        W[:, :nx, :nx] = self.wx[:n, None, None] * self.Q
        W[:, nx:, nx:] = self.h[:, None, None] * self.R
        return W, self.wx[-1] * self.Q + self.P1
