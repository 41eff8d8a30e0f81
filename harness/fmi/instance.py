"""One FMI 2.0 instance of an FMU, Model Exchange or Co-Simulation, through fmpy.

`FmuInstance` instantiates (with an `FmuLogger`), sets parameters and start values, sets up the
experiment and initialises, resets and frees. Every failed FMI call becomes an `FmuError` whose message
carries what the FMU logged. The per-step calls of a master or a C kernel use `fmu_object` (the fmpy
FMU2Model / FMU2Slave), `component` and `function_address` directly: this class does the lifecycle.
"""
from __future__ import annotations

import ctypes
from typing import Mapping

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave

from harness.fmi.archive import FmuError, LoadedFmu
from harness.fmi.logger import FmuLogger
from harness.fmi.parameters import ParameterSet, Value

MODEL_EXCHANGE = "model_exchange"
CO_SIMULATION = "co_simulation"
KINDS = (MODEL_EXCHANGE, CO_SIMULATION)


class FmuInstance:
    """An instantiated FMI 2.0 FMU; `kind` is MODEL_EXCHANGE or CO_SIMULATION."""

    def __init__(self, fmu: LoadedFmu, kind: str, name: str = "harness", logging_on: bool = False) -> None:
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        md = fmu.model_description
        if not fmu.fmi_version.startswith("2."):
            raise FmuError(f"{fmu.path}: FMI {fmu.fmi_version} FMU; the harness drives FMI 2.0 FMUs "
                           f"(build/ltcar.fmu, not the FMI 3.0 build)")
        interface = md.modelExchange if kind == MODEL_EXCHANGE else md.coSimulation
        if interface is None:
            what = "Model Exchange" if kind == MODEL_EXCHANGE else "Co-Simulation"
            raise FmuError(f"{fmu.path}: the FMU has no {what} interface")
        self.fmu = fmu
        self.kind = kind
        self.interface = interface
        self.logger = FmuLogger()
        cls = FMU2Model if kind == MODEL_EXCHANGE else FMU2Slave
        try:
            self.fmu_object = cls(guid=md.guid, unzipDirectory=str(fmu.unzip_dir),
                                  modelIdentifier=interface.modelIdentifier, instanceName=name)
        except OSError as exc:
            raise FmuError(f"{fmu.path}: its binary cannot be loaded on this platform: {exc}") from None
        try:
            self.fmu_object.instantiate(callbacks=self.logger.callbacks, loggingOn=logging_on)
        except Exception as exc:   # fmpy raises a plain Exception when fmi2Instantiate returns NULL
            self.fmu_object.freeLibrary()
            raise FmuError(f"{fmu.path}: fmi2Instantiate failed: {self.logger.last_error()} ({exc})") from None
        self._free = False

    # -- access for the per-step callers
    @property
    def component(self):
        return self.fmu_object.component

    def function_address(self, name: str) -> int:
        """Address of one of the binary's exported functions (for C kernels calling the FMU)."""
        return ctypes.cast(getattr(self.fmu_object.dll, name), ctypes.c_void_p).value

    def error(self, what: str) -> FmuError:
        return FmuError(f"{self.fmu.path}: {what}: {self.logger.last_error()}")

    # -- lifecycle
    def set_values(self, values: ParameterSet) -> None:
        f = self.fmu_object
        if values.reals:
            f.setReal(list(values.reals), list(values.reals.values()))
        if values.integers:
            f.setInteger(list(values.integers), list(values.integers.values()))

    def initialize(self, parameters: ParameterSet | Mapping[str, Value] | None = None,
                   start_values: Mapping[str, float] | None = None, start_time: float = 0.0,
                   stop_time: float | None = None) -> None:
        """setupExperiment, parameters, start values, initialisation; Model Exchange then enters
        continuous-time mode. Raises FmuError with the FMU's message if a call fails."""
        if parameters is not None and not isinstance(parameters, ParameterSet):
            parameters = ParameterSet.from_mapping(self.fmu, parameters)
        starts = ParameterSet.from_mapping(self.fmu, dict(start_values or {}), what="start value")
        f = self.fmu_object
        try:
            f.setupExperiment(startTime=float(start_time), stopTime=None if stop_time is None else float(stop_time))
            if parameters is not None:
                self.set_values(parameters)
            self.set_values(starts)
            f.enterInitializationMode()
            f.exitInitializationMode()
            if self.kind == MODEL_EXCHANGE:
                f.enterContinuousTimeMode()
        except FMICallException:
            raise self.error("initializing the FMU") from None

    def reset(self) -> None:
        try:
            self.fmu_object.reset()
        except FMICallException:
            raise self.error("fmi2Reset") from None

    def free(self) -> None:
        if not self._free:
            self._free = True
            self.fmu_object.freeInstance()   # fmpy's freeInstance also unloads the library

    def __enter__(self) -> "FmuInstance":
        return self

    def __exit__(self, *exc) -> None:
        self.free()
