"""One equilibrium-manifold slice: predictor-corrector continuation vs a naive fsolve sweep.

Both run in the same process on the same FMU instance setup:

* continuation: harness.manifold.trace_slice (Algorithm 1, exact FMU Jacobians), from eta = 0 through
  the fold and on along the other branch until the tires give out; includes the outputs and the
  eigenvalues at every point;
* naive: scipy.optimize.fsolve on (beta, delta, kappa) at each a_lat of a uniform grid (step
  --grid-step), warm started from the previous grid point, finite-difference Jacobian (fsolve's
  default), stopped at the first grid point where it fails (ier != 1 or ||l|| > 1e-10).

Reports the wall times and how far each got: the largest a_lat reached and the points past the fold.

    .venv/bin/python benchmarks/bench_manifold.py [--car sports] [--speed 20] [--repeat 3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def naive_sweep(problem, a_max: float, step: float) -> dict:
    from scipy.optimize import fsolve
    guess = np.zeros(3)
    reached, points, calls = 0.0, 0, 0
    failure = f"grid end a_lat = {a_max:g}"
    for a in np.arange(step, a_max + 0.5 * step, step):
        def f(y, a=a):
            return problem.residual(np.array([a, *y]))
        try:
            sol, info, ier, msg = fsolve(f, guess, full_output=True, xtol=1e-13)
        except Exception as exc:   # the model refusing a trial point
            failure = f"a_lat = {a:.3f}: model refused a trial point ({str(exc)[:80]})"
            break
        calls += info["nfev"]
        res = float(np.linalg.norm(f(sol)))
        if ier != 1 or res > 1e-10:
            why = " ".join(msg.split())[:70]
            failure = f"a_lat = {a:.3f}: fsolve failed (ier = {ier}, ||l|| = {res:.1e}: {why})"
            break
        guess, reached, points = sol, float(a), points + 1
    return {"reached": reached, "points": points, "residual_evaluations": calls, "stopped": failure}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--car", default="sports")
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--grid-step", type=float, default=0.05, help="a_lat grid step of the naive sweep [m/s^2]")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    from harness.equilibrium import EquilibriumProblem, make_evaluator
    from harness.manifold import SliceSpec, _loaded_fmu, trace_slice
    from harness.presets import resolve_car

    car = resolve_car(args.car)
    spec = SliceSpec(car=args.car, parameters=car.parameters, driven_axle=car.driven_axle, v=args.speed)
    _loaded_fmu(None)          # extract the FMU once, outside the timings
    import scipy.optimize  # noqa: F401 - import time outside the timings as well

    times, sl = [], None
    for _ in range(args.repeat):
        t = time.perf_counter()
        sl = trace_slice(spec)
        times.append(time.perf_counter() - t)
    fold = sl.fold_a_lat
    after = sl.branch == "after_fold"
    print(f"car {args.car}, v = {args.speed:g} m/s (FMU {car.driven_axle}-wheel drive, LT-CAR, standard loss)")
    print(f"continuation: {min(times):.4f} s best of {args.repeat} (all: {', '.join(f'{x:.4f}' for x in times)}); "
          f"{len(sl.eta)} points, {sl.corrector_iterations} Newton iterations, {sl.rejected_steps} halvings; "
          f"fold a_lat = {fold:.6f} m/s^2; {int(after.sum())} points past the fold, down to a_lat = "
          f"{sl.a_lat[after].min():.3f} m/s^2, front slip to {np.degrees(np.abs(sl.outputs['beta_front'])).max():.1f} deg; "
          f"stopped: {sl.stop_reason}")

    ev = make_evaluator(car.parameters)
    problem = EquilibriumProblem(ev, args.speed, car.driven_axle)
    ntimes, naive = [], None
    for _ in range(args.repeat):
        t = time.perf_counter()
        naive = naive_sweep(problem, a_max=1.5 * fold, step=args.grid_step)
        ntimes.append(time.perf_counter() - t)
    ev.close()
    print(f"naive fsolve grid (step {args.grid_step:g}): {min(ntimes):.4f} s best of {args.repeat}; "
          f"{naive['points']} points, {naive['residual_evaluations']} residual evaluations; reached a_lat = "
          f"{naive['reached']:.3f} m/s^2 ({naive['reached'] - fold:+.3f} from the fold), 0 points past the fold "
          f"(a grid in a_lat cannot turn round it); stopped: {naive['stopped']}")
    print(f"one slice under 1 s: {min(times) < 1.0}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
