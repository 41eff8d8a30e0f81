"""`calibrate`: identify LT-CAR parameters from traces alone (harness.calibration), validate on held-out
cases, write car.json (usable as --car), parameters.csv, correlation.csv, residuals.csv, report.html.

    .venv/bin/python -m harness calibrate --cases A B --holdout C --parameters b_y_front I_zz --out DIR

Exit status 0 when the calibration ran, 2 on bad input.
"""
from __future__ import annotations

import argparse

# harness.calibration.problem.DEFAULT_SIGNALS, repeated so that parsing imports no numerical module
DEFAULT_SIGNALS = ("v_x", "v_y", "psi_dot", "load_front", "load_rear")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="identify LT-CAR parameters from traces (open- or closed-loop weighted least "
                                         "squares, Levenberg-Marquardt with FMU sensitivities); held-out validation")
    p.add_argument("--cases", nargs="+", required=True, metavar="CASE",
                   help="cases to fit (names under the reference folder, or case folders)")
    p.add_argument("--holdout", nargs="*", default=[], metavar="CASE", help="cases to validate the result on (default: none)")
    p.add_argument("--parameters", nargs="+", required=True, metavar="NAME", help="FMU parameters to calibrate")
    p.add_argument("--car", default=None, help="start parameters: preset name or car file (default: the car the "
                                               "fitted cases name in their thresholds.json; required if they name "
                                               "none or different ones)")
    p.add_argument("--bounds", nargs="*", default=[], metavar="NAME=LO:HI",
                   help="bounds of a parameter (default: 0.5 to 1.5 times its start value)")
    p.add_argument("--start", nargs="*", default=[], metavar="NAME=VALUE",
                   help="start values other than the car's (default: the car's)")
    p.add_argument("--loop", choices=("open", "closed"), default="open",
                   help="open (default): the measured inputs replayed; closed: the case's driver drives the FMU along "
                        "its path and speed profile (as `validate` runs closed loop), the path error fitted too")
    p.add_argument("--signals", nargs="+", default=None,
                   help="fitted signals (default: " + " ".join(DEFAULT_SIGNALS) + ", and path_error with --loop closed)")
    p.add_argument("--window", nargs=2, type=float, default=None, metavar=("START", "STOP"),
                   help="fit only this time window of each case [s] (clipped to the case's StartTime and StopTime)")
    p.add_argument("--simulation", choices=("cosimulation", "rk4"), default="cosimulation",
                   help="open loop: cosimulation (default), the residuals from the FMU's own Co-Simulation with "
                        "the inputs interpolated linearly between the samples, as `validate` replays them "
                        "(sensitivities from the RK4 map of --sensitivity-substeps steps restarted at each "
                        "sample), or rk4, from the RK4 map of --substeps steps per interval (its exact "
                        "derivatives); both fit each case on its own StepSize")
    p.add_argument("--substeps", type=int, default=8,
                   help="RK4 steps per communication interval (default 8): the simulation of --simulation rk4 and "
                        "of --loop closed")
    p.add_argument("--sensitivity-substeps", type=int, default=None,
                   help="RK4 steps per interval of the map the sensitivities go through (with rk4 or closed loop a "
                        "divisor of --substeps; default: with cosimulation as few as keep each step within 0.01 s, "
                        "else --substeps, with rk4 the exact derivatives of the simulated map)")
    p.add_argument("--parameter-differences", choices=("forward", "central"), default="forward",
                   help="F_p, the one-step map's derivative in the parameters (FMI 2.0 has no directional "
                        "derivatives in parameters): forward (default, ~1e-8 relative) or central differences "
                        "(~1e-10, one more instance per parameter)")
    p.add_argument("--intervals", choices=("hac", "independent"), default="hac",   # harness.calibration.problem.INTERVALS
                   help="95 %% intervals: hac (default: allow for residuals correlated in time and between the "
                        "signals of a case, Newey-West with Andrews' bandwidth) or independent (s^2 (J^T J)^-1)")
    p.add_argument("--max-iterations", type=int, default=50,
                   help="Levenberg-Marquardt iterations at most (default 50)")
    p.add_argument("--fmu", default=None, help="FMU (default build/ltcar.fmu, or $LTCAR_FMU)")
    p.add_argument("--reference-dir", default=None, help="folder of the cases (default reference_data/)")
    p.add_argument("--dask", default=None, metavar="local|tcp://HOST:PORT",
                   help="the Dask cluster for the per-case simulations: 'local' (a LocalCluster started here, the "
                        "default with several cases) or the address of a running scheduler")
    p.add_argument("--processes", action="store_true",
                   help="worker processes of this machine instead of Dask")
    p.add_argument("--workers", type=int, default=None,
                   help="workers of the LocalCluster or processes (default: one per case, at most the CPUs); "
                        "1 runs everything in this process")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)


def _pairs(items, what):
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"{what} {item!r}: expected NAME=VALUE") from None
    return out


def _executor_choice(args: argparse.Namespace, n_cases: int) -> tuple[str | None, int]:
    """(dask, workers) for harness.calibration.sweep.make_executor."""
    import os
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    workers = args.workers or max(1, min(n_cases, os.cpu_count() or 1))
    if args.dask:
        return args.dask, workers
    if workers == 1 or n_cases == 1:
        return None, 1
    if args.processes:
        return None, workers
    import importlib.util
    if importlib.util.find_spec("distributed") is None:   # the optional extra is missing: local processes
        return None, workers
    return "local", workers


def run(args: argparse.Namespace) -> int:
    from harness.calibration import build_problem, calibrate, case_data, parse_bounds, start_car_name
    from harness.calibration.outputs import print_table, write_outputs
    from harness.calibration.sweep import make_executor
    from harness.crosscheck import load_cases
    from harness.fmi import default_fmu_path
    from harness.presets import resolve_car
    overlap = set(args.cases) & set(args.holdout)
    if overlap:
        raise ValueError(f"case(s) {sorted(overlap)} both fitted and held out")
    from harness.commands.common import output_dir
    output_dir(args.out)   # before the fit: a folder that cannot be written ends here
    fmu = str(args.fmu or default_fmu_path())
    load_cases(args.holdout, args.reference_dir) if args.holdout else None   # bad names fail before the fit
    start, stop = args.window or (None, None)
    if args.window and not stop > start:
        raise ValueError(f"--window {start:g} {stop:g}: STOP must exceed START")
    fitted = load_cases(args.cases, args.reference_dir)
    args.car = start_car_name(fitted, args.car)   # --car, else the fitted cases' own car
    car = resolve_car(args.car)
    signals = args.signals or list(DEFAULT_SIGNALS) + (["path_error"] if args.loop == "closed" else [])
    closed = None
    if args.loop == "closed":
        from harness.calibration.closed_loop import ClosedLoopCase, closed_loop_data
        late = [f"{c.name} (starts at {c.start_time:g} s)" for c in fitted
                if start is not None and start > c.start_time + 1e-9]
        if late:
            raise ValueError(f"--loop closed --window {start:g} {stop:g}: the driver starts at the case's StartTime "
                             f"(its steering servo and path station are known there only), so the window must start "
                             f"there: {', '.join(late)}")
        cases = [closed_loop_data(c, stop=stop) for c in fitted]
        closed = {c.name: ClosedLoopCase.of(c, car.driven_axle) for c in fitted}
    else:
        cases = [case_data(c, start=start, stop=stop) for c in fitted]
    problem = build_problem(fmu, cases, car.parameters, args.parameters, parse_bounds(args.bounds),
                            signals=signals, start=_pairs(args.start, "--start"), substeps=args.substeps,
                            sensitivity_substeps=args.sensitivity_substeps, differences=args.parameter_differences,
                            loop=args.loop, closed=closed, simulation=args.simulation)
    warnings = _closed_loop_warnings(fmu, problem) if args.loop == "closed" else []
    for w in warnings:
        print(f"warning: {w}")
    executor = make_executor(*_executor_choice(args, len(cases)))
    try:
        result = calibrate(problem, executor, max_iterations=args.max_iterations, intervals=args.intervals)
    finally:
        executor.close()
    # the files first: a closed standard output (`| head`) must not cost the results
    files = write_outputs(result, car, args.out, args.holdout, args.reference_dir, car_source=args.car)
    print_table(result)
    if result.holdout:
        from harness.validation import print_summary
        print("held-out cases, calibrated car:")
        print_summary(result.holdout[1])
    for w in warnings:   # again after the table, which it qualifies
        print(f"warning: {w}")
    print("wrote " + ", ".join(str(p) for p in files.values()))
    return 0


def _closed_loop_warnings(fmu: str, problem) -> list[str]:
    """A line per fitted case whose driver is a reconstruction (not a documented manoeuvre: its driver follows
    the trace's smoothed trajectory, harness.cosim.controller_for_case), with how far it steers from the
    recorded steering driving the start car (harness.calibration.closed_loop.steering_mismatch)."""
    import math

    from harness.calibration.closed_loop import steering_mismatch
    from harness.case_manoeuvre import rebuild_manoeuvre
    out = []
    for c in problem.cases:
        spec = problem.closed[c.name]
        if rebuild_manoeuvre(spec.case) is not None:   # the reference's own driver
            continue
        m = steering_mismatch(fmu, problem.base, c, spec, problem.substeps)
        how = ("the FMU refused the closed-loop run with the start car" if math.isinf(m) else
               "the trace records no steering" if math.isnan(m) else
               f"driving the start car it steers {100 * m:.0f} % (rms) away from the recorded steering")
        out.append(f"case {c.name} is not a documented manoeuvre: its driver is a reconstruction along the trace's "
                   f"smoothed trajectory, and {how}. A closed-loop fit holds only for a trace that such a driver "
                   f"drove; otherwise it fits the driver's tracking, not the car, and its parameters are not the "
                   f"trace's. For a trace of recorded inputs use --loop open.")
    return out
