"""Confidence intervals of a least-squares fit to time series whose residuals are not independent.

The linearized covariance cov = s^2 (J^T J)^-1 (harness.calibration.solver.confidence) holds when the
residuals are independent with one variance. Residuals against measured or high-fidelity traces are
neither: the model's own error is smooth in time (neighbouring samples of a 100 Hz trace carry almost
the same error), and the signals of one case share it (v_y and psi_dot err together). The intervals
then come out far too narrow: they count 1,000 samples where the data hold a few independent ones.

The sandwich (heteroscedasticity and autocorrelation consistent, HAC) covariance of the estimator,

    cov = H^-1 B H^-1,    H = J^T J,    B = sum_cases [G_0 + sum_{l=1..L} w_l (G_l + G_l^T)],
    G_l = sum_t g_t g_{t-l}^T,    g_t = sum_signals J_{t,s}^T r_{t,s}   (the score of sample t),

with Bartlett weights w_l = 1 - l / (L + 1) (Newey & West 1987: B stays positive semi-definite), takes
the correlation between the signals of one sample and along time into account; different cases are
independent. The bandwidth L of each case follows Andrews (1991, Econometrica 59, eq. 6.2 and 6.4) for
the Bartlett kernel from AR(1) fits to the score components:

    alpha = sum_a 4 rho_a^2 sigma_a^4 / ((1 - rho_a)^6 (1 + rho_a)^2) / sum_a sigma_a^4 / (1 - rho_a)^4,
    L = 1.1447 (alpha T)^(1/3),

rho_a capped at RHO_MAX so that a near unit root does not make L the whole case. With white residuals
of one variance B ~ s^2 H and the intervals are those of the independent formula.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats

RHO_MAX = 0.97   # largest AR(1) coefficient used for the bandwidth (L ~ 190 at T = 1,000)


@dataclass(frozen=True)
class LongRunCovariance:
    """B of the sandwich and the bandwidth (lags) used for each stream."""

    matrix: np.ndarray
    lags: tuple[int, ...]


def scores(residuals: np.ndarray, jacobian: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """g_t = sum_s J[rows[t, s]]^T r[rows[t, s]]: (T, n) scores of one stream, rows (T, signals)."""
    rows = np.asarray(rows, int)
    if rows.ndim == 1:
        rows = rows[:, None]
    return np.einsum("tsn,ts->tn", jacobian[rows], residuals[rows])


def bartlett_bandwidth(g: np.ndarray) -> int:
    """Andrews' AR(1) plug-in bandwidth of the Bartlett kernel for the score series g (T, n)."""
    T = g.shape[0]
    if T < 3:
        return 0
    num = den = 0.0
    for a in range(g.shape[1]):
        x = g[:, a]
        x0, x1 = x[:-1], x[1:]
        ss = float(x0 @ x0)
        if ss <= 0.0:
            continue
        rho = float(np.clip(x0 @ x1 / ss, -RHO_MAX, RHO_MAX))
        s2 = float(np.mean((x1 - rho * x0) ** 2))
        num += 4.0 * rho ** 2 * s2 ** 2 / ((1.0 - rho) ** 6 * (1.0 + rho) ** 2)
        den += s2 ** 2 / (1.0 - rho) ** 4
    if den <= 0.0:
        return 0
    return int(min(T - 1, math.floor(1.1447 * (num / den * T) ** (1.0 / 3.0))))


def long_run_covariance(score_series: Sequence[np.ndarray], lags: Sequence[int] | None = None) -> LongRunCovariance:
    """B = sum over independent streams of the Bartlett-weighted autocovariance sums of their scores;
    lags per stream (default: bartlett_bandwidth of each)."""
    n = score_series[0].shape[1]
    B = np.zeros((n, n))
    used = []
    for k, g in enumerate(score_series):
        L = bartlett_bandwidth(g) if lags is None else int(lags[k])
        used.append(L)
        B += g.T @ g
        for lag in range(1, L + 1):
            G = g[lag:].T @ g[:-lag]
            B += (1.0 - lag / (L + 1.0)) * (G + G.T)
    return LongRunCovariance(matrix=B, lags=tuple(used))


def pseudo_inverse(H: np.ndarray, rel_cut: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """(H^+ with a relative eigenvalue cut, mask of the parameters in a direction the data do not see)."""
    w, V = np.linalg.eigh(H)
    cut = w.max() * rel_cut if w.size and w.max() > 0 else 0.0
    seen = w > cut
    Hinv = (V[:, seen] / w[seen]) @ V[:, seen].T
    blind = np.abs(V[:, ~seen]).max(axis=1) > 1e-6 if np.any(~seen) else np.zeros(H.shape[0], bool)
    return Hinv, blind


@dataclass(frozen=True)
class SandwichIntervals:
    std: np.ndarray
    half_width: np.ndarray
    correlation: np.ndarray
    lags: tuple[int, ...]
    singular: bool


def sandwich_intervals(residuals: np.ndarray, jacobian: np.ndarray, streams: Sequence[np.ndarray],
                       level: float = 0.95) -> SandwichIntervals:
    """Standard errors, two-sided `level` half widths (normal quantile: the HAC estimator is
    asymptotic) and correlations from cov = H^+ B H^+; streams are the row-index arrays (T, signals)
    of the independent cases, in time order."""
    H = jacobian.T @ jacobian
    Hinv, blind = pseudo_inverse(H)
    lrc = long_run_covariance([scores(residuals, jacobian, rows) for rows in streams])
    cov = Hinv @ lrc.matrix @ Hinv
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    std = np.where(blind, np.inf, std)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    z = float(stats.norm.ppf(0.5 + level / 2))
    return SandwichIntervals(std=std, half_width=z * std, correlation=corr, lags=lrc.lags,
                             singular=bool(blind.any()))
