"""Constraints inside PRONTO: feasibility by the projection, interior by a log barrier.

Constraints c_j(x, u) >= 0 on the stage points z_k = (x_k, u_k) (u_k held over [t_k, t_{k+1})):

- input bounds lo_i <= u_i <= hi_i: those the model cannot be evaluated beyond (the FMU's variable
  ranges, |kappa| <= 1) are saturated in the projection, u_k = sat(mu_k + K_k (alpha_k - x_k)), so every
  projected trajectory satisfies them whatever the trial curve; the others (a steering limit
  |delta| <= delta_max) are barrier terms only (saturating them too would make P non-smooth on every
  trajectory that touches them, and a curve started beyond them would stall there);
- speed bounds ("guards"), v_x >= v_lim and the front contact point's speed along the steered wheel
  cos(delta) v_x + sin(delta) (v_y + L psi_dot) >= v_lim (the FMU refuses below v_min): the
  projection checks them at every RK4 stage point before the FMU is evaluated there and stops with a
  ProjectionError when one fails, so the FMU is never asked for a point outside its domain and the line
  search treats the trial as g = +inf (it backtracks).

The cost is g_eps(xi) = h(xi) + eps sum_k h_k sum_j beta_delta(c_j(z_k) / s_j) (s_j a scale per
constraint), beta_delta the approximate log barrier of Hauser & Saccon (2006): -log(c) for c > delta,
continued below delta by the quadratic with the same value, slope and curvature at delta,
beta = 1/2 [((c - 2 delta)/delta)^2 - 1] - log(delta), so that it is finite (and twice differentiable)
on every trajectory, saturated ones included. Once the trajectory is strictly feasible the solver sets
delta = 0 (the exact log barrier) and the line searches keep every accepted trajectory strictly feasible
(line_search.py), a classical interior method. The solver decreases eps (solver.py) across its outer
iterations; the trajectories stay feasible throughout, and the barrier keeps them away from the bounds
where the saturation would make P non-smooth. For eps -> 0 the minimizers approach the constrained
optimum (tests/test_pronto_barrier.py: a problem whose constrained optimum is known in closed form).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .cost import LeastSquaresCost

LINEAR, WHEEL_SPEED = 0, 1


@dataclass(frozen=True)
class Constraint:
    """c(z) = (sign * (z[i] - bound)) / scale (LINEAR), or, WHEEL_SPEED, the speed along a wheel steered
    by z[ia] at distance `lever` ahead of the point whose velocity is (z[i], z[i2]) in the body frame,
    yaw rate z[i3]: (cos z[ia] z[i] + sin z[ia] (z[i2] + lever z[i3]) - bound) / scale."""

    name: str
    kind: int
    i: int
    bound: float
    scale: float = 1.0
    sign: float = 1.0
    ia: int = -1
    i2: int = -1
    i3: int = -1
    lever: float = 0.0

    def raw(self, Z: np.ndarray) -> np.ndarray:
        """The constraint's value before scaling (>= 0 feasible)."""
        if self.kind == LINEAR:
            return self.sign * (Z[:, self.i] - self.bound)
        ca, sa = np.cos(Z[:, self.ia]), np.sin(Z[:, self.ia])
        return ca * Z[:, self.i] + sa * (Z[:, self.i2] + self.lever * Z[:, self.i3]) - self.bound

    def derivatives(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """c (m,), dc/dz (m, nz) and d2c/dz2 (m, nz, nz), scaled."""
        m, nz = Z.shape
        c = self.raw(Z) / self.scale
        G = np.zeros((m, nz))
        H = np.zeros((m, nz, nz))
        if self.kind == LINEAR:
            G[:, self.i] = self.sign / self.scale
            return c, G, H
        ca, sa = np.cos(Z[:, self.ia]), np.sin(Z[:, self.ia])
        w = Z[:, self.i2] + self.lever * Z[:, self.i3]
        G[:, self.i] = ca
        G[:, self.i2] = sa
        G[:, self.i3] += self.lever * sa
        G[:, self.ia] = -sa * Z[:, self.i] + ca * w
        H[:, self.ia, self.ia] = -ca * Z[:, self.i] - sa * w
        for j, wj in ((self.i, -sa), (self.i2, ca), (self.i3, self.lever * ca)):
            H[:, self.ia, j] += wj
            H[:, j, self.ia] += wj
        return c, G / self.scale, H / self.scale

    def guard_row(self) -> list[float]:
        """The C kernel's description (ia, i, i2, i3, lever, bound; ia = -1 for z[i] >= bound)."""
        if self.kind == LINEAR:
            if self.sign < 0:
                raise ValueError(f"{self.name}: only lower bounds are guards (upper bounds saturate inputs)")
            return [-1.0, self.i, self.i, self.i, 0.0, self.bound]
        return [float(self.ia), self.i, self.i2, self.i3, self.lever, self.bound]


@dataclass
class ConstraintSet:
    """Stage constraints of a model with nx states and nu inputs (indices into z = (x, u)).

    u_lo, u_hi: the saturation of the tracking law (+-inf: none); `barrier`: the constraints in the
    barrier term (the input bounds and the guards, usually); `guards`: lower bounds on z (or wheel
    speeds) the projection checks before each model evaluation."""

    nx: int
    nu: int
    u_lo: np.ndarray
    u_hi: np.ndarray
    barrier: tuple[Constraint, ...] = ()
    guards: tuple[Constraint, ...] = ()
    description: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.u_lo = np.asarray(self.u_lo, float).reshape(self.nu)
        self.u_hi = np.asarray(self.u_hi, float).reshape(self.nu)
        if not np.all(self.u_lo < self.u_hi):
            raise ValueError(f"input bounds must satisfy lo < hi, got {self.u_lo}, {self.u_hi}")
        nz = self.nx + self.nu
        for c in self.barrier + self.guards:
            idx = [c.i] + ([c.ia, c.i2, c.i3] if c.kind == WHEEL_SPEED else [])
            if not all(0 <= j < nz for j in idx) or not c.scale > 0:
                raise ValueError(f"constraint {c.name}: indices {idx} outside z of {nz} entries or scale <= 0")

    def guard_array(self) -> np.ndarray:
        return np.array([c.guard_row() for c in self.guards], float).reshape(len(self.guards), 6)

    def violations(self, X: np.ndarray, U: np.ndarray) -> dict[str, float]:
        """Smallest raw value of each constraint over the stage points (negative: violated)."""
        Z = np.hstack([X[: len(U)], U])
        return {c.name: float(c.raw(Z).min()) for c in self.barrier + self.guards}


def bounds_constraints(nx: int, nu: int, lo: Sequence[float], hi: Sequence[float],
                       names: Sequence[str] | None = None) -> ConstraintSet:
    """Input bounds only: saturated in the projection and barrier terms scaled by the range."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    names = names or [f"u{i}" for i in range(nu)]
    bar = []
    for i in range(nu):
        s = (hi[i] - lo[i]) / 2 if np.isfinite(hi[i] - lo[i]) else 1.0
        if np.isfinite(lo[i]):
            bar.append(Constraint(f"{names[i]} >= {lo[i]:g}", LINEAR, nx + i, lo[i], s, 1.0))
        if np.isfinite(hi[i]):
            bar.append(Constraint(f"{names[i]} <= {hi[i]:g}", LINEAR, nx + i, hi[i], s, -1.0))
    return ConstraintSet(nx, nu, lo, hi, tuple(bar), (), [c.name for c in bar])


def _parameter(model, name: str) -> float:
    """A real parameter of an FmiModel: its value given to the model, else the FMU's start value."""
    if name in model.parameters:
        return float(model.parameters[name])
    for v in model.md.modelVariables:
        if v.name == name and v.start not in (None, ""):
            return float(v.start)
    raise ValueError(f"{model.path}: no parameter {name!r} with a value (needed by the vehicle constraints)")


DEFAULT_STEERING_LIMIT = 0.61   # rad (35 deg): a road car's largest road-wheel angle
DEFAULT_SPEED_MARGIN = 0.05     # the guards and barriers at (1 + margin) v_min


def vehicle_constraints(model, steering_limit: float = DEFAULT_STEERING_LIMIT,
                        speed_margin: float = DEFAULT_SPEED_MARGIN) -> ConstraintSet:
    """The LT-CAR's constraints for a harness.pronto.fmi_model.FmiModel of the FMU: the inputs' ranges
    from the FMU's min/max (|kappa| <= 1), |delta| <= steering_limit, and v_x and the front contact
    point's speed along the steered wheel >= (1 + speed_margin) v_min (the FMU's refusals, fmu_src/
    ltcar_model_body.h), with v_min and the wheelbase a + b the FMU's parameters (the model's values)."""
    names = list(model.state_names) + list(model.input_names)
    nx, nu = model.nx, model.nu
    need = ("v_x", "v_y", "psi_dot", "delta")
    missing = [n for n in need if n not in names]
    if missing:
        raise ValueError(f"vehicle constraints need the states/inputs {missing} in the model")
    par = {n: _parameter(model, n) for n in ("v_min", "a", "b")}
    v_lim = (1.0 + speed_margin) * par["v_min"]
    lever = par["a"] + par["b"]
    sat_lo, sat_hi = model.bounds[0][nx:].copy(), model.bounds[1][nx:].copy()   # the FMU's ranges: saturated
    lo, hi = sat_lo.copy(), sat_hi.copy()
    j = model.input_names.index("delta")
    lo[j], hi[j] = max(lo[j], -steering_limit), min(hi[j], steering_limit)      # the steering limit: barrier only
    cs = bounds_constraints(nx, nu, lo, hi, model.input_names)
    iv, iy, ir, ia = (names.index(n) for n in need)
    scale = max(par["v_min"], 1.0)
    guards = (Constraint(f"v_x >= {v_lim:g}", LINEAR, iv, v_lim, scale),
              Constraint(f"front wheel speed >= {v_lim:g}", WHEEL_SPEED, iv, v_lim, scale, ia=ia, i2=iy, i3=ir,
                         lever=lever))
    return ConstraintSet(nx, nu, sat_lo, sat_hi, cs.barrier + guards, guards, cs.description + [g.name for g in guards])


# ---------------------------------------------------------------------------------- the barrier

def approximate_log_barrier(c: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """beta_delta(c), beta', beta'' (Hauser & Saccon's quadratic continuation below delta); delta = 0: the
    exact log barrier (+inf for c <= 0)."""
    c = np.asarray(c, float)
    if delta == 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            ok = c > 0
            cs = np.where(ok, c, 1.0)
            return (np.where(ok, -np.log(cs), np.inf), np.where(ok, -1.0 / cs, -np.inf),
                    np.where(ok, 1.0 / cs**2, np.inf))
    inner = c > delta
    cs = np.where(inner, c, delta)
    b = np.where(inner, -np.log(cs), 0.5 * (((c - 2 * delta) / delta) ** 2 - 1.0) - np.log(delta))
    d1 = np.where(inner, -1.0 / cs, (c - 2 * delta) / delta**2)
    d2 = np.where(inner, 1.0 / cs**2, 1.0 / delta**2)
    return b, d1, d2


class BarrierCost:
    """g_eps = h + eps sum_k h_k sum_j beta_delta(c_j(z_k)): the least-squares cost's interface
    (value, gradients, hessian_blocks) with the barrier term added."""

    def __init__(self, base: LeastSquaresCost, constraints: ConstraintSet, eps: float, delta: float) -> None:
        if not (eps >= 0 and delta >= 0):
            raise ValueError("barrier parameters eps and delta must be >= 0")
        base.check_model(constraints.nx, constraints.nu)
        self.base, self.constraints, self.eps, self.delta = base, constraints, float(eps), float(delta)
        self.t, self.h, self.wx = base.t, base.h, base.wx

    @property
    def nx(self) -> int:
        return self.base.nx

    @property
    def nu(self) -> int:
        return self.base.nu

    def check_model(self, nx: int, nu: int) -> None:
        self.base.check_model(nx, nu)

    def _z(self, X, U):
        return np.hstack([X[: len(self.h)], U[: len(self.h)]])

    def feasible(self, X, U) -> bool:
        """All barrier constraints strictly satisfied at every stage point (the barrier's domain)."""
        Z = self._z(X, U)
        return all(bool(np.all(c.raw(Z) > 0.0)) for c in self.constraints.barrier)

    def margin(self, X, U) -> float:
        """The smallest scaled value c_j(z_k) / s_j of the barrier constraints over the stage points."""
        Z = self._z(X, U)
        return min((float(np.min(c.raw(Z) / c.scale)) for c in self.constraints.barrier), default=np.inf)

    def max_step(self, traj, zeta, tau: float = 0.995) -> float:
        """Fraction to the boundary: the largest gamma <= 1 with c + gamma Dc.zeta >= (1 - tau) c at every
        stage point, for the barrier constraints (linearized), from a strictly feasible traj."""
        Z, dZ = self._z(traj.X, traj.U), self._z(zeta.X, zeta.U)
        gamma = 1.0
        for c in self.constraints.barrier:
            val, G, _ = c.derivatives(Z)
            slope = np.einsum("ki,ki->k", G, dZ)
            dec = slope < 0
            if np.any(dec):
                gamma = min(gamma, float(np.min(tau * val[dec] / -slope[dec])))
        return max(gamma, 0.0)

    def barrier_value(self, X, U) -> float:
        Z = self._z(X, U)
        tot = 0.0
        for c in self.constraints.barrier:
            tot += float(self.h @ approximate_log_barrier(c.derivatives(Z)[0], self.delta)[0])
        return tot

    def value(self, X, U) -> float:
        return self.base.value(X, U) + (self.eps * self.barrier_value(X, U) if self.eps else 0.0)

    def gradients(self, X, U):
        q, r = self.base.gradients(X, U)
        if not self.eps:
            return q, r
        nx = self.nx
        Z = self._z(X, U)
        gz = np.zeros_like(Z)
        for c in self.constraints.barrier:
            val, G, _ = c.derivatives(Z)
            gz += approximate_log_barrier(val, self.delta)[1][:, None] * G
        gz *= self.eps * self.h[:, None]
        q = q.copy()
        r = r + gz[:, nx:]
        q[: len(self.h)] += gz[:, :nx]
        return q, r

    def hessian_blocks(self, X=None, U=None):
        W, PN = self.base.hessian_blocks()
        if not self.eps or X is None:
            return W, PN
        Z = self._z(X, U)
        Wb = np.zeros_like(W)
        for c in self.constraints.barrier:
            val, G, H = c.derivatives(Z)
            _, d1, d2 = approximate_log_barrier(val, self.delta)
            # beta'' grad c grad c^T, positive semidefinite: the barrier's Hessian without beta' d2c (zero for
            # the linear constraints; left out for the wheel speed so that W stays positive semidefinite)
            Wb += d2[:, None, None] * np.einsum("ki,kj->kij", G, G)
        return W + self.eps * self.h[:, None, None] * Wb, PN
