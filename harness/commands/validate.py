"""`validate`: co-simulate the FMU against the reference cases and write metrics.csv and report.html
(harness.validation).

    .venv/bin/python -m harness validate [--fmu PATH] [--case NAME ...] --out DIR

Exit status 0 when every judged metric passed, 1 when one failed, 2 on bad input.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from harness.commands.common import add_case_arguments, modes_of


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="co-simulate the FMU against the reference cases; metrics.csv + report.html")
    add_case_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="output folder for metrics.csv and report.html")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes running cases side by side (default: one per core; 1: one after the other, "
                        "as fast when the cores are busy with other work)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the cases on this Dask scheduler instead (e.g. tcp://host:8786)")
    p.add_argument("--explore", nargs="+", default=None, metavar="DIR",
                   help="also report these `explore chicane|track --out DIR` results (optional section)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from harness.exploration_report import report_section
    from harness.validation import print_summary, run_validation, validation_report, write_outputs
    for d in args.explore or []:   # checked before the (long) validation run
        if not (Path(d) / "summary.json").is_file():
            raise FileNotFoundError(f"{d}: no summary.json (write it with `python -m harness explore ... --out {d}`)")
    result = run_validation(args.fmu, args.cases, modes_of(args), args.step, args.car, args.reference_dir,
                            progress=not args.no_progress, workers=args.workers, dask=args.dask, echo=print)
    report = validation_report(result)
    report.extend([report_section(d) for d in args.explore or []])
    csv_path, html_path = write_outputs(result, args.out, report)
    print_summary(result)
    print(f"wrote {csv_path} and {html_path} ({result.elapsed:.1f} s)")
    return 0 if result.all_passed else 1
