"""`import`: convert a trace from any tool into the cross-check layout of a reference case
(harness/trace_import.py; the mapping file's schema is in its docstring and docs/trace-import.md)."""
from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import a trace (CSV) through a mapping file into a reference case folder",
                       description="Reads TRACE.csv through the mapping MAP.json (columns, units, frame, reference "
                                   "point, resampling, path) and writes the cross-check layout into CASE_DIR.")
    p.add_argument("trace", metavar="TRACE.csv", help="the trace (CSV with a header row)")
    p.add_argument("--mapping", required=True, metavar="MAP.json", help="mapping file (docs/trace-import.md)")
    p.add_argument("--out", required=True, metavar="CASE_DIR", help="case folder to write; its name is the case name")
    p.add_argument("--force", action="store_true", help="replace CASE_DIR if it is an existing case folder (an "
                   "earlier import; a folder of anything else is never deleted)")
    p.add_argument("--thresholds", default=None, metavar="FILE",
                   help="thresholds.json to copy into the case (checked first)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from harness import trace_import
    result = trace_import.import_trace(args.trace, args.mapping, args.out, force=args.force,
                                       thresholds=args.thresholds)
    print(f"wrote {result.directory} ({result.samples} samples, {result.start_time:g} .. {result.stop_time:g} s)")
    return 0
