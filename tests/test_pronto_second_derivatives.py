"""Exact costate-weighted second derivatives of the RK4 map (the FMU's ltcar_fmi2GetSecondDirectionalDerivative
carried through the stages, harness/pronto/_fmi_kernels.c) against the kernel's fallback, central differences
of exact first derivatives: equal to the differences' truncation error, which falls like the step squared."""
from __future__ import annotations

import contextlib

import numpy as np
import pytest

from harness.fmi import DEFAULT_FMU, ModelEvaluationError
from harness.presets import resolve_car

needs_fmu = pytest.mark.skipif(not DEFAULT_FMU.is_file(), reason="build the FMU with `make fmu`")


@contextlib.contextmanager
def finite_differences(model):
    """The kernel as for an FMU without the second-derivative entry point."""
    saved = model._ctx.get_second_dir_der
    model._ctx.get_second_dir_der = None
    try:
        yield
    finally:
        model._ctx.get_second_dir_der = saved


def _grid(rng, n):
    X = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(-3, 3, n),
                         rng.uniform(10, 30, n), rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n)])
    U = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n)])
    return np.full(n, 0.05), X, U, rng.normal(size=(n, 6))


@needs_fmu
@pytest.mark.parametrize("variant", [1, 2, 3])
@pytest.mark.parametrize("loss", [1, 2])
@pytest.mark.parametrize("inputs", [None, ("delta", "kappa_rear")])
def test_exact_weighted_hessians_equal_differences_of_exact_first_derivatives(variant, loss, inputs):
    from harness.pronto.fmi_model import FmiModel
    params = {**resolve_car("sports").parameters, "variant": variant, "loss_function_form": loss}
    m = FmiModel(parameters=params, inputs=inputs)
    try:
        assert m._ctx.get_second_dir_der, "the FMU exports ltcar_fmi2GetSecondDirectionalDerivative"
        h, X, U, lam = _grid(np.random.default_rng(10 * variant + loss), 6)
        U = U[:, : m.nu]
        H = m.weighted_hessians(h, X, U, lam)
        assert np.array_equal(H, np.swapaxes(H, 1, 2))
        scale = np.abs(H).max()
        assert scale > 1e-3      # the RK4 map is nonlinear here: the comparison is not vacuous
        with finite_differences(m):
            err = [np.abs(m.weighted_hessians(h, X, U, lam, rel, True) - H).max() / scale for rel in (1e-3, 1e-4)]
            err_fwd = np.abs(m.weighted_hessians(h, X, U, lam) - H).max() / scale
        # central differences: O(step^2), 10x smaller step -> ~100x smaller error
        assert err[1] < 0.03 * err[0], err
        assert err[1] < 1e-5, err
        assert err_fwd < 1e-5, err_fwd   # the default forward differences (step 1e-7) agree too
    finally:
        m.close()


@needs_fmu
def test_exact_weighted_hessians_refuse_bad_points_with_the_fmu_message():
    from harness.pronto.fmi_model import FmiModel
    m = FmiModel(parameters=resolve_car("sports").parameters)
    try:
        h, X, U, lam = _grid(np.random.default_rng(3), 4)
        slow = X.copy()
        slow[2, 3] = 0.4                       # v_x below v_min at grid index 2
        with pytest.raises(ModelEvaluationError, match=r"second derivatives at grid index 2: .*below minimum speed"):
            m.weighted_hessians(h, slow, U, lam)
        bad = X.copy()
        bad[1, 4] = np.nan
        with pytest.raises(ModelEvaluationError, match=r"grid index 1: .*v_y = nan is not a finite number"):
            m.weighted_hessians(h, bad, U, lam)
        out = U.copy()
        out[3, 2] = -1.078
        with pytest.raises(ModelEvaluationError, match=r"grid index 3: .*kappa_rear .* outside its range \[-1, 1\]"):
            m.weighted_hessians(h, X, out, lam)
        # the instance works again afterwards
        assert np.isfinite(m.weighted_hessians(h, X, U, lam)).all()
    finally:
        m.close()


@needs_fmu
@pytest.mark.parametrize("inputs", [None, ("delta", "kappa_rear")])
def test_linearize_through_the_stages_equals_the_first_order_kernel_and_feeds_the_exact_hessians(inputs):
    """linearize via the second-order entry point (kept stage derivatives) gives the first-order kernel's
    F and Fz, and weighted_hessians at its points the exact second derivatives without new FMU calls;
    at other points, or after new parameters, the kept derivatives are not used."""
    from harness.pronto.fmi_model import FmiModel
    params = resolve_car("sports").parameters
    fused = FmiModel(parameters=params, inputs=inputs)
    plain = FmiModel(parameters=params, inputs=inputs, reuse_stage_derivatives=False)
    try:
        assert fused._stage_size > 0 and plain._stage_size == 0
        h, X, U, lam = _grid(np.random.default_rng(5), 8)
        U = U[:, : fused.nu]
        fused.linearize(h, X, U)
        assert fused._stages is None        # linearize alone: the first-order kernel, nothing kept
        fused.weighted_hessians(h[:2], X[:2], U[:2], lam[:2])   # now serving second-order work
        Xa, Fa = fused.linearize(h, X, U)
        assert fused._stages is not None
        Xb, Fb = plain.linearize(h, X, U)
        assert np.allclose(Xa, Xb, rtol=1e-14, atol=1e-13)
        assert np.abs(Fa - Fb).max() < 1e-13 * np.abs(Fb).max()
        Ha = fused.weighted_hessians(h, X, U, lam)                  # from the kept stage derivatives
        Hb = plain.weighted_hessians(h, X, U, lam)                  # the FMU evaluated again
        assert np.abs(Hb).max() > 1e-3
        assert np.array_equal(Ha, Hb)
        X2 = X.copy()
        X2[3, 3] += 1.0                                              # other points: evaluated anew
        assert np.array_equal(fused.weighted_hessians(h, X2, U, lam), plain.weighted_hessians(h, X2, U, lam))
        fused.linearize(h, X, U)
        other = {**params, "m": 1.3 * params["m"]}
        fused.set_parameters(other)
        plain.set_parameters(other)
        H_other = plain.weighted_hessians(h, X, U, lam)
        assert not np.allclose(H_other, Hb)
        assert np.array_equal(fused.weighted_hessians(h, X, U, lam), H_other)
    finally:
        fused.close()
        plain.close()


@needs_fmu
@pytest.mark.parametrize("variant", [1, 2, 3])
@pytest.mark.parametrize("inputs", [None, ("delta", "kappa_rear")])
def test_first_order_kernel_through_the_vector_entry_equals_directional_derivatives(variant, inputs):
    """The first-order linearization through the FMU's vector entry point (all columns of a stage in one or
    two calls) gives the F and Fz of fmi2GetDirectionalDerivative column by column (any ME FMU's path),
    with a held input (kappa_front when only delta and kappa_rear are controlled) held in both."""
    from harness.pronto.fmi_model import FmiModel
    params = {**resolve_car("sports").parameters, "variant": variant}
    held = {"kappa_front": 0.02} if inputs else None
    model = FmiModel(parameters=params, inputs=inputs, held_inputs=held, reuse_stage_derivatives=False)
    try:
        assert model._ctx.get_vector_dir_der
        h, X, U, _ = _grid(np.random.default_rng(11), 16)
        U = U[:, : model.nu]
        Xa, Fa = model.linearize(h, X, U)
        saved = model._ctx.get_vector_dir_der
        model._ctx.get_vector_dir_der = None
        try:
            Xb, Fb = model.linearize(h, X, U)
        finally:
            model._ctx.get_vector_dir_der = saved
        assert np.abs(Fb).max() > 1.0
        assert np.allclose(Xa, Xb, rtol=1e-14, atol=1e-13)
        assert np.abs(Fa - Fb).max() < 1e-13 * np.abs(Fb).max()
    finally:
        model.close()


@needs_fmu
def test_a_second_order_method_announced_up_front_gets_its_first_linearization_through_the_stages():
    """After expect_second_derivatives (PRONTO calls it before its iterations) the first linearize already
    keeps the stage derivatives, and the weighted Hessians at its points equal a fresh evaluation."""
    from harness.pronto.fmi_model import FmiModel
    params = resolve_car("sports").parameters
    model = FmiModel(parameters=params, inputs=("delta", "kappa_rear"))
    plain = FmiModel(parameters=params, inputs=("delta", "kappa_rear"), reuse_stage_derivatives=False)
    try:
        h, X, U, lam = _grid(np.random.default_rng(17), 6)
        U = U[:, :2]
        model.expect_second_derivatives()
        model.linearize(h, X, U)
        assert model._stages is not None
        assert np.array_equal(model.weighted_hessians(h, X, U, lam), plain.weighted_hessians(h, X, U, lam))
    finally:
        model.close()
        plain.close()
