"""f(x, u), outputs and exact Jacobians of an FMU at arbitrary points, through FMI 2.0 Model Exchange.

For the equilibrium solver (Section III) and anything else that evaluates the model pointwise:
x are the continuous states, u the real inputs (both in the model description's order; for the LT-CAR
x = (x, y, psi, v_x, v_y, psi_dot), u = (delta, kappa_front, kappa_rear)); the Jacobians come from
fmi2GetDirectionalDerivative (exact in the LT-CAR FMU). Parameters are fixed per evaluator.
"""
from __future__ import annotations

import ctypes
import os
from typing import Mapping, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from harness.fmi.archive import LoadedFmu, ModelEvaluationError
from harness.fmi.instance import MODEL_EXCHANGE, FmuInstance
from harness.fmi.parameters import ParameterSet, Value


class ModelExchangeEvaluator:
    """Pointwise evaluation of one FMU with fixed parameters; a refused point raises
    ModelEvaluationError with the FMU's message and leaves the evaluator usable."""

    def __init__(self, fmu: LoadedFmu | str | os.PathLike | None = None,
                 parameters: Mapping[str, Value] | None = None, instance_name: str = "evaluator") -> None:
        self.fmu = fmu if isinstance(fmu, LoadedFmu) else LoadedFmu.load(fmu)
        self.parameters = dict(parameters or {})
        self._values = ParameterSet.from_mapping(self.fmu, self.parameters)
        self.state_names = self.fmu.state_names()
        self.input_names = self.fmu.input_names()
        self.nx, self.nu = len(self.state_names), len(self.input_names)
        vr = self.fmu.vr
        self._x_vr = [vr[n] for n in self.state_names]
        self._u_vr = [vr[n] for n in self.input_names]
        self._der_vr = [vr[n] for n in self.fmu.derivative_names()]
        self._instance = FmuInstance(self.fmu, MODEL_EXCHANGE, name=instance_name)
        self._model = self._instance.fmu_object
        self._xbuf = (ctypes.c_double * self.nx)()
        self._dxbuf = (ctypes.c_double * self.nx)()
        self._instance.initialize(self._values)

    # -- lifecycle
    def _recover(self) -> None:
        self._instance.reset()
        self._instance.initialize(self._values)

    def close(self) -> None:
        if self._instance is not None:
            self._instance.free()
            self._instance = None

    def __enter__(self) -> "ModelExchangeEvaluator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- evaluation
    def _set_point(self, x: Sequence[float], u: Sequence[float]) -> None:
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape != (self.nx,) or u.shape != (self.nu,):
            raise ValueError(f"x must have {self.nx} entries and u {self.nu}, got shapes {x.shape} and {u.shape}")
        for i in range(self.nx):
            self._xbuf[i] = x[i]
        self._model.fmi2SetContinuousStates(self._model.component, self._xbuf, self.nx)
        self._model.setReal(self._u_vr, list(u))

    def _call(self, fn):
        try:
            return fn()
        except FMICallException:
            message = self._instance.logger.last_error()
            self._recover()
            raise ModelEvaluationError(message) from None

    def derivatives(self, x: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """f(x, u): the time derivatives of the states."""
        def run():
            self._set_point(x, u)
            self._model.fmi2GetDerivatives(self._model.component, self._dxbuf, self.nx)
            return np.array(self._dxbuf[:])
        return self._call(run)

    def outputs(self, x: Sequence[float], u: Sequence[float], names: Sequence[str]) -> np.ndarray:
        """Values of the named variables (outputs, derivatives, states) at (x, u)."""
        self.fmu.require(names)
        vrs = [self.fmu.vr[n] for n in names]

        def run():
            self._set_point(x, u)
            return np.array(self._model.getReal(vrs))
        return self._call(run)

    def jacobian(self, x: Sequence[float], u: Sequence[float],
                 unknowns: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Exact (d unknowns / dx, d unknowns / du); unknowns default to the state derivatives."""
        vr_unknown = self._der_vr if unknowns is None else [self.fmu.vr[n] for n in unknowns]

        def run():
            self._set_point(x, u)
            cols = [self._model.getDirectionalDerivative(vr_unknown, [vr_known], [1.0])
                    for vr_known in self._x_vr + self._u_vr]
            J = np.array(cols).T
            return J[:, :self.nx], J[:, self.nx:]
        return self._call(run)

    def messages(self) -> list[tuple[int, str, str]]:
        return list(self._instance.logger.messages)
