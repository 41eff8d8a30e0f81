"""`manifold`: slices of the equilibrium manifold (Section III, Fig. 3 and Fig. 4), sweeps, summary
(harness.manifold_study)."""
from __future__ import annotations

import argparse
import sys

from harness.commands.common import FMU_HELP, output_dir

# harness.manifold.SPECIAL_SWEEP_KEYS (tests/test_cli_help.py checks they agree)
SPECIAL_SWEEP_KEYS = {"cg_b": "rear contact to centre of mass distance b at a fixed wheelbase a + b",
                      "tire_scale": "factor on the tire peak coefficients d_x, d_y of both axles"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("manifold", help="equilibrium manifold: slices through the fold, stability, understeer, "
                                        "Fig. 3/4 plots, parameter sweeps",
                       description="Traces slices of the equilibrium manifold (fixed v) from straight driving "
                                   "through the fold by predictor-corrector continuation on the FMU.")
    p.add_argument("--car", nargs="+", default=["saloon", "sports"],
                   help="preset name(s) (saloon, sports, adams, bmw320i, ford_escort, vw_vanagon) or car file(s) "
                        "(README, 'Your car') (default: saloon sports)")
    p.add_argument("--speeds", nargs="+", type=float, default=[10.0, 20.0, 30.0, 40.0],
                   help="speeds v [m/s] of the slices (default 10 20 30 40)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--loss-function-form", choices=("standard", "printed"), default="standard",
                   help="combined-slip loss function: the Magic Formula's (standard, default) or the form printed "
                        "in the paper (docs/paper-errata.md)")
    p.add_argument("--compare-printed-loss", action="store_true",
                   help="also trace the slices with the printed loss function and compare the folds")
    p.add_argument("--lt2-speed", type=float, nargs="*", default=[20.0],
                   help="speeds of the linear-tire (LT2-CAR) reference slices, dashed in Fig. 3 (default 20)")
    p.add_argument("--sensitivity-b", type=float, nargs="*", default=[1.1, 1.3, 1.5],
                   help="Fig. 4: rear contact to centre of mass distances b [m] at a fixed wheelbase "
                        "(default 1.1 1.3 1.5; the flag with no values skips Fig. 4)")
    p.add_argument("--sensitivity-speed", type=float, default=40.0, help="Fig. 4 speed [m/s] (default 40)")
    p.add_argument("--sensitivity-car", default="sports", help="Fig. 4 car (default sports: a + b = 2.45 m)")
    p.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="parameter sweep, one parameter at a time at every speed; NAME is an FMU parameter "
                        "(m, I_zz, h, ...) or " + ", ".join(f"{k} ({v})" for k, v in SPECIAL_SWEEP_KEYS.items()))
    p.add_argument("--max-slip-deg", type=float, default=60.0,
                   help="stop a slice when a tire slip angle or the steering angle exceeds this [deg] (default 60)")
    p.add_argument("--dask", default=None, metavar="tcp://HOST:PORT",
                   help="run the slices on this Dask distributed scheduler (default: local processes)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (1: serial; default: cores)")
    p.add_argument("--fmu", default=None, help=FMU_HELP)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = output_dir(args.out)   # checked before the long run
    from harness.manifold import make_executor, parse_sweep
    from harness.manifold_study import ManifoldStudy, run_manifold_study, write_manifold_outputs
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    study = ManifoldStudy(cars=args.car, speeds=args.speeds, loss_function_form=args.loss_function_form,
                          compare_printed_loss=args.compare_printed_loss, lt2_speeds=args.lt2_speed or [],
                          sensitivity_b=args.sensitivity_b or [], sensitivity_speed=args.sensitivity_speed,
                          sensitivity_car=args.sensitivity_car, sweeps=dict(parse_sweep(s) for s in args.sweep),
                          max_slip_deg=args.max_slip_deg, fmu=args.fmu)
    executor = make_executor(args.dask, args.workers)
    try:
        results = run_manifold_study(study, executor, progress=not args.quiet)
    finally:
        executor.close()
    written = write_manifold_outputs(results, out, plots=not args.no_plots)
    if not args.quiet:
        print("\n".join(results.summary))
        print("\nwrote " + ", ".join(str(p) for p in written))
    else:
        print(f"wrote {len(written)} files to {args.out}", file=sys.stderr)
    return 0
