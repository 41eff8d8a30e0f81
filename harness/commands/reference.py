"""`reference`: generate reference traces (commonroad MB + the closed-loop driver) into reference_data/."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

# harness.crosscheck.REFERENCE_DIR and harness.manoeuvres.CASE_NAMES (tests/test_cli_help.py checks they agree)
REFERENCE_DIR = Path("reference_data")
CASE_NAMES = ("chicane_050", "chicane_060", "chicane_070", "chicane_080", "chicane_090", "chicane_100", "dlc_080",
              "circle_r60", "handling_track")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reference", help="generate reference traces with the commonroad MB model",
                       description="Simulates the commonroad MB multi-body model (--vehicle: commonroad vehicle 1, "
                                   "2 or 3, or a parameter file; default 2, BMW 320i) with the closed-loop driver "
                                   "through a documented manoeuvre and writes the case in the FMI cross-check layout "
                                   "(the BMW's as <manoeuvre>, other cars' as <manoeuvre>_<car>, e.g. "
                                   "dlc_080_ford_escort). Manoeuvres: " + ", ".join(CASE_NAMES))
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--case", action="append", metavar="NAME", help="case to generate (repeatable)")
    g.add_argument("--all", action="store_true", help="generate every case")
    g.add_argument("--list", action="store_true", help="list the cases and exit")
    g.add_argument("--quirks", nargs="*", metavar="NAME",
                   help="measure the MB model's quirks and limits (all, or the named ones) and print them as JSON")
    p.add_argument("--vehicle", default=None, metavar="1|2|3|FILE",
                   help="commonroad vehicle 1 (Ford Escort), 2 (BMW 320i), 3 (VW Vanagon), or a YAML/JSON "
                        "file with the fields of vehiclemodels.parameters_vehicle* (optional 'name' and 'title') "
                        "(default: the one a --case name's car suffix names, else 2)")
    p.add_argument("--out", default=None, help="root folder of the cases (default $LTCAR_REFERENCE_DIR, else "
                                               "reference_data/ here, where validate looks)")
    p.add_argument("--step", type=float, default=2e-3, help="RK4 step of the MB integration [s] (default 0.002)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--check-integrator", action="store_true",
                   help="instead of writing, compare RK4 at 0.5/1/2/5 ms with LSODA (rtol 1e-8) on the case(s)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.quirks is not None:
        import json

        from harness.reference import quirks
        unknown = [n for n in args.quirks if n not in quirks.ALL]
        if unknown:
            raise ValueError(f"unknown quirk measurement(s) {', '.join(unknown)}: choose from {', '.join(quirks.ALL)}")
        out = {n: quirks.ALL[n]() for n in (args.quirks or quirks.ALL)}
        print(json.dumps(out, indent=1))
        return 0
    from harness.manoeuvres import case_name, get_manoeuvre, split_case_name
    from harness.reference.vehicles import load_vehicle, vehicle_for_cases
    args.vehicle = vehicle_for_cases(args.case or [], args.vehicle)
    vehicle = load_vehicle(args.vehicle)
    if args.list:
        for name in CASE_NAMES:
            print(f"{case_name(name, vehicle.car):32s} {get_manoeuvre(case_name(name, vehicle.car), vehicle.car).title}")
        return 0
    names = list(CASE_NAMES) if args.all else [split_case_name(n)[0] for n in args.case]
    if not (0 < args.step <= 0.005):
        raise ValueError(f"--step must lie in (0, 0.005] s, got {args.step}")
    from harness.reference import generate_case
    from harness.reference.mb import ManoeuvreFailed
    if args.check_integrator:
        from harness.reference.mb import integrator_check
        for name in names:
            for row in integrator_check(get_manoeuvre(case_name(name, vehicle.car), vehicle.car), p=vehicle.p):
                print(name, ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()))
        return 0
    if args.out is None:
        from harness.crosscheck import default_reference_dir
        args.out = str(default_reference_dir())
    failed = []
    for name in names:
        t0 = time.time()
        try:
            run_, files = generate_case(name, Path(args.out), progress=not args.quiet, dt=args.step, vehicle=vehicle)
        except ManoeuvreFailed as exc:
            print(f"{name}: FAILED: {exc}")
            failed.append(name)
            continue
        print(f"{files[0].parent.name}: wrote {len(files)} files to {files[0].parent} ({time.time() - t0:.0f} s)")
    if failed:
        raise RuntimeError(f"could not drive {', '.join(failed)} (see above); nothing was written for them")
    return 0
