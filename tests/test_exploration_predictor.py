"""The continuation's secant predictor (harness.exploration.secant_predictor, secant_ratio, constant_speed)
on a known case: optima whose path deviation and inputs are linear in the speed, on a shared station grid."""
from __future__ import annotations

import numpy as np
import pytest

from harness.exploration import (
    DesiredCurve,
    constant_speed,
    exploration_strategy,
    remap_by_station,
    secant_predictor,
    secant_ratio,
)
from harness.pronto.projection import Trajectory

L, N = 100.0, 50
S = np.linspace(0.0, L, N + 1)


def straight_curve(v: float) -> DesiredCurve:
    """Constant speed v along a straight line on the station grid S (t = s / v)."""
    xd = np.zeros((N + 1, 6))
    xd[:, 0] = S
    xd[:, 3] = v
    return DesiredCurve(f"v{v:g}", S / v, xd, np.zeros((N + 1, 3)), S.copy(), xd[0].copy(), None,
                        {"v": np.full(N + 1, v)})


def optimum(v: float) -> Trajectory:
    """A stand-in optimum at speed v: lateral offset and steering linear in v, v_x = v (1 + e(s)), v_y, psi_dot
    proportional to v (so remapped to another speed they are the same shape)."""
    X = np.zeros((N + 1, 6))
    X[:, 0] = S
    X[:, 1] = 0.02 * v * np.sin(S / 10.0)
    X[:, 2] = 0.001 * v * np.cos(S / 7.0)
    X[:, 3] = v * (1.0 - 0.01 * np.sin(S / 20.0))
    X[:, 4] = v * 0.003 * np.cos(S / 9.0)
    X[:, 5] = v * 0.002 * np.sin(S / 5.0)
    U = np.column_stack([0.01 * v * np.cos(S[:-1] / 11.0), np.full(N, 0.003 * v - 0.01)])
    return Trajectory(X, U)


def test_secant_predictor_is_exact_for_optima_linear_in_the_speed():
    v1, v2, v3 = 9.5, 10.25, 10.7
    c1, c2, c3 = (straight_curve(v) for v in (v1, v2, v3))
    ratio = secant_ratio(constant_speed(c1), constant_speed(c2), constant_speed(c3))
    assert ratio == pytest.approx((v3 - v2) / (v2 - v1))
    pred = secant_predictor(optimum(v1), c1, optimum(v2), c2, c3, ratio)
    want = optimum(v3)
    np.testing.assert_allclose(pred.X[1:], want.X[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pred.U, want.U, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(pred.X[0], c3.x0)
    # the zero-order start (the last optimum carried over) misses the linear trend by (v3 - v2) x slope
    plain = remap_by_station(optimum(v2), c2, c3)
    assert np.abs(plain.X[:, 1] - want.X[:, 1]).max() > 0.5 * 0.02 * (v3 - v2)
    assert np.abs(plain.U[:, 1] - want.U[:, 1]).max() == pytest.approx(0.003 * (v3 - v2))


def test_secant_ratio_zero_is_the_last_optimum_and_bad_ratios_are_refused():
    c1, c2, c3 = (straight_curve(v) for v in (22.0, 23.0, 24.0))
    pred = secant_predictor(optimum(22.0), c1, optimum(23.0), c2, c3, 0.0)
    plain = remap_by_station(optimum(23.0), c2, c3)
    np.testing.assert_array_equal(pred.X, plain.X)
    np.testing.assert_array_equal(pred.U, plain.U)
    for bad in (-0.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="secant ratio"):
            secant_predictor(optimum(22.0), c1, optimum(23.0), c2, c3, bad)


def test_secant_ratio_needs_a_monotone_parameter():
    assert secant_ratio(22.0, 23.0, 25.0) == pytest.approx(2.0)
    assert secant_ratio(25.0, 24.0, 23.5) == pytest.approx(0.5)       # decreasing speeds
    assert secant_ratio(22.0, 23.0, 22.5) is None                      # reversed
    assert secant_ratio(22.0, 22.0, 23.0) is None                      # repeated
    assert secant_ratio(None, 23.0, 24.0) is None


def test_constant_speed_only_for_constant_speed_curves():
    c = straight_curve(11.2)
    assert constant_speed(c) == 11.2
    c.extra["v"] = np.linspace(10.0, 11.0, N + 1)
    assert constant_speed(c) is None
    del c.extra["v"]
    assert constant_speed(c) is None


def test_exploration_strategy_refuses_an_unknown_predictor():
    with pytest.raises(ValueError, match="predictor must be one of"):
        exploration_strategy(None, [], lambda c: (None, None, None), None, predictor="tangent")


def _toy_model():
    """x' = -x + (delta, kappa_rear, 0, 0, 0, 0) on the exploration's six states except v_x' = 0 (the speed
    stays the initial one), refusing |kappa_rear| > 1 as the FMU refuses a slip outside its range."""
    from harness.pronto.model import ModelEvaluationError, VectorizedModel

    def check(U):
        if np.abs(U[:, 1]).max() > 1.0:
            raise ModelEvaluationError(f"known kappa_rear = {np.abs(U[:, 1]).max():.3g} is outside its range [-1, 1]")

    def f(X, U):
        check(U)
        out = -X.copy()
        out[:, :2] += U
        out[:, 3] = 0.0
        return out

    def jac(X, U):
        check(U)
        J = np.zeros((len(X), 6, 8))
        J[:, :, :6] = -np.eye(6)
        J[:, 3, 3] = 0.0
        J[:, 0, 6] = J[:, 1, 7] = 1.0
        return J
    return VectorizedModel(6, 2, f, jac, input_names=("delta", "kappa_rear"))


def _toy_curve(v: float, kappa: float) -> DesiredCurve:
    """The toy's equilibrium at slip `kappa`, timed at constant speed v over the station grid S."""
    xd = np.zeros((N + 1, 6))
    xd[:, 1] = kappa
    xd[:, 3] = v
    ud = np.zeros((N + 1, 3))
    ud[:, 2] = kappa
    return DesiredCurve(f"v{v:g}", S / v, xd, ud, S.copy(), xd[0].copy(), None, {"v": np.full(N + 1, v)})


def _toy_run(kappas, predictor):
    from harness.pronto.regulator import RegulatorWeights
    from harness.pronto.solver import ProntoOptions
    curves = [_toy_curve(v, k) for v, k in zip((10.0, 11.0, 12.0), kappas)]
    return exploration_strategy(_toy_model(), curves, lambda c: (np.eye(6), 0.01 * np.eye(2), np.eye(6)),
                                RegulatorWeights(np.eye(6), np.eye(2)), ProntoOptions(tol=1e-12, max_iter=20),
                                predictor=predictor)


def test_exploration_strategy_starts_from_the_secant_prediction():
    """Optima linear in the speed (the toy's equilibria at slips 0.1, 0.3, 0.5): the secant start is the
    third optimum itself (no iteration needed); the last optimum as start needs iterations."""
    sec, plain = _toy_run((0.1, 0.3, 0.5), "secant"), _toy_run((0.1, 0.3, 0.5), "none")
    assert [s.start for s in sec] == ["desired curve", "last optimum", "secant predictor (ratio 1)"]
    assert plain[2].start == "last optimum"
    assert all(s.result.converged for s in sec + plain)
    assert sec[2].result.iterations == 0 < plain[2].result.iterations
    np.testing.assert_allclose(sec[2].result.traj.U[:, 1], 0.5, atol=1e-9)


def test_a_refused_secant_prediction_falls_back_to_the_last_optimum():
    """Slips 0.1, 0.8, 0.95: the secant extrapolates the slip to 1.5, beyond the model's range; the
    model refuses the predicted curve and the step starts from the last optimum instead, and converges."""
    steps = _toy_run((0.1, 0.8, 0.95), "secant")
    assert len(steps) == 3 and all(s.result.converged for s in steps)
    assert steps[2].start.startswith("last optimum (the secant predictor's curve was refused")
    assert "outside its range" in steps[2].start
    np.testing.assert_allclose(steps[2].result.traj.U[:, 1], 0.95, atol=1e-6)
