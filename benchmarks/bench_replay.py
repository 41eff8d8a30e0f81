"""Benchmark of the open-loop replay (not a test): the fmpy loop against the C loop, in the same run.

    make kernels fmu && .venv/bin/python benchmarks/bench_replay.py [--repetitions 3] [--step 0.01]

One open-loop replay of every reference case (reference_data/*, inputs linearly interpolated, the case's
car) through the harness API, `CoSimulator.open_loop(..., use_c=False)` (fmpy, one Python iteration per
communication step) against `use_c=True` (harness/fmi/replay.c, the whole grid in one call), on the same
CoSimulator. Each figure is the best of --repetitions (the machine may be shared; the two paths alternate),
given by wall-clock time (what a user waits; real-time factor = simulated time / wall time) and by the
CPU time of this process. Every C run is checked bitwise equal to its fmpy run. The goal is at least
1000x real time for the C path at 10 ms steps.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

from harness.cosim import CoSimulator, case_grid, resample_inputs
from harness.crosscheck import load_cases
from harness.fmi import DEFAULT_FMU, LoadedFmu
from harness.validation import car_for

GOAL = 1000.0


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    result = fn()
    return time.perf_counter() - w, time.process_time() - c, result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repetitions", type=int, default=3, help="runs per case and path; the best counts (default 3)")
    ap.add_argument("--step", type=float, default=0.01, help="communication step in s (default 0.01)")
    ap.add_argument("--progress", action="store_true",
                    help="pass a progress callback (a counter), as `harness validate` does; the C loop then runs in chunks")
    ap.add_argument("--fmu", default=str(DEFAULT_FMU), help=f"the FMU (default {DEFAULT_FMU})")
    args = ap.parse_args(argv)
    if args.repetitions < 1 or not args.step > 0:
        ap.error("--repetitions must be >= 1 and --step positive")

    cases = load_cases()
    ticks = [0]

    def count(k: int) -> None:
        ticks[0] += k
    progress = count if args.progress else None
    print(f"open-loop replay, {len(cases)} reference cases, step {args.step * 1e3:g} ms, best of "
          f"{args.repetitions}{', with a progress callback' if progress else ''}; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    head = f"{'case':<15} {'steps':>6} {'sim s':>7} | {'fmpy wall':>9} {'cpu':>7} {'x rt':>6} | " \
           f"{'C wall':>8} {'cpu':>7} {'x rt':>6} | {'ratio':>5}"
    print(head)
    print("-" * len(head))
    totals = np.zeros(4)  # best wall/cpu of fmpy, then C
    sim_total = steps_total = 0
    with CoSimulator(LoadedFmu.load(args.fmu)) as sim:
        for case in cases:
            grid = case_grid(case, args.step)
            u = resample_inputs(case.inputs, grid)
            x0, p = case.initial_state(), car_for(case).parameters
            best = {False: [np.inf, np.inf], True: [np.inf, np.inf]}
            traces = {}
            for _ in range(args.repetitions):
                for use_c in (False, True):
                    w, c, tr = timed(lambda grid=grid, u=u, x0=x0, p=p, use_c=use_c: sim.open_loop(
                        grid, u, x0, p, interpolate=True, use_c=use_c, progress=progress))
                    best[use_c] = [min(best[use_c][0], w), min(best[use_c][1], c)]
                    traces[use_c] = tr
            py, cc = traces[False], traces[True]
            same = py.failure == cc.failure and all(np.array_equal(py[n], cc[n]) for n in py.signals)
            if not same:
                print(f"{case.name}: the C path differs from the fmpy path", file=sys.stderr)
                return 1
            span = float(grid[-1] - grid[0])
            (pw, pc), (cw, ccpu) = best[False], best[True]
            totals += (pw, pc, cw, ccpu)
            sim_total += span
            steps_total += len(grid) - 1
            print(f"{case.name:<15} {len(grid) - 1:>6} {span:>7.2f} | {pw * 1e3:>7.1f}ms {pc * 1e3:>5.1f}ms "
                  f"{span / pw:>6.0f} | {cw * 1e3:>6.1f}ms {ccpu * 1e3:>5.1f}ms {span / cw:>6.0f} | {pw / cw:>5.1f}"
                  + ("" if py.failure is None else f"  (refused: {py.failure})"))
        sim.fmu.cleanup()
    pw, pc, cw, ccpu = totals
    print("-" * len(head))
    print(f"{'all':<15} {steps_total:>6} {sim_total:>7.2f} | {pw * 1e3:>7.1f}ms {pc * 1e3:>5.1f}ms "
          f"{sim_total / pw:>6.0f} | {cw * 1e3:>6.1f}ms {ccpu * 1e3:>5.1f}ms {sim_total / cw:>6.0f} | {pw / cw:>5.1f}")
    print(f"per step: fmpy {pw / steps_total * 1e6:.1f} us wall ({pc / steps_total * 1e6:.1f} us CPU), "
          f"C {cw / steps_total * 1e6:.1f} us wall ({ccpu / steps_total * 1e6:.1f} us CPU)")
    print(f"x real time (wall): fmpy {sim_total / pw:.0f}, C {sim_total / cw:.0f} (goal >= {GOAL:.0f}: "
          f"{'met' if sim_total / cw >= GOAL else 'NOT met'}); by CPU time: fmpy {sim_total / pc:.0f}, "
          f"C {sim_total / ccpu:.0f}; C / fmpy speed-up {pw / cw:.1f}x wall, {pc / ccpu:.1f}x CPU; "
          f"all C runs bitwise equal to fmpy")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
