"""PRONTO's discretized dynamics evaluated through any FMI 2.0 Model Exchange FMU.

The FMU must provide directional derivatives. States are the FMU's continuous states (in the
order of <Derivatives>), inputs its real variables of causality "input" (in file order), unless
named; the FMU's other real inputs are then held constant (`held_inputs`, default 0), e.g. the
LT-CAR's slip on the axle that is not driven (Section II: u = (delta, kappa), kappa the driven
axle's slip, the other set to zero). The loops over the grid run in C (_fmi_kernels.c) and call the FMU through its FMI
function pointers; without a C compiler the same loops run in Python through fmpy (slow).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Model, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from harness.fmu import INTEGER_PARAMETERS, FmuError, ModelEvaluationError, default_fmu_path

from . import _kernels
from ._kernels import PkCtx, ptr
from .model import DiscreteModel, OutsideConstraints, VectorizedModel


class _Log:
    def __init__(self) -> None:
        self.messages: list[tuple[int, str]] = []

        def log(env, name, status, category, message):  # noqa: ARG001
            self.messages.append((int(status), (message or b"").decode(errors="replace")))
        self._cb = fmi2CallbackLoggerTYPE(log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._cb
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def last_error(self) -> str:
        for status, msg in reversed(self.messages):
            if status >= 3:
                return msg
        return "the FMU logged no message"


class FmiModel(DiscreteModel):
    """RK4-discretized dynamics of an FMI 2.0 ME FMU, with its parameters fixed."""

    def __init__(self, fmu: str | os.PathLike | None = None, parameters: Mapping[str, float | int | str] | None = None,
                 states: Sequence[str] | None = None, inputs: Sequence[str] | None = None,
                 use_c: bool = True, held_inputs: Mapping[str, float] | None = None) -> None:
        path = Path(fmu) if fmu is not None else default_fmu_path()
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no FMU there")
        md = read_model_description(str(path))
        if md.modelExchange is None:
            raise FmuError(f"{path}: the FMU has no Model Exchange interface")
        if not md.modelExchange.providesDirectionalDerivative:
            raise FmuError(f"{path}: the FMU does not provide directional derivatives (needed by PRONTO)")
        byname = {v.name: v for v in md.modelVariables}
        state_vars = [d.variable.derivative for d in md.derivatives]
        if states is not None:
            order = {v.name: i for i, v in enumerate(state_vars)}
            missing = [s for s in states if s not in order]
            if missing or len(states) != len(state_vars):
                raise FmuError(f"{path}: states must be a permutation of {[v.name for v in state_vars]}")
            state_vars = [state_vars[order[s]] for s in states]
        der_of = {d.variable.derivative.name: d.variable for d in md.derivatives}
        all_inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        if inputs is None:
            input_vars = all_inputs
        else:
            unknown = [n for n in inputs if n not in byname or byname[n] not in all_inputs]
            if unknown or len(set(inputs)) != len(inputs):
                raise FmuError(f"{path}: inputs must be distinct real inputs of the FMU "
                               f"({[v.name for v in all_inputs]}), got {list(inputs)}")
            input_vars = [byname[n] for n in inputs]
        held = dict(held_inputs or {})
        bad = [n for n in held if n not in {v.name for v in all_inputs} - {v.name for v in input_vars}]
        if bad:
            raise FmuError(f"{path}: held inputs {bad} are not FMU inputs outside the controlled ones")
        # the FMU's remaining inputs are held at constant values (0 unless given)
        self.held_inputs = {v.name: float(held.get(v.name, 0.0)) for v in all_inputs if v not in input_vars}
        self.path, self.md = path, md
        self.state_names = tuple(v.name for v in state_vars)
        self.input_names = tuple(v.name for v in input_vars)
        self.nx, self.nu = len(state_vars), len(input_vars)
        self._vr_x = [v.valueReference for v in state_vars]
        self._vr_u = [v.valueReference for v in input_vars]
        self._vr_der = [der_of[v.name].valueReference for v in state_vars]
        self._vr = {v.name: v.valueReference for v in md.modelVariables}
        def bound(v, attr, default):
            x = getattr(v, attr, None)
            return float(x) if x not in (None, "") else default
        # the variables' min/max (the FMU refuses values outside): the second-derivative steps stay inside
        self.bounds = (np.array([bound(v, "min", -np.inf) for v in state_vars + input_vars]),
                       np.array([bound(v, "max", np.inf) for v in state_vars + input_vars]))
        self.parameters = dict(parameters or {})
        self._reals, self._ints = {}, {}
        for name, value in self.parameters.items():
            if name not in byname:
                raise FmuError(f"{path}: unknown parameter {name!r}")
            var = byname[name]
            if var.type in ("Integer", "Enumeration"):
                if isinstance(value, str):
                    table = INTEGER_PARAMETERS.get(name, {})
                    items = {it.name: int(it.value) for it in getattr(var.declaredType, "items", []) or []}
                    table = {**items, **table}
                    if value not in table:
                        raise FmuError(f"parameter {name}: {value!r} is not one of {sorted(table)}")
                    value = table[value]
                self._ints[var.valueReference] = int(value)
            else:
                self._reals[var.valueReference] = float(value)
        self._unzip = Path(extract(str(path), unzipdir=tempfile.mkdtemp(prefix="pronto_fmu_")))
        self._log = _Log()
        self._m = FMU2Model(guid=md.guid, unzipDirectory=str(self._unzip),
                            modelIdentifier=md.modelExchange.modelIdentifier, instanceName="pronto")
        self._m.instantiate(callbacks=self._log.callbacks)
        self._initialize()
        self._lib = _kernels.load() if use_c else None
        self._ctx = self._make_ctx() if self._lib is not None else None
        self._py = None if self._lib is not None else VectorizedModel(self.nx, self.nu, self._f_py, self._jac_py)

    # -- FMI lifecycle
    def _initialize(self) -> None:
        m = self._m
        try:
            m.setupExperiment(startTime=0.0)
            if self._reals:
                m.setReal(list(self._reals), list(self._reals.values()))
            if self._ints:
                m.setInteger(list(self._ints), list(self._ints.values()))
            m.enterInitializationMode()
            m.exitInitializationMode()
            m.enterContinuousTimeMode()
            if self.held_inputs:
                m.setReal([self._vr[n] for n in self.held_inputs], list(self.held_inputs.values()))
        except FMICallException as exc:
            raise FmuError(f"initializing {self.path}: {self._log.last_error()}") from exc

    def _fail(self, where: str) -> ModelEvaluationError:
        msg = self._log.last_error()
        self._m.reset()
        self._initialize()
        return ModelEvaluationError(f"{where}: {msg}")

    def close(self) -> None:
        if self._m is not None:
            self._m.freeInstance()
            self._m = None
            shutil.rmtree(self._unzip, ignore_errors=True)

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _make_ctx(self) -> PkCtx:
        dll, U = self._m.dll, ctypes.c_uint
        addr = lambda name: ctypes.cast(getattr(dll, name), ctypes.c_void_p).value  # noqa: E731
        self._arr_u = (U * max(1, self.nu))(*self._vr_u)
        self._arr_der = (U * self.nx)(*self._vr_der)
        self._arr_known = (U * (self.nx + self.nu))(*(self._vr_x + self._vr_u))
        D = ctypes.c_double * (self.nx + self.nu)
        self._arr_lo, self._arr_hi = D(*self.bounds[0]), D(*self.bounds[1])
        return PkCtx(component=self._m.component, set_states=addr("fmi2SetContinuousStates"),
                     set_real=addr("fmi2SetReal"), get_derivatives=addr("fmi2GetDerivatives"),
                     get_dir_der=addr("fmi2GetDirectionalDerivative"), nx=self.nx, nu=self.nu,
                     vr_u=self._arr_u, vr_der=self._arr_der, vr_known=self._arr_known,
                     zlo=self._arr_lo, zhi=self._arr_hi)

    # -- Python path (fmpy calls per point)
    def _set(self, x, u):
        self._m.setReal(self._vr_x, list(map(float, x)))  # states are settable reals in ME continuous mode
        if self.nu:
            self._m.setReal(self._vr_u, list(map(float, u)))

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

    def _jac_py(self, X, U):
        nz = self.nx + self.nu
        out = np.empty((len(X), self.nx, nz))
        known = self._vr_x + self._vr_u
        try:
            for k in range(len(X)):
                self._m.setContinuousStates((ctypes.c_double * self.nx)(*X[k]), self.nx)
                if self.nu:
                    self._m.setReal(self._vr_u, list(map(float, U[k])))
                for j in range(nz):
                    out[k, :, j] = self._m.getDirectionalDerivative(self._vr_der, [known[j]], [1.0])
        except FMICallException:
            raise self._fail("evaluating df") from None
        return out

    # -- DiscreteModel
    def _check(self, rc: int, what: str) -> None:
        if rc:
            raise self._fail(f"{what} at grid index {rc - 1}")

    def step_all(self, h, X, U):
        if self._py is not None:
            return self._py.step_all(h, X, U)
        h, X, U = (np.ascontiguousarray(a, float) for a in (h, X, U))
        Xn = np.empty_like(X)
        self._check(self._lib.pk_step_all(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U), ptr(Xn)),
                    "RK4 step")
        return Xn

    def linearize(self, h, X, U):
        if self._py is not None:
            return self._py.linearize(h, X, U)
        h, X, U = (np.ascontiguousarray(a, float) for a in (h, X, U))
        Xn = np.empty_like(X)
        Fz = np.empty((len(h), self.nx, self.nx + self.nu))
        self._check(self._lib.pk_linearize(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U), ptr(Xn),
                                           ptr(Fz)), "linearization")
        return Xn, Fz

    def weighted_hessians(self, h, X, U, Lam, rel_step=None, central=False):
        rel_step = (1e-5 if central else 1e-7) if rel_step is None else rel_step
        if self._py is not None:
            return self._py.weighted_hessians(h, X, U, Lam, rel_step, central)
        h, X, U, Lam = (np.ascontiguousarray(a, float) for a in (h, X, U, Lam))
        nz = self.nx + self.nu
        H = np.empty((len(h), nz, nz))
        self._check(self._lib.pk_weighted_hessians(ctypes.byref(self._ctx), len(h), ptr(h), ptr(X), ptr(U),
                                                   ptr(Lam), float(rel_step), int(bool(central)), ptr(H)), "second derivatives")
        return H

    def project(self, h, x0, alpha, mu, K):
        if self._py is not None:
            return self._py.project(h, x0, alpha, mu, K)
        h, alpha, mu, K = (np.ascontiguousarray(a, float) for a in (h, alpha, mu, K))
        n = len(h)
        X = np.zeros((n + 1, self.nx)); U = np.zeros((n, self.nu))
        X[0] = x0
        self._check(self._lib.pk_project(ctypes.byref(self._ctx), n, ptr(h), ptr(alpha), ptr(mu), ptr(K),
                                         ptr(X), ptr(U)), "projection")
        return X, U

    def project_constrained(self, h, x0, alpha, mu, K, u_lo, u_hi, guards):
        if self._py is not None:
            return self._py.project_constrained(h, x0, alpha, mu, K, u_lo, u_hi, guards)
        h, alpha, mu, K, lo, hi = (np.ascontiguousarray(a, float) for a in (h, alpha, mu, K, u_lo, u_hi))
        G = np.ascontiguousarray(np.asarray(guards, float).reshape(-1, 6))
        n = len(h)
        X = np.zeros((n + 1, self.nx)); U = np.zeros((n, self.nu))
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
