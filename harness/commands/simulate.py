"""`simulate`: co-simulate the FMU on given inputs, write the trajectory, print a short table."""
from __future__ import annotations

import argparse
import sys
import time as _time

from harness.commands.common import FMU_HELP, finite_float, output_file, positive_float, positive_int

INPUTS = ("delta", "kappa_front", "kappa_rear")             # harness.fmi.INPUT_NAMES
STATES = ("x", "y", "psi", "v_x", "v_y", "psi_dot")         # harness.fmi.STATE_NAMES
DEFAULT_OUTPUTS = STATES + ("load_front", "load_rear")
MAX_STEPS = 2_000_000   # about 0.25 GB of samples at the default outputs; beyond that refuse rather than swap

DESCRIPTION = """\
Co-simulates the FMU (FMI 2.0 Co-Simulation, the harness as master) from straight driving at --speed
(x = y = psi = v_y = psi_dot = 0) over [0, --stop] s in communication steps of --step s, and prints the
chosen outputs at a few times with their units.

Inputs: constants (--delta, default 0.02 rad; --kappa-front, --kappa-rear, default 0) or a CSV (--inputs FILE) with
a `time` column and one or more of the columns delta, kappa_front, kappa_rear (units in brackets allowed,
"delta [rad]", but they must be the FMU's); the CSV is sampled at the communication points and the FMU
ramps linearly between them (fmi2SetRealInputDerivatives). Its time must cover [0, --stop]. A column
missing from the CSV takes its constant option.

--out FILE writes the whole trajectory as a CSV in the cross-check layout: "time [s]", then each output
and the three inputs as "<FMU variable name> [<its unit>]", one row per communication point."""

EXAMPLES = """\
examples:
  python -m harness simulate --delta 0.03 --stop 10
  python -m harness simulate --speed 25 --delta 0.02 --kappa-rear 0.02 --out out/run.csv
  python -m harness simulate --inputs reference_data/dlc_080/dlc_080_in.csv --speed 22.2 --stop 8 \\
      --outputs v_x v_y a_y load_front load_rear"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="co-simulate the FMU on constant or tabulated inputs; trajectory CSV "
                                        "and a short table with units",
                       description=DESCRIPTION, epilog=EXAMPLES)
    p.add_argument("--fmu", default=None, help=FMU_HELP)
    p.add_argument("--car", default=None,
                   help="LT-CAR parameters: preset name (saloon, sports, adams, bmw320i) or JSON parameter file "
                        "(default: the FMU's own start values, the sports car)")
    p.add_argument("--speed", type=positive_float, default=20.0, metavar="M_S",
                   help="initial forward speed v_x [m/s]")
    p.add_argument("--delta", type=finite_float, default=None, metavar="RAD",
                   help="constant steering angle [rad] (default 0.02 without --inputs, else the CSV's or 0)")
    p.add_argument("--kappa-front", type=finite_float, default=None, metavar="SLIP",
                   help="constant longitudinal slip of the front tire [1] (default 0)")
    p.add_argument("--kappa-rear", type=finite_float, default=None, metavar="SLIP",
                   help="constant longitudinal slip of the rear tire [1] (default 0)")
    p.add_argument("--inputs", default=None, metavar="CSV",
                   help="input table: time plus delta, kappa_front and/or kappa_rear (see above)")
    p.add_argument("--stop", type=positive_float, default=5.0, metavar="SECONDS", help="stop time [s]")
    p.add_argument("--step", type=positive_float, default=0.01, metavar="SECONDS", help="communication step [s]")
    p.add_argument("--outputs", nargs="+", default=list(DEFAULT_OUTPUTS), metavar="NAME",
                   help="FMU variables to record and print (outputs, locals such as der(v_x), or inputs) "
                        "(default: the states and the axle loads)")
    p.add_argument("--out", default=None, metavar="CSV", help="write the trajectory to this CSV file (default: "
                                                              "not written)")
    p.add_argument("--rows", type=positive_int, default=6, help="rows of the printed table (evenly spaced times)")
    p.set_defaults(func=run)


def _input_table(args: argparse.Namespace, fmu, grid):
    """(len(grid), 3) inputs at the communication points: constants, or the CSV sampled there."""
    import numpy as np

    from harness.crosscheck import read_table
    constants = {"delta": args.delta, "kappa_front": args.kappa_front, "kappa_rear": args.kappa_rear}
    u = np.zeros((len(grid), len(INPUTS)))
    if args.inputs is None:
        constants["delta"] = 0.02 if args.delta is None else args.delta
        for i, name in enumerate(INPUTS):
            u[:, i] = constants[name] or 0.0
        return u
    table = read_table(args.inputs, required=("time",), optional=INPUTS, units={n: fmu.unit(n) for n in INPUTS})
    given = [n for n in INPUTS if n in table]
    if not given:
        raise ValueError(f"{args.inputs}: no input column: expected one or more of {', '.join(INPUTS)} after time")
    both = [n for n in given if constants[n] is not None]
    if both:
        raise ValueError(f"{args.inputs}: column {both[0]} is in the file and given as --{both[0].replace('_', '-')}; "
                         f"use one or the other")
    t = table.time
    if t[0] > grid[0] + 1e-9 or t[-1] < grid[-1] - 1e-9:
        raise ValueError(f"{args.inputs}: time covers [{t[0]:g}, {t[-1]:g}] s, the run needs [0, {grid[-1]:g}] s "
                         f"(lower --stop, or extend the table)")
    for i, name in enumerate(INPUTS):
        u[:, i] = np.interp(grid, t, table[name]) if name in given else (constants[name] or 0.0)
    return u


def _table(time, columns: dict, units: dict, rows: int) -> str:
    """A few evenly spaced rows of the trajectory, with a units line under the names."""
    import numpy as np
    picks = np.unique(np.linspace(0, len(time) - 1, min(rows, len(time))).round().astype(int))
    names = ["time"] + list(columns)
    unit_row = ["[s]"] + [f"[{units.get(n) or '-'}]" for n in columns]
    width = max(11, *(len(n) + 1 for n in names), *(len(u) + 1 for u in unit_row))
    lines = ["".join(f"{n:>{width}}" for n in names), "".join(f"{u:>{width}}" for u in unit_row)]
    for k in picks:
        lines.append(f"{time[k]:>{width}.4g}" + "".join(f"{columns[n][k]:>{width}.5g}" for n in columns))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    out_path = output_file(args.out, "--out") if args.out else None   # checked before anything runs
    n_steps = args.stop / args.step
    if n_steps > MAX_STEPS:
        raise ValueError(f"--stop {args.stop:g} s at --step {args.step:g} s is {n_steps:.3g} communication steps; "
                         f"at most {MAX_STEPS:,} are allowed (raise --step or lower --stop)")
    from harness.cosim import CoSimulator, communication_grid
    from harness.crosscheck import atomic_write_text, format_csv
    from harness.fmi import LoadedFmu
    from harness.presets import resolve_car
    parameters = resolve_car(args.car).parameters if args.car else {}
    fmu = LoadedFmu.load(args.fmu)
    try:
        fmu.require_ltcar()
        outputs = list(dict.fromkeys(args.outputs))
        unknown = [n for n in outputs if n not in fmu.vr or fmu.kinds.get(n) != "Real"]
        if unknown:
            real = [v.name for v in fmu.model_description.modelVariables
                    if v.type == "Real" and v.causality in ("output", "local", "input")]
            raise ValueError(f"--outputs: the FMU has no real variable {', '.join(map(repr, unknown))}; it has "
                             f"{', '.join(real)}")
        units = {n: fmu.unit(n) for n in outputs + list(INPUTS)}
        grid = communication_grid(0.0, args.stop, args.step)
        u = _input_table(args, fmu, grid)
        recorded = list(dict.fromkeys(list(STATES) + [n for n in outputs if n not in INPUTS]))  # the master needs the states
        started = _time.perf_counter()
        with CoSimulator(fmu, outputs=tuple(recorded), instance_name="simulate") as sim:
            trace = sim.open_loop(grid, u, [0.0, 0.0, 0.0, args.speed, 0.0, 0.0], parameters, interpolate=True)
        wall = _time.perf_counter() - started
        path = fmu.path
    finally:
        fmu.cleanup()
    signals = {**trace.signals, **{n: trace.inputs[:, i] for i, n in enumerate(INPUTS)}}
    print(_table(trace.time, {n: signals[n] for n in outputs}, units, args.rows))
    reached = float(trace.time[-1])
    print(f"{len(trace.time) - 1} communication steps of {args.step:g} s to t = {reached:g} s in {wall:.2f} s "
          f"({reached / max(wall, 1e-9):.0f}x real time)")
    if out_path is not None:
        columns = [trace.time] + [signals[n] for n in outputs] + [signals[n] for n in INPUTS if n not in outputs]
        header = ["time [s]"] + [f"{n} [{units[n]}]" if units[n] else n
                                 for n in outputs + [n for n in INPUTS if n not in outputs]]
        atomic_write_text(out_path, format_csv(header, columns))
        print(f"wrote {out_path} ({len(trace.time)} rows, {len(header)} columns)")
    if trace.failure:
        print(f"error: {path}: {trace.failure}", file=sys.stderr)
        return 1
    return 0
