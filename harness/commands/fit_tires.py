"""`fit-tires`: fit the LT-CAR tire coefficients to a commonroad reference car's tire (writes a car preset)."""
from __future__ import annotations

import argparse
from pathlib import Path

from harness.commands.common import FMU_HELP

# harness.tire_fit.FITTED_DIR and PRESET_NAME (tests/test_cli_help.py checks they agree)
FITTED_DIR = Path(__file__).resolve().parent.parent / "data" / "fitted"
PRESET_NAME = "bmw320i"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit-tires", help="fit the LT-CAR car (preset named after the car) to a commonroad MB reference",
                       description="Fits the LT-CAR tire coefficients to the commonroad tire of the reference car and "
                                   "writes the preset (the car's mass data, its driven axle, its name: ford_escort, "
                                   f"{PRESET_NAME}, vw_vanagon, or a parameter file's name).")
    p.add_argument("--vehicle", default="2", metavar="1|2|3|FILE",
                   help="commonroad vehicle 1 (Ford Escort), 2 (BMW 320i, default), 3 (VW Vanagon), or a YAML/JSON "
                        "file with the fields of vehiclemodels.parameters_vehicle*")
    p.add_argument("--fmu", default=None, help="FMU used to evaluate the LT-CAR tire: " + FMU_HELP)
    p.add_argument("--out-dir", default=str(FITTED_DIR),
                   help="folder of the preset file and its plot (default harness/data/fitted)")
    p.add_argument("--name", default=None, help=f"preset name (default: the car's, e.g. {PRESET_NAME})")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG of the curves")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from harness import tire_fit
    from harness.reference.vehicles import load_vehicle
    vehicle = load_vehicle(args.vehicle)
    name = vehicle.name if args.name is None else args.name
    if not name or not name.replace("_", "").isalnum():
        raise ValueError(f"--name must be letters, digits and '_', got {name!r}")
    from harness.commands.common import output_dir
    out = output_dir(args.out_dir, "--out-dir")   # before the fit: a folder that cannot be written ends here
    with tqdm(total=3, desc="fit-tires", unit="stage") as bar:
        preset = tire_fit.fit(args.fmu, progress=lambda stage: (bar.set_postfix_str(stage), bar.update(1)),
                              vehicle=vehicle)
    preset["name"] = name
    path = tire_fit.write_preset(preset, out, name)
    print(f"wrote {path} ({vehicle.title}, {preset['driven_axle']}-wheel drive)")
    if not args.no_plot:
        png = tire_fit.plot(preset, out / f"{name}_tires.png", args.fmu, vehicle)
        print(f"wrote {png}")
    for ax, res in preset["fit"]["residuals_mu"].items():
        parts = ", ".join(f"{g} rms {r['rms']:.4f} max {r['max']:.4f}" for g, r in res.items())
        print(f"{ax}: {parts}")
    return 0
