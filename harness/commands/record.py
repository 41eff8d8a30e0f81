"""`record`: re-record the FMU's own output per case, the baseline of the CI regression test
(harness.regression).

    .venv/bin/python -m harness record [--fmu PATH] [--case NAME ...] [--mode ...]
"""
from __future__ import annotations

import argparse

from harness.commands.common import add_case_arguments


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="re-record the FMU's own output per case (reference_data/<case>/"
                                      "ltcar_expected.csv) for the CI regression test")
    add_case_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from harness.regression import record_cases
    record_cases(args.fmu, args.cases, args.modes, args.step, args.car, args.reference_dir,
                 on_recorded=lambda path: print(f"recorded {path}"))
    return 0
