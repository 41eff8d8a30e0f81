"""The discretized dynamics PRONTO works on.

x_{k+1} = F(x_k, u_k; h_k): one classical RK4 step of x' = f(x, u) with the input held over
[t_k, t_{k+1}). A model provides, over a time grid, that map, its Jacobian Fz = [A B], the
costate-weighted second derivatives sum_i lam_i d2F_i/dz2 and the closed-loop projection (19).
`FmiModel` (fmi_model.py) evaluates f through any FMI 2.0 Model Exchange FMU; `VectorizedModel`
takes numpy callables (test problems with a known optimum).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable

import numpy as np

from harness.fmi import ModelEvaluationError

__all__ = ["DiscreteModel", "VectorizedModel", "ModelEvaluationError", "OutsideConstraints"]


class OutsideConstraints(ModelEvaluationError):
    """A constrained projection stopped at grid index k: a guard failed at a stage point there (the
    model was not evaluated at that point)."""

    def __init__(self, k: int) -> None:
        super().__init__(f"trial left the constraint set (a speed guard) at grid index {k}")
        self.k = k


def guard_values(G: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The guards' values (rows ia, i, i2, i3, lever, bound; barrier.Constraint.guard_row) at z = (x, u)."""
    z = np.concatenate([x, u])
    out = np.empty(len(G))
    for j, (ia, i, i2, i3, lever, bound) in enumerate(G):
        ia, i, i2, i3 = int(ia), int(i), int(i2), int(i3)
        out[j] = (z[i] - bound if ia < 0 else
                  np.cos(z[ia]) * z[i] + np.sin(z[ia]) * (z[i2] + lever * z[i3]) - bound)
    return out

_FRAC = (0.0, 0.5, 0.5, 1.0)
_WEIGHT = (1.0, 2.0, 2.0, 1.0)


class DiscreteModel(ABC):
    nx: int
    nu: int
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    @abstractmethod
    def step_all(self, h: np.ndarray, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """F(X[k], U[k]; h[k]) for every k: (n, nx)."""

    @abstractmethod
    def linearize(self, h: np.ndarray, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F(X[k], U[k]), Fz[k]) with Fz (n, nx, nx + nu) = [A B]."""

    @abstractmethod
    def weighted_hessians(self, h: np.ndarray, X: np.ndarray, U: np.ndarray, Lam: np.ndarray,
                          rel_step: float | None = None, central: bool = False) -> np.ndarray:
        """sum_i Lam[k, i] d2 F_i / dz2 at (X[k], U[k]): (n, nz, nz); Lam[k] multiplies step k.
        Differences of exact first derivatives, central or forward, step rel_step * max(1, |z_j|)."""

    def expect_second_derivatives(self) -> None:
        """A hint from a second-order method: weighted_hessians will follow each linearize at the same
        points (a model may then evaluate both at once). The default ignores it."""
        return None

    @abstractmethod
    def project(self, h: np.ndarray, x0: np.ndarray, alpha: np.ndarray, mu: np.ndarray,
                K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projection (19): x_{k+1} = F(x_k, u_k), u_k = mu_k + K_k (alpha_k - x_k); (X (n+1, nx), U (n, nu))."""


    def project_constrained(self, h: np.ndarray, x0: np.ndarray, alpha: np.ndarray, mu: np.ndarray, K: np.ndarray,
                            u_lo: np.ndarray, u_hi: np.ndarray, guards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projection (19) with the tracking law saturated to [u_lo, u_hi] and the guards (barrier.py)
        checked at every RK4 stage point before the model is evaluated there (OutsideConstraints)."""
        raise NotImplementedError(f"{type(self).__name__} has no constrained projection")


class VectorizedModel(DiscreteModel):
    """f(X, U) -> (m, nx) and jac(X, U) -> (m, nx, nx + nu) given as numpy callables over m points."""

    def __init__(self, nx: int, nu: int, f: Callable, jac: Callable,
                 state_names: tuple[str, ...] | None = None, input_names: tuple[str, ...] | None = None):
        self.nx, self.nu, self._f, self._jac = nx, nu, f, jac
        self.state_names = state_names or tuple(f"x{i}" for i in range(nx))
        self.input_names = input_names or tuple(f"u{i}" for i in range(nu))

    def _eval(self, fn, X, U):
        out = np.asarray(fn(X, U), dtype=float)
        if not np.all(np.isfinite(out)):
            raise ModelEvaluationError("model gave a non-finite value")
        return out

    def _stages(self, h, X, U):
        hs = h[:, None]
        ks, xs = [], []
        for s in range(4):
            xp = X if s == 0 else X + _FRAC[s] * hs * ks[-1]
            xs.append(xp)
            ks.append(self._eval(self._f, xp, U))
        Xn = X + hs / 6.0 * sum(w * k for w, k in zip(_WEIGHT, ks))
        return Xn, xs

    def step_all(self, h, X, U):
        return self._stages(np.asarray(h, float), X, U)[0]

    def linearize(self, h, X, U):
        h = np.asarray(h, float)
        nx, nu = self.nx, self.nu
        Xn, xs = self._stages(h, X, U)
        m = len(h)
        S = np.zeros((m, nx + nu, nx + nu))
        S[:, np.arange(nx + nu), np.arange(nx + nu)] = 1.0  # d(stage point)/dz
        total = np.zeros((m, nx, nx + nu))
        dk = None
        for s in range(4):
            seed = S.copy()
            if s:
                seed[:, :nx, :] += _FRAC[s] * h[:, None, None] * dk
            dk = np.einsum("kij,kjl->kil", self._eval(self._jac, xs[s], U), seed)
            total += _WEIGHT[s] * dk
        Fz = h[:, None, None] / 6.0 * total
        Fz[:, :, :nx] += np.eye(nx)
        return Xn, Fz

    def weighted_hessians(self, h, X, U, Lam, rel_step=None, central=False):
        rel_step = (1e-5 if central else 1e-7) if rel_step is None else rel_step
        h = np.asarray(h, float)
        nx = self.nx
        Z = np.hstack([X, U])
        def vjp(Zp):
            return np.einsum("ki,kij->kj", Lam, self.linearize(h, Zp[:, :nx], Zp[:, nx:])[1])
        g0 = None if central else vjp(Z)
        nz = Z.shape[1]
        H = np.zeros((len(h), nz, nz))
        for j in range(nz):
            eps = rel_step * np.maximum(1.0, np.abs(Z[:, j]))
            Zp, Zm = Z.copy(), Z.copy()
            Zp[:, j] += eps
            if central:
                Zm[:, j] -= eps
            H[:, :, j] = (vjp(Zp) - (vjp(Zm) if central else g0)) / (Zp[:, j] - Zm[:, j])[:, None]
        return 0.5 * (H + H.transpose(0, 2, 1))

    def project(self, h, x0, alpha, mu, K):
        h = np.asarray(h, float)
        n = len(h)
        X = np.zeros((n + 1, self.nx))
        U = np.zeros((n, self.nu))
        X[0] = x0
        for k in range(n):
            U[k] = mu[k] + K[k] @ (alpha[k] - X[k])
            X[k + 1] = self._stages(h[k:k + 1], X[k:k + 1], U[k:k + 1])[0][0]
        return X, U

    def project_constrained(self, h, x0, alpha, mu, K, u_lo, u_hi, guards):
        h = np.asarray(h, float)
        n = len(h)
        G = np.asarray(guards, float).reshape(-1, 6)
        X = np.zeros((n + 1, self.nx))
        U = np.zeros((n, self.nu))
        X[0] = x0
        for k in range(n):
            U[k] = np.clip(mu[k] + K[k] @ (alpha[k] - X[k]), u_lo, u_hi)
            u, kk = U[k:k + 1], None
            for s in range(4):
                xp = X[k] if s == 0 else X[k] + _FRAC[s] * h[k] * kk
                if len(G) and not np.all(guard_values(G, xp, U[k]) >= 0.0):
                    raise OutsideConstraints(k)
                kk = self._eval(self._f, xp[None, :], u)[0]
                if s == 0:
                    ksum = kk.copy()
                else:
                    ksum += _WEIGHT[s] * kk
            X[k + 1] = X[k] + h[k] / 6.0 * ksum
        return X, U
