"""PRONTO's discretized dynamics evaluated through any FMI 2.0 Model Exchange FMU.

The FMU must provide directional derivatives. States are the FMU's continuous states (in the order of
<Derivatives>), inputs its real variables of causality "input" (in file order), unless named; the FMU's
other real inputs are then held constant (`held_inputs`, default 0), e.g. the LT-CAR's slip on the axle
that is not driven (Section II: u = (delta, kappa), kappa the driven axle's slip, the other set to zero).
The loops over the grid run in C (_fmi_kernels.c, built by `make kernels`) and call the FMU through its
FMI function pointers.
"""
from __future__ import annotations

import ctypes
import os
from typing import Mapping, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from harness.fmi import FmuError, FmuInstance, LoadedFmu, ModelEvaluationError, ParameterSet
from harness.fmi.instance import MODEL_EXCHANGE

from . import _kernels
from ._kernels import PkCtx, ptr
from .model import DiscreteModel, OutsideConstraints


class FmiModel(DiscreteModel):
    """RK4-discretized dynamics of an FMI 2.0 ME FMU, with its parameters fixed."""

    def __init__(self, fmu: LoadedFmu | str | os.PathLike | None = None,
                 parameters: Mapping[str, float | int | str] | None = None,
                 states: Sequence[str] | None = None, inputs: Sequence[str] | None = None,
                 held_inputs: Mapping[str, float] | None = None, reuse_stage_derivatives: bool = True) -> None:
        """reuse_stage_derivatives: where the FMU gives exact second derivatives, once weighted_hessians
        has been called (the model serves a second-order method), linearize through the second-order
        entry point and keep the stage derivatives, so that weighted_hessians at the same grid points
        (PRONTO's next call) needs no further FMU evaluation. Users of linearize alone keep the cheaper
        first-order kernel."""
        self._owns_fmu = not isinstance(fmu, LoadedFmu)
        loaded = fmu if isinstance(fmu, LoadedFmu) else LoadedFmu.load(fmu)
        path = loaded.path
        md = loaded.model_description
        if md.modelExchange is None:
            raise FmuError(f"{path}: the FMU has no Model Exchange interface")
        if not md.modelExchange.providesDirectionalDerivative:
            raise FmuError(f"{path}: the FMU does not provide directional derivatives (needed by PRONTO)")
        state_names = list(loaded.state_names())
        if states is not None:
            if sorted(states) != sorted(state_names) or len(states) != len(state_names):
                raise FmuError(f"{path}: states must be a permutation of {state_names}")
            state_names = list(states)
        all_inputs = list(loaded.input_names())
        if inputs is None:
            input_names = all_inputs
        else:
            unknown = [n for n in inputs if n not in all_inputs]
            if unknown or len(set(inputs)) != len(inputs):
                raise FmuError(f"{path}: inputs must be distinct real inputs of the FMU ({all_inputs}), "
                               f"got {list(inputs)}")
            input_names = list(inputs)
        held = dict(held_inputs or {})
        bad = [n for n in held if n not in set(all_inputs) - set(input_names)]
        if bad:
            raise FmuError(f"{path}: held inputs {bad} are not FMU inputs outside the controlled ones")
        # the FMU's remaining inputs are held at constant values (0 unless given)
        self.held_inputs = {n: float(held.get(n, 0.0)) for n in all_inputs if n not in input_names}
        self.fmu, self.path, self.md = loaded, path, md
        self.state_names = tuple(state_names)
        self.input_names = tuple(input_names)
        self.nx, self.nu = len(state_names), len(input_names)
        derivative_of = dict(zip(loaded.state_names(), loaded.derivative_names()))
        self._vr = dict(loaded.vr)
        self._vr_x = [self._vr[n] for n in state_names]
        self._vr_u = [self._vr[n] for n in input_names]
        self._vr_der = [self._vr[derivative_of[n]] for n in state_names]
        # the variables' min/max (the FMU refuses values outside): the second-derivative steps stay inside
        ranges = [loaded.value_range(n) for n in state_names + input_names]
        self.bounds = (np.array([lo for lo, _ in ranges]), np.array([hi for _, hi in ranges]))
        self.parameters = dict(parameters or {})
        self._values = ParameterSet.from_mapping(loaded, self.parameters)
        self._instance = FmuInstance(loaded, MODEL_EXCHANGE, name="pronto")
        self._m = self._instance.fmu_object
        self._log = self._instance.logger
        self._initialize()
        self._lib = _kernels.load()
        self._ctx = self._make_ctx()
        self._stage_size = int(self._lib.pk_stage_size(ctypes.byref(self._ctx))) if reuse_stage_derivatives else 0
        self._stages: tuple | None = None   # (h, X, U, S) of the last linearize through the stages
        self._second_order_used = False      # weighted_hessians called: linearize keeps the stages

    # -- FMI lifecycle
    def _initialize(self) -> None:
        self._instance.initialize(self._values, self.held_inputs)

    def _fail(self, where: str) -> ModelEvaluationError:
        msg = self._log.last_error()
        self._stages = None
        self._instance.reset()
        self._initialize()
        return ModelEvaluationError(f"{where}: {msg}")

    def set_parameters(self, parameters: Mapping[str, float | int | str]) -> None:
        """Other parameter values on the same instance (fmi2Reset, then initialization): much cheaper
        than a new FmiModel. FmuError if the FMU refuses them (the next call resets it again)."""
        self.parameters = dict(parameters)
        self._stages = None
        self._values = ParameterSet.from_mapping(self.fmu, self.parameters)
        self._instance.reset()
        self._initialize()

    def close(self) -> None:
        if self._instance is not None:
            self._instance.free()
            self._instance = None
            self._m = None
            if self._owns_fmu:
                self.fmu.cleanup()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _make_ctx(self) -> PkCtx:
        U = ctypes.c_uint
        addr = self._instance.function_address
        self._arr_u = (U * max(1, self.nu))(*self._vr_u)
        self._arr_der = (U * self.nx)(*self._vr_der)
        self._arr_known = (U * (self.nx + self.nu))(*(self._vr_x + self._vr_u))
        D = ctypes.c_double * (self.nx + self.nu)
        self._arr_lo, self._arr_hi = D(*self.bounds[0]), D(*self.bounds[1])
        # exact second derivatives where the FMU exports the LT-CAR extension (docs/model.md), else differences
        dd2 = getattr(self._m.dll, "ltcar_fmi2GetSecondDirectionalDerivative", None)
        # exact parameter sensitivities where it exports the LT-CAR vector extension, else differences in p
        vdd = getattr(self._m.dll, "ltcar_fmi2GetVectorDirectionalDerivative", None)
        return PkCtx(get_second_dir_der=ctypes.cast(dd2, ctypes.c_void_p).value if dd2 is not None else None,
                     get_vector_dir_der=ctypes.cast(vdd, ctypes.c_void_p).value if vdd is not None else None,
                     component=self._m.component, set_states=addr("fmi2SetContinuousStates"),
                     set_real=addr("fmi2SetReal"), get_derivatives=addr("fmi2GetDerivatives"),
                     get_dir_der=addr("fmi2GetDirectionalDerivative"), nx=self.nx, nu=self.nu,
                     vr_u=self._arr_u, vr_der=self._arr_der, vr_known=self._arr_known,
                     zlo=self._arr_lo, zhi=self._arr_hi)

    # -- pointwise evaluations (fmpy calls per point)
    def _f_py(self, X, U):
        out = np.empty((len(X), self.nx))
        try:
            for k in range(len(X)):
                self._m.setContinuousStates((ctypes.c_double * self.nx)(*X[k]), self.nx)
                if self.nu:
                    self._m.setReal(self._vr_u, list(map(float, U[k])))
                out[k] = self._m.getReal(self._vr_der)
        except FMICallException:
            raise self._fail("evaluating f") from None
        return out

    # -- DiscreteModel
    def _check(self, rc: int, what: str) -> None:
        if rc:
            raise self._fail(f"{what} at grid index {rc - 1}")

    def step_all(self, h, X, U, U1=None):
        """F(X[k], U[k]) for every k, the input held over the step, or with U1 ramping linearly from U[k] to
        U1[k] (the stages at U[k], the midpoint, U1[k])."""
        h, X, U = (np.ascontiguousarray(a, float) for a in (h, X, U))
        U1 = _end_inputs(U1, U)
        Xn = np.empty_like(X)
        self._check(self._lib.pk_step_all(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U), _ptr_or_null(U1),
                                          ptr(Xn)), "RK4 step")
        return Xn

    def increment_all(self, h, X, U):
        """F(X[k], U[k]) - X[k], without rounding to the size of X (for differences in a parameter)."""
        h, X, U = (np.ascontiguousarray(a, float) for a in (h, X, U))
        D = np.empty_like(X)
        self._check(self._lib.pk_increment_all(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U), ptr(D)),
                    "RK4 step")
        return D

    def linearize(self, h, X, U):
        h, X, U = (np.ascontiguousarray(a, float) for a in (h, X, U))
        Xn = np.empty_like(X)
        Fz = np.empty((len(h), self.nx, self.nx + self.nu))
        if self._stage_size and self._second_order_used and self._ctx.get_second_dir_der:
            # f, f' and f'' at the stage points in one FMU call each; f'' kept for weighted_hessians
            self._stages = None
            S = np.empty((len(h), self._stage_size))
            self._check(self._lib.pk_linearize_stages(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U),
                                                      ptr(Xn), ptr(Fz), ptr(S)), "linearization")
            self._stages = (h.copy(), X.copy(), U.copy(), S)
            return Xn, Fz
        self._check(self._lib.pk_linearize(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U), ptr(Xn),
                                           ptr(Fz)), "linearization")
        return Xn, Fz

    def sensitivities(self, h, X, U, perturbed: Sequence["FmiModel"], dp, central: bool = True,
                      U1=None) -> np.ndarray:
        """S[k] = dX[k]/dp along X (n + 1 points, inputs U[k] held over step k, or with U1 ramping from U[k]
        to U1[k] as in step_all), S[0] = 0, in one C pass:
        S_{k+1} = F_x S_k + F_p (F_x S_k by directional derivatives seeded with the columns of S_k, F_p by
        differences of the RK4 increment against `perturbed`: one instance per parameter at p + dp
        (forward), or two, at p + dp then p - dp (central)). (n + 1, nx, npar)."""
        h, X, U, dp = (np.ascontiguousarray(a, float) for a in (h, X, U, dp))
        U1 = _end_inputs(U1, U)
        npar = len(dp)
        if len(perturbed) != (2 if central else 1) * npar:
            kind = "central" if central else "forward"
            raise ValueError(f"{len(perturbed)} perturbed instances for {npar} parameters ({kind})")
        if npar > 32:
            raise ValueError(f"at most 32 parameters, got {npar}")
        ctxs = (PkCtx * len(perturbed))(*(m._ctx for m in perturbed))
        S = np.empty((len(h) + 1, self.nx, npar))
        rc = self._lib.pk_sensitivities(ctypes.byref(self._ctx), ctxs, npar, int(bool(central)), ptr(dp), len(h),
                                        ptr(h), ptr(X), ptr(U), _ptr_or_null(U1), ptr(S))
        if rc:   # the base or a perturbed instance refused: all are reset, the message says which
            where = f"sensitivities at grid index {rc - 1}"
            msgs = [m._log.last_error() for m in perturbed if m._log.errors()]
            for m in perturbed:
                m._instance.reset()
                m._initialize()
            if self._log.errors() or not msgs:
                raise self._fail(where)
            raise ModelEvaluationError(f"{where} (an instance with a perturbed parameter): {msgs[-1]}")
        return S

    @property
    def exact_parameter_derivatives(self) -> bool:
        """Whether the FMU exports ltcar_fmi2GetVectorDirectionalDerivative (derivatives with respect to
        parameters, docs/model.md): exact_sensitivities and output_sensitivities need it."""
        return bool(self._ctx.get_vector_dir_der)

    def _parameter_vrs(self, names: Sequence[str]):
        missing = [n for n in names if n not in self._vr]
        if missing:
            raise FmuError(f"{self.path}: no variable(s) {missing}")
        if not 1 <= len(names) <= 32:
            raise ValueError(f"1 to 32 parameters, got {len(names)}")
        return (ctypes.c_uint * len(names))(*(self._vr[n] for n in names))

    def exact_sensitivities(self, h, X, U, names: Sequence[str], U1=None) -> np.ndarray:
        """S[k] = dX[k]/dp for the parameters `names`, exactly: S_{k+1} = F_x S_k + F_p with the chain rule
        through the RK4 stages, one call of the FMU's vector entry point per stage for all parameters (seeds
        on the stage point and on the parameters). X the n + 1 points the map is linearized along, inputs
        U[k] held over step k (or with U1 ramping from U[k] to U1[k] as in step_all), S[0] = 0.
        (n + 1, nx, npar)."""
        if not self.exact_parameter_derivatives:
            raise FmuError(f"{self.path}: the FMU does not export ltcar_fmi2GetVectorDirectionalDerivative")
        h, X, U = (np.ascontiguousarray(a, float) for a in (h, X, U))
        U1 = _end_inputs(U1, U)
        vrs = self._parameter_vrs(names)
        S = np.empty((len(h) + 1, self.nx, len(names)))
        self._check(self._lib.pk_sensitivities_exact(ctypes.byref(self._ctx), len(names), vrs, len(h), ptr(h), ptr(X),
                                                     ptr(U), _ptr_or_null(U1), ptr(S)), "sensitivities")
        return S

    def output_sensitivities(self, X, U, outputs: Sequence[str], S, names: Sequence[str]):
        """The named outputs y = g(x, u; p) at each (X[k], U[k]) and dy/dp = g_x S[k] + g_p, exactly (the
        vector entry point, seeds S[k] on the states and the unit vectors on the parameters):
        ((m, nout), (m, nout, npar))."""
        if not self.exact_parameter_derivatives:
            raise FmuError(f"{self.path}: the FMU does not export ltcar_fmi2GetVectorDirectionalDerivative")
        X, U, S = (np.ascontiguousarray(a, float) for a in (X, U, S))
        missing = [n for n in outputs if n not in self._vr]
        if missing:
            raise FmuError(f"{self.path}: no variable(s) {missing}")
        vrs = self._parameter_vrs(names)
        out = (ctypes.c_uint * len(outputs))(*(self._vr[n] for n in outputs))
        Y = np.empty((len(X), len(outputs)))
        dY = np.empty((len(X), len(outputs), len(names)))
        self._check(self._lib.pk_output_sensitivities(ctypes.byref(self._ctx), len(names), vrs, len(outputs), out,
                                                      len(X), ptr(X), ptr(U), ptr(S), ptr(Y), ptr(dY)),
                    "output sensitivities")
        return Y, dY

    def expect_second_derivatives(self) -> None:
        # the next linearizations go through the second-order entry point at once (no first-order one
        # whose points the first weighted_hessians call would have to evaluate again)
        self._second_order_used = True

    def weighted_hessians(self, h, X, U, Lam, rel_step=None, central=False):
        rel_step = (1e-5 if central else 1e-7) if rel_step is None else rel_step
        h, X, U, Lam = (np.ascontiguousarray(a, float) for a in (h, X, U, Lam))
        nz = self.nx + self.nu
        H = np.empty((len(h), nz, nz))
        self._second_order_used = True
        st = self._stages
        if (st is not None and self._ctx.get_second_dir_der
                and all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(st[:3], (h, X, U)))):
            # the points of the last linearization: its stage derivatives, no FMU call
            self._lib.pk_weighted_hessians_stages(ctypes.byref(self._ctx), len(h), ptr(h), ptr(Lam), ptr(st[3]),
                                                  ptr(H))
            return H
        self._check(self._lib.pk_weighted_hessians(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U),
                                                   ptr(Lam), float(rel_step), int(bool(central)), ptr(H)), "second derivatives")
        return H

    def project(self, h, x0, alpha, mu, K):
        h, alpha, mu, K = (np.ascontiguousarray(a, float) for a in (h, alpha, mu, K))
        n = len(h)
        X = np.zeros((n + 1, self.nx))
        U = np.zeros((n, self.nu))
        X[0] = x0
        self._check(self._lib.pk_project(ctypes.byref(self._ctx), n, ptr(h), ptr(alpha), ptr(mu), ptr(K),
                                         ptr(X), ptr(U)), "projection")
        return X, U

    def simulate(self, h, x0, U, U1=None):
        """The open-loop trajectory x_{k+1} = F(x_k, u_k) from x0 (inputs U[k] held over step k; an input
        equal to the previous step's is not set again; with U1 ramping from U[k] to U1[k] as in step_all):
        (n + 1, nx)."""
        h, U = (np.ascontiguousarray(a, float) for a in (h, U))
        U1 = _end_inputs(U1, U)
        X = np.empty((len(h) + 1, self.nx))
        X[0] = x0
        self._check(self._lib.pk_simulate(ctypes.byref(self._ctx), len(h), ptr(h), ptr(U), _ptr_or_null(U1), ptr(X)),
                    "simulation")
        return X

    def project_constrained(self, h, x0, alpha, mu, K, u_lo, u_hi, guards):
        h, alpha, mu, K, lo, hi = (np.ascontiguousarray(a, float) for a in (h, alpha, mu, K, u_lo, u_hi))
        G = np.ascontiguousarray(np.asarray(guards, float).reshape(-1, 6))
        n = len(h)
        X = np.zeros((n + 1, self.nx))
        U = np.zeros((n, self.nu))
        X[0] = x0
        rc = self._lib.pk_project_constrained(ctypes.byref(self._ctx), n, ptr(h), ptr(alpha), ptr(mu), ptr(K),
                                              ptr(lo), ptr(hi), len(G), ptr(G), ptr(X), ptr(U))
        if rc < 0:
            raise OutsideConstraints(-rc - 1)
        self._check(rc, "projection")
        return X, U

    # -- extras
    def derivatives(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """f at each (X[k], U[k])."""
        return self._f_py(np.atleast_2d(X), np.atleast_2d(U))

    def outputs(self, X: np.ndarray, U: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """Named FMU variables at each (X[k], U[k]): (m, len(names))."""
        missing = [n for n in names if n not in self._vr]
        if missing:
            raise FmuError(f"{self.path}: no variable(s) {missing}")
        vrs = [self._vr[n] for n in names]
        out = np.empty((len(X), len(vrs)))
        try:
            for k in range(len(X)):
                self._m.setContinuousStates((ctypes.c_double * self.nx)(*X[k]), self.nx)
                if self.nu:
                    self._m.setReal(self._vr_u, list(map(float, U[k])))
                out[k] = self._m.getReal(vrs)
        except FMICallException:
            raise self._fail("evaluating outputs") from None
        return out

    def output_jacobian(self, X: np.ndarray, U: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """d(named outputs)/d(states, inputs) at each (X[k], U[k]) from fmi2GetDirectionalDerivative:
        (m, len(names), nx + nu)."""
        missing = [n for n in names if n not in self._vr]
        if missing:
            raise FmuError(f"{self.path}: no variable(s) {missing}")
        vrs = [self._vr[n] for n in names]
        known = self._vr_x + self._vr_u
        nz = self.nx + self.nu
        out = np.empty((len(X), len(vrs), nz))
        try:
            for k in range(len(X)):
                self._m.setContinuousStates((ctypes.c_double * self.nx)(*X[k]), self.nx)
                if self.nu:
                    self._m.setReal(self._vr_u, list(map(float, U[k])))
                for j in range(nz):
                    seed = [0.0] * nz
                    seed[j] = 1.0
                    out[k, :, j] = self._m.getDirectionalDerivative(vrs, known, seed)
        except FMICallException:
            raise self._fail("evaluating output derivatives") from None
        return out


def _end_inputs(U1, U: np.ndarray):
    """The end-of-step inputs as a C array of U's shape, or None (the inputs held)."""
    if U1 is None:
        return None
    U1 = np.ascontiguousarray(U1, float)
    if U1.shape != U.shape:
        raise ValueError(f"end-of-step inputs U1 must have the shape of U {U.shape}, got {U1.shape}")
    return U1


def _ptr_or_null(a):
    return None if a is None else ptr(a)
