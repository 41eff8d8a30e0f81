"""Shared fixtures of the FMU test suite.

The tests load the FMU that `make test` (or `make fmu`) built at build/ltcar.fmu
(or the file named by $LTCAR_FMU). They never build it themselves.

`raw_instance` gives low-level instances (harness.fmi.FmuInstance: the fmpy FMU2Slave /
FMU2Model as `.f`) with a logger that keeps every message, so that tests can assert what the FMU said.
"""
from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Iterable

import pytest
from fmpy.fmi1 import FMICallException

from harness.fmi import FmuInstance, LoadedFmu, default_fmu_path
from harness.fmi.instance import CO_SIMULATION, MODEL_EXCHANGE
from harness.presets import load_preset

REPO_ROOT = Path(__file__).resolve().parent.parent
STATES = ("x", "y", "psi", "v_x", "v_y", "psi_dot")
DERIVATIVES = tuple(f"der({s})" for s in STATES)
INPUTS = ("delta", "kappa_front", "kappa_rear")
PRESETS = ("saloon", "sports", "adams")


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    path = default_fmu_path()
    if not path.is_file():
        pytest.fail(f"{path} does not exist: build the FMU first with `make fmu` (or run the suite with `make test`)",
                    pytrace=False)
    return path


@pytest.fixture(scope="session")
def fmu(fmu_path) -> LoadedFmu:
    loaded = LoadedFmu.load(fmu_path)
    yield loaded
    loaded.cleanup()


class RawInstance:
    """One FMU instance driven through fmpy's low-level classes, with its log."""

    def __init__(self, fmu: LoadedFmu, kind: str = "cs", name: str = "test", logging_on: bool = False):
        self.fmu = fmu
        self.kind = kind
        self.vr = fmu.vr
        self.instance = FmuInstance(fmu, CO_SIMULATION if kind == "cs" else MODEL_EXCHANGE, name=name,
                                    logging_on=logging_on)
        self.logger = self.instance.logger
        self.f = self.instance.fmu_object

    # -- values by name
    def set(self, **values: float) -> None:
        reals = {k: v for k, v in values.items() if self.fmu.kinds[k] == "Real"}
        ints = {k: v for k, v in values.items() if self.fmu.kinds[k] != "Real"}
        if reals:
            self.f.setReal([self.vr[k] for k in reals], [float(v) for v in reals.values()])
        if ints:
            self.f.setInteger([self.vr[k] for k in ints], [int(v) for v in ints.values()])

    def get(self, *names: str) -> list[float]:
        return self.f.getReal([self.vr[n] for n in names])

    def initialize(self, start_time: float = 0.0, **values: float) -> None:
        self.f.setupExperiment(startTime=start_time)
        self.set(**values)
        self.f.enterInitializationMode()
        self.f.exitInitializationMode()
        if self.kind == "me":
            self.f.enterContinuousTimeMode()

    # -- log
    def messages(self) -> list[tuple[int, str, str]]:
        return list(self.logger.messages)

    def clear_log(self) -> None:
        self.logger.messages.clear()

    def errors(self) -> list[str]:
        return [msg for status, _, msg in self.logger.messages if status >= 3]

    def expect_error(self, call, *args, fragments: Iterable[str] = (), **kwargs) -> str:
        """Calls call(*args); asserts it returned fmi2Error and that one logged error contains every fragment."""
        self.clear_log()
        with pytest.raises(FMICallException) as info:
            call(*args, **kwargs)
        assert info.value.status == 3, f"expected fmi2Error (3), got status {info.value.status}"
        errors = self.errors()
        assert errors, "fmi2Error returned without a logged message"
        joined = "\n".join(errors)
        for fragment in fragments:
            assert fragment in joined, f"the error message does not mention {fragment!r}: {joined!r}"
        return joined

    def free(self) -> None:
        if self.f is not None:
            self.instance.free()
            self.f = None


@pytest.fixture
def raw_instance(fmu):
    """Factory: raw_instance(kind='cs'|'me', name=..., logging_on=...) -> RawInstance; freed after the test."""
    made: list[RawInstance] = []

    def make(kind: str = "cs", name: str = "test", logging_on: bool = False) -> RawInstance:
        inst = RawInstance(fmu, kind=kind, name=name, logging_on=logging_on)
        made.append(inst)
        return inst

    yield make
    for inst in made:
        inst.free()


@pytest.fixture(scope="module")
def sim():
    """One Co-Simulation master for a test module (harness.cosim.CoSimulator, reset between runs)."""
    from harness.cosim import CoSimulator
    s = CoSimulator(LoadedFmu.load(default_fmu_path()))
    yield s
    s.close()
    s.fmu.cleanup()


@pytest.fixture(scope="session")
def presets():
    return {name: load_preset(name) for name in PRESETS}


def as_ctypes(values) -> ctypes.Array:
    arr = (ctypes.c_double * len(values))()
    for i, v in enumerate(values):
        arr[i] = float(v)
    return arr
