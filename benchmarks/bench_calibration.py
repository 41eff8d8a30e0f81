"""Calibration from traces: this harness's Levenberg-Marquardt with FMU sensitivities against
scipy.optimize.least_squares with finite-difference Jacobians over whole simulations, and against
modestpy (genetic algorithm then SLSQP; optional: `pip install -e '.[bench-calibration]'`), in one run.

The same problem for all: the FMU build/ltcar.fmu, open-loop dlc_080 (the MB reference's inputs replayed,
held over each 0.01 s step), five parameters b_y/d_y front and rear and I_zz started at 0.8-1.2 x the
bmw320i preset, bounds 0.5-1.5 x, signals v_y, psi_dot, v_x weighted by 1 / mean |data|, cost
J = mean squared weighted residual. Every final point is scored by the same Co-Simulation run.

    .venv/bin/python benchmarks/bench_calibration.py [--no-modestpy] [--simulation cosimulation|rk4]
        [--substeps 8] [--sensitivity-substeps N] [--repeat N]

Each method's set-up (the FMU unpacked, its instances made) is done before its clock starts; every
simulation and derivative of the calibration itself is on the clock.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
import types

import numpy as np

NAMES = ("b_y_front", "d_y_front", "b_y_rear", "d_y_rear", "I_zz")
START_FACTORS = (0.8, 1.2, 1.15, 0.85, 1.2)
SIGNALS = ("v_y", "psi_dot", "v_x")


def setup():
    from harness.calibration import case_data
    from harness.crosscheck import load_cases
    from harness.fmi import default_fmu_path
    from harness.presets import resolve_car
    car = dict(resolve_car("bmw320i").parameters)
    case = case_data(load_cases(["dlc_080"])[0])
    start = {n: f * car[n] for n, f in zip(NAMES, START_FACTORS)}
    bounds = {n: (0.5 * car[n], 1.5 * car[n]) for n in NAMES}
    return str(default_fmu_path()), car, case, start, bounds


class CsCost:
    """Weighted residuals from whole Co-Simulation runs, the inputs interpolated between the samples as the
    calibration and the validation replay them (the FD baseline's model and every final score)."""

    def __init__(self, fmu, car, case):
        from harness.calibration.problem import weights_for
        from harness.cosim import CoSimulator
        self.sim = CoSimulator(fmu, outputs=("x", "y", "psi", "v_x", "v_y", "psi_dot"))
        self.car, self.case = car, case
        self.w = weights_for(case, SIGNALS)
        self.d = np.column_stack([case.data[s] for s in SIGNALS])
        self.simulations = 0
        self.refused = 0

    def residuals(self, values):
        self.simulations += 1
        p = {**self.car, **dict(zip(NAMES, map(float, values)))}
        tr = self.sim.open_loop(self.case.time, self.case.inputs, self.case.x0, p, interpolate=True)   # as calibrate
        if tr.failure:       # a refused trial: a large residual, the trial is rejected, the run goes on
            self.refused += 1
            return np.full(self.d.size, 10.0)
        y = np.column_stack([tr.signals[s] for s in SIGNALS])
        return ((y - self.d) * self.w).ravel()

    def cost(self, values):
        r = self.residuals(values)
        return float(r @ r) / len(r)


def run_ours(fmu, car, case, start, bounds, substeps, sensitivity_substeps=None, differences="forward",
             simulation="cosimulation"):
    from harness.calibration import build_problem, calibrate
    from harness.calibration.sensitivity import forget_trajectories
    # the set-up before the clock, as the baseline builds its Co-Simulator (and instance) before its clock:
    # the FMU unpacked and checked, this process's instances made by one evaluation at the start values,
    # whose trajectory is then forgotten (the calibration on the clock simulates everything itself)
    problem = build_problem(fmu, [case], car, NAMES, bounds, signals=SIGNALS, start=start, substeps=substeps,
                            sensitivity_substeps=sensitivity_substeps, differences=differences, simulation=simulation)
    problem.responses(problem.start, sensitivities=False)
    problem.simulations = 0
    forget_trajectories()
    t = time.perf_counter()
    res = calibrate(problem)
    return {"x": np.array([res.parameters[n] for n in NAMES]), "time": time.perf_counter() - t,
            "simulations": problem.simulations, "sensitivity runs": problem.sensitivity_runs,
            "note": f"{res.lm.iterations} iterations, {res.lm.rejected} rejected trials, {res.lm.message}"}


def run_fd(fmu, car, case, start, bounds):
    from scipy.optimize import least_squares
    cs = CsCost(fmu, car, case)
    scale = np.array([start[n] for n in NAMES])
    lo = np.array([bounds[n][0] for n in NAMES]) / scale
    hi = np.array([bounds[n][1] for n in NAMES]) / scale
    t = time.perf_counter()
    out = least_squares(lambda th: cs.residuals(th * scale), np.ones(len(NAMES)), jac="2-point", bounds=(lo, hi),
                        method="trf", diff_step=1e-6)
    return {"x": out.x * scale, "time": time.perf_counter() - t, "simulations": cs.simulations,
            "note": f"nfev {out.nfev}, njev {out.njev}, status {out.status}, {cs.refused} refused"}


def _patch_modestpy_imports():
    """modestpy 0.1.1 imports pyDOE (not always installable) and uses pandas < 2 APIs: patched here, at run
    time, never vendored."""
    if importlib.util.find_spec("pyDOE") is None:
        from scipy.stats import qmc
        shim = types.ModuleType("pyDOE")
        shim.lhs = lambda n, samples=None, **_: qmc.LatinHypercube(d=n, seed=0).random(samples or n)
        sys.modules["pyDOE"] = shim
    import pandas as pd
    if not hasattr(pd.DataFrame, "append"):
        def append(self, other, ignore_index=False, **_):
            other = other if isinstance(other, pd.DataFrame) else pd.DataFrame([other])
            return pd.concat([self, other], ignore_index=ignore_index)
        pd.DataFrame.append = append
    # pandas 2: float() of a one-row Series fails; modestpy stores parameters as such Series
    from modestpy.fmi import model as mmodel

    def parameters_from_df(self, df):
        if df is not None:
            for col in df:
                self.parameters[col] = float(df[col].iloc[0])
    mmodel.Model.parameters_from_df = parameters_from_df
    # a trial the FMU refuses (a spin below v_min) leaves the reused instance in the error state, and
    # modestpy never resets it: every later simulation then fails. Reset it, so only that trial is lost.
    simulate = mmodel.Model.simulate
    if not getattr(simulate, "_ltcar_patched", False):
        def simulate_resetting(self, reset=True):
            try:
                return simulate(self, reset)
            except Exception:
                self.model.reset()
                raise
        simulate_resetting._ltcar_patched = True
        mmodel.Model.simulate = simulate_resetting


def run_modestpy(fmu, car, case, start, bounds):
    _patch_modestpy_imports()
    import pandas as pd
    from modestpy import Estimation

    from harness.fmi import STATE_NAMES
    inp = pd.DataFrame(case.inputs, columns=["delta", "kappa_front", "kappa_rear"], index=case.time)
    inp.index.name = "time"
    ideal = pd.DataFrame({s: case.data[s] for s in SIGNALS}, index=case.time)
    ideal.index.name = "time"
    known = {k: v for k, v in car.items() if k not in NAMES}
    known.update({n: float(v) for n, v in zip(STATE_NAMES, case.x0)})
    est = {n: (start[n], bounds[n][0], bounds[n][1]) for n in NAMES}
    with tempfile.TemporaryDirectory() as wd:
        t = time.perf_counter()
        session = Estimation(wd, fmu, inp, known, est, ideal, methods=("MODESTGA", "SCIPY"), default_log=False)
        best = session.estimate()
        elapsed = time.perf_counter() - t
    return {"x": np.array([float(best[n]) for n in NAMES]), "time": elapsed, "simulations": None,
            "note": "GA then SLSQP (modestpy defaults)"}


def repeated(run, n: int) -> dict:
    """The fastest of n runs (they end at the same point: a deterministic method), with the median time."""
    runs = [run() for _ in range(max(1, n))]
    best = min(runs, key=lambda r: r["time"])
    if n > 1:
        best["note"] += f"; fastest of {n}, median {float(np.median([r['time'] for r in runs])):.2f} s"
        if any(not np.array_equal(r["x"], best["x"]) for r in runs):
            best["note"] += "; NOT the same result in every repeat"
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-modestpy", action="store_true")
    ap.add_argument("--substeps", type=int, default=8)
    ap.add_argument("--sensitivity-substeps", type=int, default=None,
                    help="RK4 steps per interval of the map the sensitivities are propagated through (default: substeps)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each method N times and report the fastest (and the median) time: the shared machine's "
                         "load varies by 2x between runs (default 1)")
    ap.add_argument("--parameter-differences", choices=("forward", "central"), default="forward",
                    help="F_p by forward (default) or central differences of the one-step map")
    ap.add_argument("--simulation", choices=("cosimulation", "rk4"), default="cosimulation",
                    help="this harness's residuals: from the FMU's Co-Simulation (default, as `calibrate`) or from "
                         "the RK4 map of --substeps steps per interval")
    args = ap.parse_args(argv)
    fmu, car, case, start, bounds = setup()
    score = CsCost(fmu, car, case)
    print(f"open-loop dlc_080, {len(case.time)} samples, parameters {', '.join(NAMES)}; start factors {START_FACTORS}; "
          f"start cost {score.cost([start[n] for n in NAMES]):.6g}; this harness's residuals from "
          + ("the FMU's Co-Simulation" if args.simulation == "cosimulation" else f"RK4, {args.substeps} substeps")
          + ", sensitivities through RK4 with "
          + (f"{args.sensitivity_substeps} substeps" if args.sensitivity_substeps else
             "substeps of at most 0.01 s (the default)" if args.simulation == "cosimulation" else
             f"{args.substeps} substeps"))
    from harness.calibration.sensitivity import forget_trajectories

    def ours():
        forget_trajectories()   # no trial trajectory carried over from a previous repeat
        return run_ours(fmu, car, case, start, bounds, args.substeps, args.sensitivity_substeps,
                        args.parameter_differences, args.simulation)

    results = {"this harness (LM, FMU sensitivities)": repeated(ours, args.repeat),
               "scipy least_squares, FD Jacobian": repeated(lambda: run_fd(fmu, car, case, start, bounds), args.repeat)}
    if not args.no_modestpy:
        try:
            results["modestpy"] = run_modestpy(fmu, car, case, start, bounds)
        except Exception as exc:   # a benchmark reports what an optional competitor did
            print(f"modestpy: could not run ({type(exc).__name__}: {exc})")
    ours = results["this harness (LM, FMU sensitivities)"]
    for name, r in results.items():
        r["cost"] = score.cost(r["x"])
        sims = "" if r["simulations"] is None else f", {r['simulations']} simulations"
        extra = f", {r['sensitivity runs']} with sensitivities" if "sensitivity runs" in r else ""
        print(f"{name:<40} J = {r['cost']:.6g}  time {r['time']:.2f} s{sims}{extra}  ({r['note']})")
        print("    " + ", ".join(f"{n} {v:.6g}" for n, v in zip(NAMES, r["x"])))
    for name, r in results.items():
        if r is not ours:
            print(f"ratio {name} / this harness: time {r['time'] / ours['time']:.2f}x, "
                  f"cost {r['cost'] / ours['cost']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
