"""Benchmark of the LT-CAR FMU (not a test): `make bench`.

Prints
  1. the cost of one derivative evaluation in C (benchmarks/bench_derivative.c, built by `make bench`):
     the model function compiled from fmu_src/, and the FMU binary called from a C loop, with a trivial
     FMI call (fmi2GetReal of one variable) as baseline, and Co-Simulation driven from C;
  2. the real-time factor of Co-Simulation through fmpy at a 10 ms communication step over 600 s simulated
     (a sinusoidal-steering run), both with a minimal Python master loop on fmpy's FMU2Slave
     (setReal of the inputs, doStep, getReal of the states) and with fmpy.simulate_fmu (input table,
     recorder); baselines measured in the same run: real time, and the cost of a trivial fmpy call
     (FMU2Slave.getReal of one variable).
The machine may be shared: every figure is the best of --repetitions runs, and each is given both by
wall-clock time (what a user waits; the real-time factor proper) and by the CPU time of this process
(time the machine gives to other processes does not count).
"""
from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

REPO = Path(__file__).resolve().parent.parent

STATES = ["x", "y", "psi", "v_x", "v_y", "psi_dot"]
INPUTS = ["delta", "kappa_front", "kappa_rear"]
GOAL = 1000.0


def inputs_at(t):
    """Sinusoidal steering at ~24 m/s, a little rear traction to hold the speed (as in bench_derivative.c)."""
    t = np.asarray(t, dtype=float)
    return np.column_stack([0.03 * np.sin(0.5 * t), np.zeros_like(t), np.full_like(t, 0.004)])


def best_of(reps, fn):
    """(best wall-clock time, best CPU time) of reps calls of fn."""
    walls, cpus = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def c_benchmark(exe: Path, so: Path, reps: int):
    if not exe.is_file():
        print(f"  {exe} not built: run `make bench` (it compiles benchmarks/bench_derivative.c)")
        return None
    proc = subprocess.run([str(exe), str(so), str(reps)], capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        print(f"  {exe} failed:\n{proc.stderr}")
        return None
    lines = proc.stdout.strip().splitlines()
    for line in lines[:-2]:
        print("  " + line)
    return json.loads(lines[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(REPO / "build" / "ltcar.fmu"))
    ap.add_argument("--c-bench", default=str(REPO / "build" / "bench" / "bench_derivative"))
    ap.add_argument("--seconds", type=float, default=600.0, help="simulated time of the CS runs")
    ap.add_argument("--step", type=float, default=0.01, help="communication step")
    ap.add_argument("--repetitions", type=int, default=3)
    args = ap.parse_args(argv)

    fmu_path = Path(args.fmu)
    if not fmu_path.is_file():
        print(f"{fmu_path}: no FMU there (build it with `make fmu`)", file=sys.stderr)
        return 2
    md = read_model_description(str(fmu_path))
    unzip = Path(extract(str(fmu_path), unzipdir=tempfile.mkdtemp(prefix="ltcar_bench_")))
    so = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    print(f"LT-CAR FMU benchmark: {fmu_path} ({platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}), best of {args.repetitions}")

    try:
        print("\n1. C, no Python (benchmarks/bench_derivative.c):")
        c = c_benchmark(Path(args.c_bench), so, args.repetitions)

        print(f"\n2. Co-Simulation through fmpy, {args.step * 1e3:g} ms communication step, "
              f"{args.seconds:g} s simulated:")
        n = int(round(args.seconds / args.step))
        t = np.arange(n + 1) * args.step
        U = inputs_at(t)
        u_vr = [vr[k] for k in INPUTS]
        x_vr = [vr[k] for k in STATES]

        def slave():
            s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="bench")
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            return s

        # baseline: a trivial fmpy call
        s = slave()
        n_trivial = 20000
        one = [vr["v_x"]]
        trivial = best_of(args.repetitions, lambda: [s.getReal(one) for _ in range(n_trivial)])[1] / n_trivial
        s.freeInstance()

        final = {}

        def master_loop():
            s = slave()
            rows = U.tolist()
            set_real, do_step, get_real = s.setReal, s.doStep, s.getReal
            h = args.step
            for k in range(n):
                set_real(u_vr, rows[k])
                do_step(t[k], h)
                get_real(x_vr)
            final["master"] = get_real(x_vr)
            s.freeInstance()

        wall_master, cpu_master = best_of(args.repetitions, master_loop)

        def overhead_loop():
            # the same Python calls without fmi2DoStep: what the master costs whatever the model
            s = slave()
            rows = U.tolist()
            set_real, get_real = s.setReal, s.getReal
            for k in range(n):
                set_real(u_vr, rows[k])
                get_real(x_vr)
            s.freeInstance()

        wall_overhead, cpu_overhead = best_of(args.repetitions, overhead_loop)

        table = np.array(list(zip(t, *U.T)), dtype=[("time", float)] + [(k, float) for k in INPUTS])

        def fmpy_simulate():
            res = simulate_fmu(str(unzip), validate=False, fmi_type="CoSimulation", start_time=0.0,
                               stop_time=args.seconds, output_interval=args.step, input=table, output=STATES)
            final["simulate_fmu"] = [res[k][-1] for k in STATES]

        wall_sim, cpu_sim = best_of(args.repetitions, fmpy_simulate)
        assert np.allclose(final["master"], final["simulate_fmu"], rtol=1e-9, atol=1e-9), final

        rtf_master, rtf_master_cpu = args.seconds / wall_master, args.seconds / cpu_master
        rtf_sim, rtf_sim_cpu = args.seconds / wall_sim, args.seconds / cpu_sim
        per_step_master = cpu_master / n
        per_step_sim = cpu_sim / n
        print(f"  baselines: real time ({args.seconds:g} s); a trivial fmpy call, FMU2Slave.getReal(1 variable), "
              f"{trivial * 1e6:.2f} us CPU")
        print(f"  the loop below without doStep (Python and fmpy only): {wall_overhead:.3f} s wall, "
              f"{cpu_overhead / n * 1e6:.2f} us CPU/step: no FMU can go faster than "
              f"{args.seconds / wall_overhead:.0f}x real time (wall), {args.seconds / cpu_overhead:.0f}x (CPU)")
        print(f"  minimal master loop (setReal, doStep, getReal of 6 states): {wall_master:.3f} s wall, "
              f"{per_step_master * 1e6:.2f} us CPU/step = {per_step_master / trivial:.1f} trivial fmpy calls; "
              f"real-time factor {rtf_master:.0f} (wall), {rtf_master_cpu:.0f} (CPU)")
        print(f"  fmpy.simulate_fmu (input table, recorder):                  {wall_sim:.3f} s wall, "
              f"{per_step_sim * 1e6:.2f} us CPU/step = {per_step_sim / trivial:.1f} trivial fmpy calls; "
              f"real-time factor {rtf_sim:.0f} (wall), {rtf_sim_cpu:.0f} (CPU)")
        if c:
            share = c["cs_step_ns"] * 1e-9 / per_step_master
            print(f"  the FMU's own work per step (C: fmi2SetReal + fmi2DoStep) is {c['cs_step_ns'] / 1e3:.2f} us CPU = "
                  f"{100 * share:.0f}% of the minimal loop's step, "
                  f"{c['cs_step_ns'] / c['model_eval_ns']:.1f} model evaluations' worth")

        print("\nSummary")
        if c:
            print(f"  one derivative evaluation in C: {c['model_eval_ns']:.0f} ns (model function), "
                  f"{c['get_derivatives_ns']:.0f} ns through fmi2GetDerivatives "
                  f"({c['get_derivatives_ns'] / c['trivial_call_ns']:.0f}x a trivial FMI call of "
                  f"{c['trivial_call_ns']:.1f} ns); directional derivative {c['directional_ns']:.0f} ns")
            print(f"  Co-Simulation from C: real-time factor {c['cs_rtf_c']:.0f} (CPU), {c['cs_rtf_c_wall']:.0f} (wall)")
        for label, rtf, rtf_cpu in (("minimal fmpy master loop", rtf_master, rtf_master_cpu),
                                    ("fmpy.simulate_fmu", rtf_sim, rtf_sim_cpu)):
            verdict = "meets" if rtf >= GOAL else "MISSES"
            print(f"  CS through {label}: {rtf:.0f}x faster than real time ({rtf_cpu:.0f}x by CPU time) -> "
                  f"{verdict} the goal of {GOAL:.0f}x")
        summary = {"c": c, "trivial_fmpy_call_us": trivial * 1e6, "rtf_fmpy_master_loop": rtf_master,
                   "rtf_fmpy_master_loop_cpu": rtf_master_cpu, "rtf_fmpy_simulate_fmu_cpu": rtf_sim_cpu,
                   "rtf_bound_fmpy_overhead_only": args.seconds / wall_overhead,
                   "rtf_fmpy_simulate_fmu": rtf_sim, "seconds": args.seconds, "step": args.step}
        print(json.dumps(summary))
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
