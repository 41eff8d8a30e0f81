"""The calibration's confidence intervals with residuals correlated in time (harness.calibration.intervals)."""
import numpy as np
import pytest

from harness.calibration.intervals import bartlett_bandwidth, long_run_covariance, sandwich_intervals
from harness.calibration.solver import confidence


def _ar1(rng, T, rho, sigma):
    e = np.empty(T)
    e[0] = rng.normal(scale=sigma / np.sqrt(1 - rho ** 2))
    w = rng.normal(scale=sigma, size=T)
    for t in range(1, T):
        e[t] = rho * e[t - 1] + w[t]
    return e


def _coverage(rho, reps=300, T=600, seed=20261215):
    """Share of reps whose 95 % intervals contain the true slope and offset of a linear fit to a smooth
    regressor with AR(1) errors: (independent formula, sandwich)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)
    J = np.column_stack([np.ones(T), np.sin(2 * np.pi * t / 300.0)])
    truth = np.array([0.3, 1.0])
    hits = np.zeros((2, 2))
    for _ in range(reps):
        y = J @ truth + _ar1(rng, T, rho, 0.1)
        theta, *_ = np.linalg.lstsq(J, y, rcond=None)
        r = J @ theta - y
        classic = confidence(r, J)
        hac = sandwich_intervals(r, J, [np.arange(T)[:, None]])
        hits[0] += np.abs(theta - truth) <= classic.half_width
        hits[1] += np.abs(theta - truth) <= hac.half_width
    return hits / reps


def test_white_residuals_give_the_independent_intervals():
    rng = np.random.default_rng(1)
    T = 4000
    J = np.column_stack([np.ones(T), rng.normal(size=T)])
    r = rng.normal(scale=0.2, size=T)
    r -= J @ np.linalg.lstsq(J, r, rcond=None)[0]     # residuals of a fit: orthogonal to J
    classic, hac = confidence(r, J), sandwich_intervals(r, J, [np.arange(T)[:, None]])
    assert hac.lags[0] <= 5
    np.testing.assert_allclose(hac.std, classic.std, rtol=0.1)


def test_correlated_residuals_widen_the_intervals_towards_their_nominal_coverage():
    # measured (300 reps): rho 0.5 independent 0.74/0.78, sandwich 0.90/0.92; rho 0.95 independent
    # 0.22/0.33, sandwich 0.78/0.78 (docs/calibration.md)
    classic, hac = _coverage(rho=0.5)
    assert classic.max() < 0.85 and hac.min() > 0.87, (classic, hac)
    # the independent formula counts 600 samples where ~15 independent ones are: far below 95 %;
    # the sandwich is much nearer, still short of it (the known small-sample bias of HAC estimators)
    classic, hac = _coverage(rho=0.95)
    assert classic.max() < 0.4 and hac.min() > 0.72, (classic, hac)


def test_bandwidth_grows_with_the_correlation():
    rng = np.random.default_rng(3)
    lags = [bartlett_bandwidth(_ar1(rng, 2000, rho, 1.0)[:, None]) for rho in (0.0, 0.5, 0.9, 0.99)]
    assert lags == sorted(lags) and lags[0] <= 3 and lags[-1] > 50, lags


def test_streams_are_independent_and_signals_of_one_sample_are_summed():
    rng = np.random.default_rng(4)
    g1, g2 = rng.normal(size=(50, 2)), rng.normal(size=(70, 2))
    B = long_run_covariance([g1, g2], lags=[0, 0]).matrix
    np.testing.assert_allclose(B, g1.T @ g1 + g2.T @ g2)
    # two signals that err together count as one score per sample
    T = 30
    J = rng.normal(size=(2 * T, 2))
    r = rng.normal(size=2 * T)
    rows = np.arange(2 * T).reshape(T, 2)
    from harness.calibration.intervals import scores
    g = scores(r, J, rows)
    np.testing.assert_allclose(g[5], J[10] * r[10] + J[11] * r[11])


def test_an_unseen_direction_has_an_infinite_interval():
    T = 100
    J = np.column_stack([np.ones(T), np.zeros(T)])
    r = np.random.default_rng(5).normal(size=T)
    hac = sandwich_intervals(r, J, [np.arange(T)[:, None]])
    assert np.isfinite(hac.std[0]) and hac.std[1] == np.inf and hac.singular


@pytest.mark.parametrize("bad", ["bootstrap", ""])
def test_unknown_interval_method_is_refused(bad):
    from harness.calibration.problem import calibrate
    from harness.calibration.solver import CalibrationError
    with pytest.raises(CalibrationError, match="intervals"):
        calibrate(None, intervals=bad)
