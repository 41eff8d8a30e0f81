"""`fit-tires`: fit the LT-CAR tire coefficients to the commonroad reference tire (writes a car preset)."""
from __future__ import annotations

import argparse
from pathlib import Path

from harness.commands.common import FMU_HELP

# harness.tire_fit.FITTED_DIR and PRESET_NAME (tests/test_cli_help.py checks they agree)
FITTED_DIR = Path(__file__).resolve().parent.parent / "data" / "fitted"
PRESET_NAME = "bmw320i"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit-tires", help="fit the LT-CAR car (preset bmw320i) to the commonroad MB reference")
    p.add_argument("--fmu", default=None, help="FMU used to evaluate the LT-CAR tire: " + FMU_HELP)
    p.add_argument("--out-dir", default=str(FITTED_DIR),
                   help="folder of the preset file and its plot (default harness/data/fitted)")
    p.add_argument("--name", default=PRESET_NAME, help="preset name (default bmw320i)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG of the curves")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from harness import tire_fit
    if not args.name or not args.name.replace("_", "").isalnum():
        raise ValueError(f"--name must be letters, digits and '_', got {args.name!r}")
    out = Path(args.out_dir)
    with tqdm(total=3, desc="fit-tires", unit="stage") as bar:
        preset = tire_fit.fit(args.fmu, progress=lambda stage: (bar.set_postfix_str(stage), bar.update(1)))
    path = tire_fit.write_preset(preset, out, args.name)
    print(f"wrote {path}")
    if not args.no_plot:
        png = tire_fit.plot(preset, out / f"{args.name}_tires.png", args.fmu)
        print(f"wrote {png}")
    for ax, res in preset["fit"]["residuals_mu"].items():
        parts = ", ".join(f"{g} rms {r['rms']:.4f} max {r['max']:.4f}" for g, r in res.items())
        print(f"{ax}: {parts}")
    return 0
