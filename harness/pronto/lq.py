"""Discrete-time linear-quadratic sweeps shared by the regulator and the search direction.

Problem: min sum_k q_k.z_k + r_k.v_k + 1/2 [z_k; v_k]^T W_k [z_k; v_k] + qN.z_N + 1/2 z_N^T PN z_N
subject to z_{k+1} = A_k z_k + B_k v_k, z_0 = 0, with Fz_k = [A_k B_k].
The sweeps run in the C kernel (_fmi_kernels.c); tests/test_pronto_core.py checks them against a
numpy implementation of the same recursions.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from . import _kernels
from ._kernels import ptr


class NotPositiveDefinite(ArithmeticError):
    """The input block of the Riccati recursion lost positive definiteness at grid index k."""

    def __init__(self, k: int) -> None:
        super().__init__(f"LQ Riccati recursion not positive definite at grid index {k}")
        self.k = k


@dataclass
class LqSolution:
    G: np.ndarray  # (n, nu, nx) feedback: v_k = -G_k z_k - g_k
    g: np.ndarray  # (n, nu)
    P: np.ndarray  # (n+1, nx, nx) value function Hessians
    p: np.ndarray  # (n+1, nx)
    replaced: np.ndarray | None = None  # (n,) bool: stages solved with the fallback Hessian W1


def _c(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def backward(Fz: np.ndarray, W: np.ndarray, q: np.ndarray, r: np.ndarray,
             PN: np.ndarray, qN: np.ndarray, W1: np.ndarray | None = None) -> LqSolution:
    """The Riccati sweep. With W1 (same shape as W), a stage whose input block is not positive definite
    with W_k is solved with W1_k instead (`replaced[k]`); NotPositiveDefinite if that fails too."""
    n, nx, nz = Fz.shape
    nu = nz - nx
    G = np.zeros((n, nu, nx))
    g = np.zeros((n, nu))
    P = np.zeros((n + 1, nx, nx))
    p = np.zeros((n + 1, nx))
    Fz, W, q, r, PN, qN = map(_c, (Fz, W, q, r, PN, qN))
    mode = np.zeros(n, dtype=np.intc)
    W1c = _c(W1) if W1 is not None else None
    rc = _kernels.load().pk_lq_backward2(nx, nu, n, ptr(Fz), ptr(W), ptr(W1c) if W1c is not None else None,
                                         ptr(q), ptr(r), ptr(PN), ptr(qN), ptr(P), ptr(p), ptr(G), ptr(g),
                                         mode.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
    if rc:
        raise NotPositiveDefinite(rc - 1)
    return LqSolution(G, g, P, p, mode.astype(bool) if W1 is not None else None)


def forward(Fz: np.ndarray, sol: LqSolution) -> tuple[np.ndarray, np.ndarray]:
    """(z, v) from z_0 = 0 and v_k = -G_k z_k - g_k."""
    n, nx, nz = Fz.shape
    nu = nz - nx
    Z = np.zeros((n + 1, nx))
    V = np.zeros((n, nu))
    Fz, G, g = _c(Fz), _c(sol.G), _c(sol.g)
    _kernels.load().pk_lq_forward(nx, nu, n, ptr(Fz), ptr(G), ptr(g), ptr(Z), ptr(V))
    return Z, V


def costate(Fz: np.ndarray, K: np.ndarray, q: np.ndarray, r: np.ndarray, qN: np.ndarray) -> np.ndarray:
    """Closed-loop costate lam (n+1, nx): lam_N = qN, lam_k = (A-BK)^T lam_{k+1} + q_k - K^T r_k.

    With K = 0 it is the open-loop costate of the linearization."""
    n, nx, nz = Fz.shape
    nu = nz - nx
    Lam = np.zeros((n + 1, nx))
    Fz, K, q, r, qN = map(_c, (Fz, K, q, r, qN))
    _kernels.load().pk_costate(nx, nu, n, ptr(Fz), ptr(K), ptr(q), ptr(r), ptr(qN), ptr(Lam))
    return Lam

