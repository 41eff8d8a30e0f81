"""One open-loop co-simulation of the FMU from straight driving, on constant or tabulated inputs (the
`simulate` command's library): the input table at the communication points, the run, the trajectory
table and CSV with the FMU's units."""
from __future__ import annotations

import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from harness.cosim import CoSimulator, Trace, communication_grid
from harness.crosscheck import atomic_write_text, format_csv, read_table
from harness.fmi import INPUT_NAMES, STATE_NAMES, LoadedFmu, default_fmu_path

DEFAULT_OUTPUTS = STATE_NAMES + ("load_front", "load_rear")
DEFAULT_DELTA = 0.02   # rad, the steering of a run without --delta and without an input table


@dataclass
class Simulation:
    trace: Trace
    outputs: list[str]
    units: dict[str, str | None]   # of the outputs and the inputs, from the model description
    wall_seconds: float
    fmu_path: Path

    def signals(self) -> dict[str, np.ndarray]:
        return {**self.trace.signals, **{n: self.trace.inputs[:, i] for i, n in enumerate(INPUT_NAMES)}}


def input_table(grid: np.ndarray, constants: Mapping[str, float | None], table_path: str | Path | None,
                units: Mapping[str, str | None]) -> np.ndarray:
    """(len(grid), 3) inputs at the communication points: constants (None: 0, delta DEFAULT_DELTA without
    a table), or the CSV's columns sampled there (a column the CSV lacks takes its constant)."""
    u = np.zeros((len(grid), len(INPUT_NAMES)))
    if table_path is None:
        for i, name in enumerate(INPUT_NAMES):
            value = constants.get(name)
            u[:, i] = (DEFAULT_DELTA if name == "delta" else 0.0) if value is None else value
        return u
    table = read_table(table_path, required=("time",), optional=INPUT_NAMES, units=dict(units))
    given = [n for n in INPUT_NAMES if n in table]
    if not given:
        raise ValueError(f"{table_path}: no input column: expected one or more of {', '.join(INPUT_NAMES)} after time")
    both = [n for n in given if constants.get(n) is not None]
    if both:
        raise ValueError(f"{table_path}: column {both[0]} is in the file and given as --{both[0].replace('_', '-')}; "
                         f"use one or the other")
    t = table.time
    if t[0] > grid[0] + 1e-9 or t[-1] < grid[-1] - 1e-9:
        raise ValueError(f"{table_path}: time covers [{t[0]:g}, {t[-1]:g}] s, the run needs [0, {grid[-1]:g}] s "
                         f"(lower --stop, or extend the table)")
    for i, name in enumerate(INPUT_NAMES):
        u[:, i] = np.interp(grid, t, table[name]) if name in given else (constants.get(name) or 0.0)
    return u


def simulate(fmu_path: str | Path | None, stop: float, step: float, speed: float,
             constants: Mapping[str, float | None], table_path: str | Path | None = None,
             outputs: Sequence[str] = DEFAULT_OUTPUTS,
             parameters: Mapping[str, float | int | str] | None = None) -> Simulation:
    """Co-simulates from straight driving at `speed` over [0, stop] in steps of `step`, inputs ramped
    linearly between the communication points."""
    with LoadedFmu.load(fmu_path if fmu_path is not None else default_fmu_path()) as fmu:
        fmu.require_ltcar()
        outputs = list(dict.fromkeys(outputs))
        unknown = [n for n in outputs if n not in fmu.vr or fmu.kinds.get(n) != "Real"]
        if unknown:
            real = [v.name for v in fmu.model_description.modelVariables
                    if v.type == "Real" and v.causality in ("output", "local", "input")]
            raise ValueError(f"--outputs: the FMU has no real variable {', '.join(map(repr, unknown))}; it has "
                             f"{', '.join(real)}")
        units = {n: fmu.unit(n) for n in outputs + list(INPUT_NAMES)}
        grid = communication_grid(0.0, stop, step)
        u = input_table(grid, constants, table_path, {n: fmu.unit(n) for n in INPUT_NAMES})
        recorded = list(dict.fromkeys(list(STATE_NAMES) + [n for n in outputs if n not in INPUT_NAMES]))
        started = _time.perf_counter()
        with CoSimulator(fmu, outputs=tuple(recorded), instance_name="simulate") as sim:
            trace = sim.open_loop(grid, u, [0.0, 0.0, 0.0, speed, 0.0, 0.0], parameters or {}, interpolate=True)
        return Simulation(trace, outputs, units, _time.perf_counter() - started, fmu.path)


def table_text(sim: Simulation, rows: int) -> str:
    """A few evenly spaced rows of the trajectory, with a units line under the names."""
    time, signals = sim.trace.time, sim.signals()
    picks = np.unique(np.linspace(0, len(time) - 1, min(rows, len(time))).round().astype(int))
    names = ["time"] + sim.outputs
    unit_row = ["[s]"] + [f"[{sim.units.get(n) or '-'}]" for n in sim.outputs]
    width = max(11, *(len(n) + 1 for n in names), *(len(u) + 1 for u in unit_row))
    lines = ["".join(f"{n:>{width}}" for n in names), "".join(f"{u:>{width}}" for u in unit_row)]
    for k in picks:
        lines.append(f"{time[k]:>{width}.4g}" + "".join(f"{signals[n][k]:>{width}.5g}" for n in sim.outputs))
    return "\n".join(lines)


def write_trajectory(sim: Simulation, path: str | Path) -> tuple[int, int]:
    """The trajectory as a cross-check style CSV ("time [s]", then each output and the inputs with the FMU's
    units), written atomically; returns (rows, columns)."""
    signals = sim.signals()
    names = sim.outputs + [n for n in INPUT_NAMES if n not in sim.outputs]
    header = ["time [s]"] + [f"{n} [{sim.units[n]}]" if sim.units[n] else n for n in names]
    atomic_write_text(path, format_csv(header, [sim.trace.time] + [signals[n] for n in names]))
    return len(sim.trace.time), len(header)
