"""Arguments shared by the commands, and the checks of their values that run before any long work.

Only the standard library is imported here (parsing must stay fast): the few library constants the help
texts show are repeated below, and tests/test_cli_help.py checks that they equal the library's.
"""
from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

DEFAULT_STEP = 0.01                        # harness.cosim.DEFAULT_STEP
MODES = ("open_loop", "closed_loop")       # harness.crosscheck.MODES

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EXIT_CODES = """exit codes:
  0    success (validate: every judged metric passed and every run went through)
  1    a result failed: a threshold failed or a run stopped early (validate), a part of the demo failed
       (demo), a study did not converge (explore), the FMU stopped before --stop (simulate)
  2    bad input: a file, option or value the harness refuses (the one-line message names it)
  3    internal error: a bug in the harness (rerun with --debug for the traceback)
  130  interrupted (Ctrl-C)"""

FMU_HELP = ("FMU file (default $LTCAR_FMU, else build/ltcar.fmu); any FMI 2.0 Co-Simulation FMU with the "
            "LT-CAR variable names")


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (a step, a stop time, a speed)."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be positive")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be at least 1")
    return value


def add_case_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fmu", default=None, help=FMU_HELP)
    p.add_argument("--case", dest="cases", action="extend", nargs="+", default=None, metavar="NAME",
                   help="case name(s) under the reference folder, or case folder paths (default: all cases)")
    p.add_argument("--mode", dest="modes", action="extend", nargs="+", choices=MODES, default=None,
                   help="open_loop (the reference's inputs replayed) and/or closed_loop (the reference's driver "
                        "drives the FMU) (default: both)")
    p.add_argument("--step", type=positive_float, default=DEFAULT_STEP, metavar="SECONDS",
                   help="communication step of the co-simulation [s]")
    p.add_argument("--car", default=None, help="LT-CAR parameters: preset name or car file (README, 'Your car'; "
                                               "default: the case's thresholds.json 'car'; required for a case "
                                               "that names none)")
    p.add_argument("--reference-dir", default=None, metavar="DIR",
                   help="folder of the cases (default $LTCAR_REFERENCE_DIR, else reference_data/ here)")


def modes_of(args: argparse.Namespace) -> tuple[str, ...]:
    return tuple(dict.fromkeys(args.modes or MODES))


def _folder_problem(out: Path) -> str | None:
    """Why files cannot be written into the folder `out` (created if missing), or None."""
    for place in (out, *out.parents):   # the nearest existing folder on the way must be a folder
        if place.exists():
            if not place.is_dir():
                return f"{place} is a file, not a folder"
            break
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        return f"cannot write into {out} ({exc.strerror or exc})"
    return None


def output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """The output folder, created if needed and checked writable before any long work starts."""
    out = Path(path)
    problem = _folder_problem(out)
    if problem:
        raise ValueError(f"{option} {path}: {problem}")
    return out


def output_file(path: str | os.PathLike, option: str) -> Path:
    """An output file's path, its folder created if needed and checked writable before any long work."""
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"{option} {path}: is a folder, not a file")
    problem = _folder_problem(target.parent)
    if problem:
        raise ValueError(f"{option} {path}: {problem}")
    return target
