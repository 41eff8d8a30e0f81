"""`simulate`: co-simulate the FMU on given inputs, write the trajectory, print a short table."""
from __future__ import annotations

import argparse
import sys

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
                   help="LT-CAR parameters: preset name (saloon, sports, adams, bmw320i, ford_escort, vw_vanagon) "
                        "or car file (README, 'Your car') (default: the FMU's own start values, the sports car)")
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


def run(args: argparse.Namespace) -> int:
    out_path = output_file(args.out, "--out") if args.out else None   # checked before anything runs
    n_steps = args.stop / args.step
    if args.step > args.stop:
        raise ValueError(f"--step {args.step:g} s is longer than --stop {args.stop:g} s: give a step of at most the "
                         "simulated time")
    if n_steps > MAX_STEPS:
        raise ValueError(f"--stop {args.stop:g} s at --step {args.step:g} s is {n_steps:.3g} communication steps; "
                         f"at most {MAX_STEPS:,} are allowed (raise --step or lower --stop)")
    from harness.presets import resolve_car
    from harness.simulation import simulate, table_text, write_trajectory
    parameters = resolve_car(args.car).parameters if args.car else {}
    constants = {"delta": args.delta, "kappa_front": args.kappa_front, "kappa_rear": args.kappa_rear}
    sim = simulate(args.fmu, args.stop, args.step, args.speed, constants, args.inputs, args.outputs, parameters)
    print(table_text(sim, args.rows))
    reached = float(sim.trace.time[-1])
    print(f"{len(sim.trace.time) - 1} communication steps of {args.step:g} s to t = {reached:g} s in "
          f"{sim.wall_seconds:.2f} s ({reached / max(sim.wall_seconds, 1e-9):.0f}x real time)")
    if out_path is not None:
        rows, columns = write_trajectory(sim, out_path)
        print(f"wrote {out_path} ({rows} rows, {columns} columns)")
    if sim.trace.failure:
        print(f"error: {sim.fmu_path}: {sim.trace.failure}", file=sys.stderr)
        return 1
    return 0
