"""Arguments shared by the commands that run the reference cases (validate, record, demo)."""
from __future__ import annotations

import argparse

from harness.cosim import DEFAULT_STEP
from harness.crosscheck import MODES

DEFAULT_CAR = "bmw320i"


def add_case_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fmu", default=None, help="FMU to run (default build/ltcar.fmu, or $LTCAR_FMU); any FMI 2.0 "
                                               "Co-Simulation FMU with the LT-CAR variable names")
    p.add_argument("--case", dest="cases", action="extend", nargs="+", default=None, metavar="NAME",
                   help="case name(s) under the reference folder, or case folder paths (default: all)")
    p.add_argument("--mode", dest="modes", action="extend", nargs="+", choices=MODES, default=None,
                   help="open_loop and/or closed_loop (default: both)")
    p.add_argument("--step", type=float, default=DEFAULT_STEP,
                   help=f"communication step [s] (default {DEFAULT_STEP:g})")
    p.add_argument("--car", default=None, help="LT-CAR parameters: preset name or JSON file (default: the case's "
                                               f"thresholds.json 'car', else {DEFAULT_CAR})")
    p.add_argument("--reference-dir", default=None,
                   help="folder of the cases (default $LTCAR_REFERENCE_DIR, else reference_data/ here)")


def modes_of(args: argparse.Namespace) -> tuple[str, ...]:
    return tuple(dict.fromkeys(args.modes or MODES))
