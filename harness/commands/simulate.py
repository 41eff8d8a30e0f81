"""`simulate`: run the FMU's Co-Simulation interface on an input CSV."""
from __future__ import annotations

import argparse

import numpy as np

from harness.cosim import simulate_cosimulation
from harness.fmi import INPUT_NAMES, STATE_NAMES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="co-simulate the FMU on a constant input (smoke test)")
    p.add_argument("--fmu", default=None, help="FMU path (default build/ltcar.fmu)")
    p.add_argument("--speed", type=float, default=20.0, help="initial v_x [m/s]")
    p.add_argument("--delta", type=float, default=0.02, help="steering angle [rad]")
    p.add_argument("--stop", type=float, default=5.0, help="stop time [s]")
    p.add_argument("--step", type=float, default=0.01, help="communication step [s]")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.speed <= 0:
        raise ValueError(f"--speed must be positive, got {args.speed}")
    t = np.arange(0.0, args.stop + 0.5 * args.step, args.step)
    u = np.zeros((len(t), len(INPUT_NAMES)))
    u[:, 0] = args.delta
    out = simulate_cosimulation(args.fmu, t, u, [0, 0, 0, args.speed, 0, 0], outputs=STATE_NAMES)
    print("t=%.2f " % t[-1] + " ".join(f"{n}={v:.6g}" for n, v in zip(STATE_NAMES, out[-1])))
    return 0
