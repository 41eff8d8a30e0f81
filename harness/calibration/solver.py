"""Levenberg-Marquardt within bounds, and the statistics of its optimum.

Minimizes J(theta) = sum r(theta)^2 / m over a box. Each iteration solves
(J^T J + lambda diag(J^T J)) d = -J^T r on the parameters not held at a bound by the projected gradient,
projects theta + d onto the box and evaluates the trial. A trial that does not lower the cost, or that
the model refuses (the evaluation returns None: e.g. the FMU stopped because the car spun below v_min),
is rejected and lambda grows tenfold; an accepted one shrinks lambda threefold. Trials are evaluated
without sensitivities; the Jacobian is computed only at accepted points. The solver never raises
for a refused trial, only when the starting point itself cannot be evaluated.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy import stats

from harness.calibration.intervals import pseudo_inverse

# evaluate(theta, with_jacobian) -> (residuals (m,), Jacobian (m, n) or None) or None if the model refused
Evaluation = tuple[np.ndarray, np.ndarray | None] | None


class CalibrationError(ValueError):
    """Bad calibration input, or a start the model cannot evaluate."""


@dataclass
class LmResult:
    theta: np.ndarray
    cost: float
    residuals: np.ndarray
    jacobian: np.ndarray
    iterations: int
    evaluations: int
    rejected: int
    jacobians: int = 1
    refused: list[str] = field(default_factory=list)
    message: str = ""
    history: list[float] = field(default_factory=list)


def cost_of(r: np.ndarray) -> float:
    return float(r @ r) / max(len(r), 1)


def levenberg_marquardt(evaluate: Callable[[np.ndarray, bool], Evaluation], theta0: np.ndarray, lower: np.ndarray,
                        upper: np.ndarray, max_iterations: int = 50, xtol: float = 1e-10, ftol: float = 1e-14,
                        gtol: float = 1e-12, lam0: float = 1e-3, ptol: float = 1e-12,
                        refusal: Callable[[], str] | None = None) -> LmResult:
    theta = np.clip(np.asarray(theta0, float), lower, upper)
    first = evaluate(theta, True)
    if first is None:
        why = refusal() if refusal else ""
        raise CalibrationError(f"the model cannot be evaluated at the start parameters{': ' + why if why else ''}")
    r, J = first
    cost = cost_of(r)
    lam = lam0
    res = LmResult(theta, cost, r, J, 0, 1, 0, history=[cost])
    for it in range(1, max_iterations + 1):
        res.iterations = it
        g = J.T @ r
        at_low = (theta <= lower) & (g > 0)
        at_high = (theta >= upper) & (g < 0)
        free = ~(at_low | at_high)
        if not free.any() or np.max(np.abs(g[free])) <= gtol * max(1.0, float(r @ r)):
            res.message = "gradient zero within the bounds"
            break
        H = J[:, free].T @ J[:, free]
        D = np.maximum(np.diag(H), 1e-12 * max(1.0, np.max(np.diag(H))))
        accepted = False
        while lam < 1e16:
            step = np.zeros_like(theta)
            try:
                step[free] = np.linalg.solve(H + lam * np.diag(D), -g[free])
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            trial = np.clip(theta + step, lower, upper)
            moved = trial - theta
            if np.all(np.abs(moved) <= xtol * (np.abs(theta) + xtol)):
                res.message = "step below xtol"
                break
            lin = r + J @ moved
            predicted = cost - float(lin @ lin) / len(r)   # reduction the Gauss-Newton model expects
            if predicted <= ptol * cost and lam <= lam0:
                res.message = "predicted reduction below ptol (converged)"
                break
            out = evaluate(trial, False)
            res.evaluations += 1
            if out is None:
                res.refused.append(refusal() if refusal else "refused")
                res.rejected += 1
                lam *= 10.0
                continue
            r_t = out[0]
            c_t = cost_of(r_t)
            if c_t < cost:
                full = evaluate(trial, True)
                res.jacobians += 1
                if full is None:   # cannot happen for a deterministic model; treated as a refusal
                    res.refused.append(refusal() if refusal else "refused")
                    res.rejected += 1
                    lam *= 10.0
                    continue
                J_t = full[1]
                small = (cost - c_t) <= ftol * cost
                theta, r, J, cost = trial, r_t, J_t, c_t
                lam = max(lam / 3.0, 1e-12)
                accepted = True
                res.history.append(cost)
                if small:
                    res.message = "cost reduction below ftol"
                break
            res.rejected += 1
            lam *= 10.0
        else:
            res.message = "damping exhausted (no lower cost nearby)"
        if not accepted or res.message:
            if not res.message:
                res.message = "no further decrease"
            break
    else:
        res.message = f"iteration limit {max_iterations}"
    res.theta, res.cost, res.residuals, res.jacobian = theta, cost, r, J
    return res


@dataclass
class Confidence:
    """Linearized statistics at the optimum: cov = s^2 (J^T J)^-1, s^2 = |r|^2 / (m - n) (method
    "independent"), or the sandwich covariance of harness.calibration.intervals (method "hac")."""

    std: np.ndarray            # standard errors (in the units of theta)
    half_width: np.ndarray     # 95 % two-sided half widths (Student t, m - n degrees of freedom; hac: normal)
    correlation: np.ndarray
    sigma2: float
    dof: int
    singular: bool
    method: str = "independent"
    lags: tuple[int, ...] = ()  # hac: the Bartlett bandwidth of each case


def confidence(residuals: np.ndarray, jacobian: np.ndarray, level: float = 0.95) -> Confidence:
    m, n = jacobian.shape
    dof = max(m - n, 1)
    s2 = float(residuals @ residuals) / dof
    H = jacobian.T @ jacobian
    singular = False
    try:
        # a pseudo-inverse with a relative cut: directions the data do not see get an infinite variance
        Hinv, blind = pseudo_inverse(H)
        singular = bool(blind.any())   # an eigenvector has a component > 1e-6: unseen <=> blind somewhere
        cov = Hinv * s2
        std = np.where(blind, np.inf, np.sqrt(np.maximum(np.diag(cov), 0.0)))
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.nan)
        std = np.full(n, np.inf)
        singular = True
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    t = float(stats.t.ppf(0.5 + level / 2, dof))
    return Confidence(std=std, half_width=t * std, correlation=corr, sigma2=s2, dof=dof, singular=singular)


def determined(conf: Confidence, values: np.ndarray, max_rel_half_width: float = 0.25,
               max_correlation: float = 0.95, at_bound: np.ndarray | None = None) -> list[str]:
    """Per parameter, '' when the traces determine it, else why not: a 95 % interval wider than
    +-max_rel_half_width of the value, a |correlation| above max_correlation, or held at a bound (the
    bound, not the traces, then fixes it, and the linearized interval does not apply)."""
    why = []
    for i, v in enumerate(values):
        reasons = []
        hw = conf.half_width[i]
        if at_bound is not None and at_bound[i]:
            reasons.append("at a bound")   # no interval there (the width of one is no reason)
        elif not math.isfinite(hw) or hw > max_rel_half_width * abs(v):
            reasons.append("95 % interval wider than +-" + f"{100 * max_rel_half_width:.0f} % of the value")
        row = np.abs(np.nan_to_num(conf.correlation[i], nan=0.0))
        row[i] = 0.0
        if row.size and row.max() > max_correlation:
            reasons.append(f"|correlation| {row.max():.3f} > {max_correlation}")
        why.append("; ".join(reasons))
    return why
