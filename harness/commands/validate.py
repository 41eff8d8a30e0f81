"""`validate`: co-simulate the FMU against the reference cases and write metrics.csv and report.html
(harness.validation), optionally a JUnit XML file for CI (harness.junit).

    .venv/bin/python -m harness validate [--fmu PATH] [--case NAME ...] --out DIR [--junit-xml FILE]

Exit status 0 when every judged metric passed, 1 when one failed (or a run stopped early), 2 on bad input.
"""
from __future__ import annotations

import argparse
import time

from harness.commands.common import EXIT_CODES, add_case_arguments, modes_of, output_dir, output_file

DESCRIPTION = """\
Co-simulates the FMU against every reference case (default: all under the reference folder) in open loop
(the reference's inputs replayed) and closed loop (the reference's driver drives the FMU), compares each
run with the reference trace and judges the errors by the case's thresholds.json. Writes DIR/metrics.csv
(one row per case x mode x signal; `passed` empty for informational metrics without a threshold) and
DIR/report.html; with --junit-xml also a JUnit XML file (one test case per case x mode x judged signal,
classname <case>.<mode>, name <signal>; a failure gives the measured value and the threshold; a run that
stopped early fails; informational metrics are not listed)."""


def add_junit_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--junit-xml", default=None, metavar="FILE",
                   help="also write the verdicts as JUnit XML for CI (default: not written)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="co-simulate the FMU against the reference cases; metrics.csv + report.html",
                       description=DESCRIPTION, epilog=EXIT_CODES)
    add_case_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder for metrics.csv and report.html")
    add_junit_argument(p)
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes running cases side by side (default: one per core; 1: one after the other, "
                        "as fast when the cores are busy with other work)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the cases on this Dask scheduler instead (e.g. tcp://host:8786)")
    p.add_argument("--explore", nargs="+", default=None, metavar="DIR",
                   help="also report these `explore chicane|track --out DIR` results (optional section)")
    p.set_defaults(func=run)


def announce_validation(args: argparse.Namespace) -> None:
    """Checks the validation's inputs before the long run and says what it will do (harness.validation.preflight)."""
    from harness.validation import preflight
    plan = preflight(args.fmu, args.cases, modes_of(args), args.step, args.car, args.reference_dir)
    if plan is not None:
        print(plan + "; then the comparison, the figures and the report", flush=True)


def run(args: argparse.Namespace) -> int:
    out = output_dir(args.out)                 # every output place checked before the long run
    junit = output_file(args.junit_xml, "--junit-xml") if args.junit_xml else None
    from harness.exploration_report import check_explore_folder, report_section
    for d in args.explore or []:
        check_explore_folder(d)
    from harness.validation import print_summary, run_validation, validation_report, write_outputs
    announce_validation(args)
    result = run_validation(args.fmu, args.cases, modes_of(args), args.step, args.car, args.reference_dir,
                            progress=not args.no_progress, workers=args.workers, dask=args.dask, echo=print)
    started = time.perf_counter()
    print(f"co-simulation done ({result.elapsed:.1f} s); making the figures and the report", flush=True)
    report = validation_report(result)
    report.extend([report_section(d) for d in args.explore or []])
    csv_path, html_path = write_outputs(result, out, report)
    print_summary(result)
    print(f"wrote {csv_path} and {html_path} (report {time.perf_counter() - started:.1f} s)")
    if junit is not None:
        from harness.junit import write_junit_xml
        print(f"wrote {write_junit_xml(result.comparisons, junit, result.elapsed)}")
    return 0 if result.all_passed else 1
