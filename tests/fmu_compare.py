"""Helpers shared by the FMI 3.0 and source-FMU tests: run an FMU through fmpy and compare two runs.

Differences are measured per signal as max_k |a_k - b_k| / max_k |a_k| (the signal's own magnitude, so a
signal through zero is not judged by its small values); `bitwise` says whether the two arrays are
identical.
"""
from __future__ import annotations

import os
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Model

REPO = Path(__file__).resolve().parent.parent
FMU2_DEFAULT = REPO / "build" / "ltcar.fmu"
FMU3_DEFAULT = REPO / "build" / "ltcar-fmi3.fmu"
STATES = ("x", "y", "psi", "v_x", "v_y", "psi_dot")
INPUTS = ("delta", "kappa_front", "kappa_rear")
# every output of the FMU (states included)
OUTPUTS = STATES + ("v", "beta", "a_x", "a_y", "load_front", "load_rear", "tire_force_front_x",
                    "tire_force_front_y", "tire_force_rear_x", "tire_force_rear_y", "beta_front", "beta_rear",
                    "mu_front_x", "mu_front_y", "mu_rear_x", "mu_rear_y", "mu_front_x_body", "mu_front_y_body",
                    "det_extended_mass_matrix")
ROUND_OFF = 1e-12  # the acceptance bound for "equal to round-off" (relative, per signal)


def fmu3_path() -> Path:
    return Path(os.environ.get("LTCAR_FMU3", FMU3_DEFAULT))


def braking_in_a_turn(stop: float = 4.0, dt: float = 0.01) -> np.ndarray:
    """25 m/s, steering ramp to 0.04 rad over 0.8 s (held), then both axles braking: slip ramp to -0.06 from
    t = 1.5 s to 2.5 s (held). fmpy input table: time, delta, kappa_front, kappa_rear."""
    t = np.round(np.arange(0.0, stop + dt / 2, dt), 12)
    delta = 0.04 * np.clip(t / 0.8, 0.0, 1.0)
    kappa = -0.06 * np.clip((t - 1.5) / 1.0, 0.0, 1.0)
    table = np.zeros(len(t), dtype=[("time", float), ("delta", float), ("kappa_front", float), ("kappa_rear", float)])
    table["time"], table["delta"], table["kappa_front"], table["kappa_rear"] = t, delta, kappa, kappa
    return table


BRAKING_TURN_START = {"v_x": 25.0}


def _unit_nominals(x_nominal, nx) -> None:
    for i in range(nx):
        x_nominal[i] = 1.0


def simulate(path: str | os.PathLike, fmi_type: str, *, input: np.ndarray, stop_time: float, start_time: float = 0.0,
             start_values: dict | None = None, output_interval: float = 0.01, solver: str = "CVode",
             step_size: float | None = None, unit_nominals: bool = False, outputs=OUTPUTS) -> np.ndarray:
    """fmpy.simulate_fmu of the FMU at path. unit_nominals (FMI 3.0 Model Exchange only): the importer's CVode
    is given nominals 1 for every state (what the FMI 2.0 FMU reports) instead of the FMU's declared nominals,
    so both FMUs see identical solver settings."""
    kw = dict(fmi_type=fmi_type, start_time=start_time, stop_time=stop_time, output_interval=output_interval,
              input=input, start_values=dict(start_values or {}), output=list(outputs))
    if fmi_type == "ModelExchange":
        kw["solver"] = solver
        if step_size is not None:
            kw["step_size"] = step_size
    if not unit_nominals:
        return simulate_fmu(str(path), **kw)
    md = read_model_description(str(path))
    assert md.fmiVersion.startswith("3.") and fmi_type == "ModelExchange"
    unzip = extract(str(path))
    fmu = FMU3Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="unit_nominals")
    try:
        fmu.instantiate()
        fmu.getNominalsOfContinuousStates = _unit_nominals  # what fmpy's CVode asks for its absolute tolerances
        return simulate_fmu(unzip, model_description=md, fmu_instance=fmu, **kw)
    finally:
        if fmu.component:
            fmu.freeInstance()  # fmpy's freeInstance also unloads the library
        else:
            fmu.freeLibrary()
        shutil.rmtree(unzip, ignore_errors=True)


@dataclass
class Difference:
    per_signal: dict[str, float]
    bitwise: bool

    @property
    def worst(self) -> tuple[str, float]:
        name = max(self.per_signal, key=self.per_signal.get)
        return name, self.per_signal[name]

    def __str__(self) -> str:
        name, value = self.worst
        return "bitwise identical" if self.bitwise else f"max relative difference {value:.3g} ({name})"


def compare(a: np.ndarray, b: np.ndarray, names=("time",) + OUTPUTS) -> Difference:
    assert len(a) == len(b), f"{len(a)} vs {len(b)} samples"
    per, bitwise = {}, True
    for n in names:
        x, y = np.asarray(a[n], float), np.asarray(b[n], float)
        bitwise &= bool(np.array_equal(x, y))
        scale = float(np.max(np.abs(x))) if len(x) else 0.0
        diff = float(np.max(np.abs(x - y))) if len(x) else 0.0
        per[n] = diff / scale if scale > 0 else diff
    return Difference(per, bitwise)


def strip_binaries(src: str | os.PathLike, dst: str | os.PathLike) -> list[str]:
    """Copies the FMU at src to dst without its binaries/ folder; returns the names left."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for item in zi.infolist():
            if not item.filename.startswith("binaries/"):
                zo.writestr(item, zi.read(item))
        return [i.filename for i in zo.infolist()]


# Reference replays the FMU refuses part-way: the car spins beyond the tire limit and a contact-point speed
# falls below v_min (reference_data/README.md, "The three cars"); case -> time of the refusal [s]
REFUSED_REPLAYS = {"chicane_080_ford_escort": 10.71, "chicane_090_ford_escort": 13.22,
                   "chicane_100_ford_escort": 11.32, "chicane_100_vw_vanagon": 11.63}


def reference_cases() -> list:
    """The cross-check cases that exist: reference_data/<case>/ and the synthetic test fixture."""
    from harness.crosscheck import REFERENCE_DIR, list_cases, read_case
    cases = [read_case(REFERENCE_DIR / name) for name in list_cases()]
    fixture = REPO / "tests" / "fixtures" / "synthetic_sine"
    if (fixture / "synthetic_sine_ref.csv").is_file():
        cases.append(read_case(fixture))
    return cases


def case_run_arguments(case) -> dict:
    """simulate() arguments that replay a case's inputs from its initial state with its car's parameters."""
    from harness.validation import car_for
    car = car_for(case)
    table = np.zeros(len(case.inputs.time), dtype=[("time", float)] + [(n, float) for n in INPUTS])
    table["time"] = case.inputs.time
    for n in INPUTS:
        table[n] = case.inputs[n]
    start = {k: v for k, v in car.parameters.items()}
    start.update(dict(zip(STATES, (float(v) for v in case.initial_state()))))
    step = float(case.options.get("StepSize", 0.01))
    return dict(input=table, start_time=case.start_time, stop_time=case.stop_time, start_values=start,
                output_interval=step)
