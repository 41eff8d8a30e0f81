"""Algorithm 1 (harness.continuation) on curves whose zero sets are known in closed form."""
import numpy as np
import pytest

from harness.continuation import ContinuationError, ContinuationOptions, refine_turning_point, trace_curve, unit_tangent

OPTS = ContinuationOptions(step_initial=0.05, step_max=0.1, tol=1e-12, max_steps=500)


def parabola(eta):          # a = 1 - b^2: a fold in a at b = 0, a = 1
    a, b = eta
    return np.array([a + b * b - 1.0])


def parabola_jac(eta):
    return np.array([[1.0, 2.0 * eta[1]]])


def test_traces_through_the_fold_and_stops_on_request():
    res = trace_curve(parabola, parabola_jac, [0.0, -1.0], direction=[1.0, 0.0], options=OPTS,
                      stop=lambda eta: "back to a = 0" if eta[1] > 0 and eta[0] <= 0 else None)
    assert res.stop_reason == "back to a = 0"
    assert np.all(res.residual_norms <= 1e-12)
    assert np.all(np.abs(res.points[:, 0] + res.points[:, 1] ** 2 - 1.0) <= 1e-12)
    # went through the fold: b changes sign, a rises to ~1 then falls
    assert res.points[0, 1] < 0 < res.points[-1, 1]
    assert res.points[:, 0].max() > 0.99
    # consistent orientation: successive tangents never reverse
    assert np.all(np.einsum("ij,ij->i", res.tangents[1:], res.tangents[:-1]) > 0)
    # chord lengths bounded by the maximum step (plus the corrector's move)
    assert np.max(np.linalg.norm(np.diff(res.points, axis=0), axis=1)) <= 1.5 * OPTS.step_max


def test_turning_point_refinement_is_exact():
    res = trace_curve(parabola, parabola_jac, [0.0, -1.0], direction=[1.0, 0.0], options=OPTS,
                      stop=lambda eta: "past" if eta[1] > 0.5 else None)
    ta = res.tangents[:, 0]
    i = int(np.flatnonzero(np.sign(ta[:-1]) != np.sign(ta[1:]))[0])
    p, t = refine_turning_point(parabola, parabola_jac, res.points[i], res.points[i + 1], 0)
    assert abs(p[0] - 1.0) < 1e-12 and abs(p[1]) < 1e-7
    assert abs(t[0]) < 1e-7


def test_step_halving_on_model_refusal_records_the_message():
    class Refused(Exception):
        pass

    def refusing(eta):
        if eta[1] > 0.3:
            raise Refused("b beyond 0.3 is refused")
        return parabola(eta)

    res = trace_curve(refusing, parabola_jac, [0.0, -1.0], direction=[1.0, 0.0], options=OPTS, recoverable=(Refused,))
    assert "b beyond 0.3 is refused" in res.stop_reason
    assert res.rejected_steps > 0
    assert 0.3 - 1e-5 < res.points[-1, 1] <= 0.3


def test_growth_and_halving_adapt_the_step():
    # a circle of radius 1: constant curvature, the step should grow to step_max
    def circle(eta):
        return np.array([eta[0] ** 2 + eta[1] ** 2 - 1.0])

    def circle_jac(eta):
        return np.array([[2 * eta[0], 2 * eta[1]]])

    res = trace_curve(circle, circle_jac, [1.0, 0.0], direction=[0.0, 1.0], options=OPTS, stop=None)
    steps = np.linalg.norm(np.diff(res.points, axis=0), axis=1)
    assert steps[0] < steps[-1] <= OPTS.step_max * 1.01
    assert res.stop_reason.startswith("reached max_steps")


def test_bad_starts_are_errors():
    with pytest.raises(ContinuationError, match="not a zero"):
        trace_curve(parabola, parabola_jac, [0.5, 0.0], direction=[1.0, 0.0])
    with pytest.raises(ContinuationError, match="full rank"):
        trace_curve(lambda e: np.array([0.0]), lambda e: np.zeros((1, 2)), [0.0, 0.0], direction=[1.0, 0.0])
    with pytest.raises(ContinuationError, match="shape"):
        trace_curve(parabola, lambda e: np.zeros((2, 2)), [0.0, -1.0], direction=[1.0, 0.0])
    with pytest.raises(ContinuationError):
        ContinuationOptions(step_min=1.0, step_initial=0.1)


def test_unit_tangent_spans_the_kernel():
    d = np.array([[1.0, 2.0, 3.0, 4.0], [0.0, 1.0, -1.0, 2.0], [2.0, 0.0, 1.0, 1.0]])
    t = unit_tangent(d)
    assert abs(np.linalg.norm(t) - 1) < 1e-14 and np.linalg.norm(d @ t) < 1e-13


def test_find_root():
    from harness.continuation import find_root
    assert abs(find_root(lambda x: x ** 3 - 2.0, 0.0, 2.0) - 2 ** (1 / 3)) < 1e-12
    assert abs(find_root(lambda x: np.tanh(50 * (x - 0.3)), 0.0, 1.0) - 0.3) < 1e-12
    with pytest.raises(ContinuationError, match="same sign"):
        find_root(lambda x: x * x + 1, -1.0, 1.0)
