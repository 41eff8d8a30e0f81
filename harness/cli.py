"""Command line: python -m harness <command> ...

Each command lives in its own module, which exposes `register(subparsers)`;
the list below is the only place that names them.
"""
from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES: list[str] = [
    "harness.commands.simulate",
    "harness.commands.manifold",
    "harness.commands.validate",
    "harness.commands.record",
    "harness.commands.demo",
    "harness.commands.explore",
    "harness.commands.reference",
    "harness.commands.fit_tires",
    "harness.commands.import_trace",
    "harness.commands.calibrate",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m harness",
                                     description="LT-CAR FMU validation harness")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
