"""Exact against finite-difference second derivatives in PRONTO, on the chicane problem of
bench_pronto_casadi.py (LT-CAR sports car, quasi-static desired curve, dt 0.02 s, the explore command's
chicane weights, inputs delta and the driven axle's slip), without CasADi.

Measured in one run, the finite differences being the baseline:
  1. one evaluation of the costate-weighted second derivatives of the RK4 map, sum_i lam_i d2F_i/dz2,
     over the whole grid at the initial trajectory xi_0 = P(xi_d): the exact path (the FMU's
     ltcar_fmi2GetSecondDirectionalDerivative through the four RK4 stages) against forward differences
     of exact first derivatives (PRONTO's default without the entry point) and central ones; best of
     --repeat, and the largest difference between them relative to the largest entry;
  2. two PRONTO runs from xi_0, exact and finite differences: iterations, final cost, wall time and the
     share of it spent in the second derivatives (time inside model.weighted_hessians, on a model built
     with reuse_stage_derivatives=False so that every second-order evaluation of the FMU happens there:
     PRONTO's default fuses them into the linearizations, see bench_pronto_casadi.py for that accounting).

    .venv/bin/python benchmarks/bench_second_derivatives.py [--repeat 5] [--max-iter 100] [--no-pronto]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from harness.exploration import controlled_inputs, input_columns, quasi_static_curve
from harness.exploration_studies import CHICANE_Q, CHICANE_R, REG_Q, REG_R, input_weights
from harness.manoeuvres import chicane
from harness.presets import resolve_car
from harness.pronto import lq
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.fmi_model import FmiModel
from harness.pronto.projection import Trajectory, project
from harness.pronto.regulator import RegulatorWeights, lqr_gains
from harness.pronto.solver import ProntoOptions, pronto
from harness.quasi_static import QuasiStaticSolver


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


class HessianTimer:
    """Wraps model.weighted_hessians to add up the time spent in it."""

    def __init__(self, model: FmiModel) -> None:
        self.model, self.inner, self.seconds, self.calls = model, model.weighted_hessians, 0.0, 0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0
            self.calls += 1


def run_pronto(model, cost, x0, xi0, reg, max_iter: int, exact: bool, dd2) -> dict:
    model._ctx.get_second_dir_der = dd2 if exact else None
    timer = HessianTimer(model)
    model.weighted_hessians = timer
    try:
        t0 = time.perf_counter()
        res = pronto(model, cost, x0, xi0, reg, ProntoOptions(tol=1e-8, max_iter=max_iter))
        wall = time.perf_counter() - t0
    finally:
        del model.weighted_hessians
        model._ctx.get_second_dir_der = dd2
    dirs = [r.direction for r in res.log]
    return dict(res=res, wall=wall, hess=timer.seconds, calls=timer.calls, dirs=dirs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="repetitions of the single evaluation (best taken)")
    ap.add_argument("--max-iter", type=int, default=100, help="PRONTO's iteration limit")
    ap.add_argument("--no-pronto", action="store_true", help="time the single evaluation only")
    args = ap.parse_args(argv)

    car = resolve_car("sports")
    names = controlled_inputs(car.driven_axle, "driven")
    man = chicane(100)
    with QuasiStaticSolver(car) as qs, QuasiStaticSolver(car, variant="lt2_car") as lt2:
        curve = quasi_static_curve(man.name, man.path, man.speed, man.s_start, man.s_stop, 0.02, qs, lt2)
    R = input_weights(CHICANE_R, names, car.driven_axle)
    reg = RegulatorWeights(REG_Q, input_weights(REG_R, names, car.driven_axle))
    ud = curve.ud[:, input_columns(names)]
    cost = LeastSquaresCost(curve.t, curve.xd, ud, CHICANE_Q, R, CHICANE_Q)
    model = FmiModel(parameters=car.parameters, inputs=names)
    dd2 = model._ctx.get_second_dir_der
    if not dd2:
        print("the FMU does not export ltcar_fmi2GetSecondDirectionalDerivative: nothing to compare")
        return 1
    n, h = len(cost.h), cost.h
    desired = Trajectory(curve.xd, ud[:-1])
    _, Fz = model.linearize(h, desired.X[:-1], desired.U)
    xi0 = project(model, h, curve.x0, desired, lqr_gains(Fz, h, reg))
    _, Fz = model.linearize(h, xi0.X[:-1], xi0.U)
    K = lqr_gains(Fz, h, reg)
    q, r = cost.gradients(xi0.X, xi0.U)
    lam = lq.costate(Fz, K, q[:n], r, q[n])[1:]
    X, U = xi0.X[:n], xi0.U
    print(f"problem: {man.name} quasi-static curve, sports car, inputs {', '.join(names)}, {n + 1} grid points, "
          f"dt {h[0]:.3g} s (nx {model.nx}, nu {model.nu})")

    t_lin, _ = best_of(lambda: model.linearize(h, X, U), args.repeat)
    t_exact, H_exact = best_of(lambda: model.weighted_hessians(h, X, U, lam), args.repeat)
    model._ctx.get_second_dir_der = None
    t_fwd, H_fwd = best_of(lambda: model.weighted_hessians(h, X, U, lam), args.repeat)
    t_cen, H_cen = best_of(lambda: model.weighted_hessians(h, X, U, lam, None, True), args.repeat)
    model._ctx.get_second_dir_der = dd2
    scale = np.abs(H_exact).max()
    print(f"one weighted-Hessian evaluation over the grid (best of {args.repeat}):")
    print(f"  exact (second-order AD through the RK4 stages)     {1e3 * t_exact:9.2f} ms")
    print(f"  forward differences of exact first derivatives     {1e3 * t_fwd:9.2f} ms   ratio FD/exact "
          f"{t_fwd / t_exact:.2f}   max |FD - exact| / max |H| {np.abs(H_fwd - H_exact).max() / scale:.1e}")
    print(f"  central differences of exact first derivatives     {1e3 * t_cen:9.2f} ms   ratio FD/exact "
          f"{t_cen / t_exact:.2f}   max |FD - exact| / max |H| {np.abs(H_cen - H_exact).max() / scale:.1e}")
    print(f"  (for scale: the Jacobians, pk_linearize            {1e3 * t_lin:9.2f} ms)")
    if args.no_pronto:
        model.close()
        return 0
    runs = {}
    model.close()
    model = FmiModel(parameters=car.parameters, inputs=names, reuse_stage_derivatives=False)
    dd2 = model._ctx.get_second_dir_der   # this instance's entry point
    for exact in (False, True):
        label = "exact" if exact else "finite differences"
        out = runs[label] = run_pronto(model, cost, curve.x0, xi0, reg, args.max_iter, exact, dd2)
        res = out["res"]
        print(f"PRONTO, {label:18s}: {res.iterations} iterations, {res.status}, cost {res.cost:.10g}, wall "
              f"{out['wall']:.2f} s ({out['wall'] / max(1, res.iterations):.3f} s/iteration), second derivatives "
              f"{out['hess']:.2f} s in {out['calls']} evaluations = {100 * out['hess'] / out['wall']:.1f} % of the "
              f"run; directions: {sum(d == 'second-order' for d in out['dirs'])} second-order, "
              f"{sum(d == 'second-order-shifted' for d in out['dirs'])} shifted, "
              f"{sum(d == 'second-order-stagewise' for d in out['dirs'])} stagewise, "
              f"{sum(d == 'first-order' for d in out['dirs'])} first-order")
    fd, ex = runs["finite differences"], runs["exact"]
    print(f"ratios FD/exact: wall {fd['wall'] / ex['wall']:.2f}, per iteration "
          f"{(fd['wall'] / max(1, fd['res'].iterations)) / (ex['wall'] / max(1, ex['res'].iterations)):.2f}, "
          f"time in second derivatives per evaluation {(fd['hess'] / fd['calls']) / (ex['hess'] / ex['calls']):.2f}; "
          f"cost exact/FD {ex['res'].cost / fd['res'].cost:.8f}")
    model.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
