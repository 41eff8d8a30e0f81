"""PRONTO against CasADi + IPOPT on the same least-squares trajectory problem.

Problem: the LT-CAR (sports car) on the chicane path of harness.manoeuvres at the 100 % speed profile,
desired curve the quasi-static curve (LT-CAR equilibria, LT2-CAR beyond the fold), grid dt = 0.02 s,
the explore command's chicane weights (Q over the states, R 1e-3 steering, 1e-2 driven-axle slip,
1 the other axle's slip, P1 = Q; harness/exploration_studies.py), x(0) = desired
x(0), inputs u = (delta, kappa) with kappa the driven axle's slip as in the paper (`--inputs all`: both
slips free). Both solvers get the same discrete problem (RK4 with held inputs, trapezoidal state cost,
rectangle input cost) and the same initial trajectory xi_0 = P(xi_d) (PRONTO's projection of the
desired curve, a trajectory of the FMU). IPOPT: multiple shooting, exact Hessian (CasADi AD), MUMPS,
the inputs bounded by the FMU's ranges (|kappa| <= 1: outside, the FMU refuses to evaluate, so PRONTO's
projections never go there). `--desired reference`: the explore chicane study's problem instead (the
100 % chicane reference trace as desired curve, its car, all three inputs, the reference's grid).

Reported, in one run: both final costs (IPOPT's optimum re-evaluated with the same discrete cost, and
its RK4 defect through the FMU), both wall times (IPOPT's solve and its NLP build separately), their
ratios, and the time PRONTO needs to come within 1 % of IPOPT's cost.

The CasADi copy of the model equations below exists for this benchmark only; it is first checked
against the FMU's derivatives and Jacobians at many random points (the FMU stays the implementation).

    .venv/bin/python benchmarks/bench_pronto_casadi.py [--desired quasi-static|reference] [--dt 0.02]
                                                   [--percent 100] [--inputs driven|all]
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from harness.exploration import INPUTS, controlled_inputs, input_columns, quasi_static_curve
from harness.exploration_studies import CHICANE_Q, CHICANE_R, REG_Q, REG_R, input_weights
from harness.fmi import ModelExchangeEvaluator
from harness.manoeuvres import chicane
from harness.presets import resolve_car
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.fmi_model import FmiModel
from harness.pronto.projection import Trajectory, project
from harness.pronto.regulator import RegulatorWeights, lqr_gains
from harness.pronto.solver import ProntoOptions, pronto
from harness.quasi_static import QuasiStaticSolver


# ------------------------------------------------------------- the model in CasADi symbols
def _pure(d, c, B, e, s):
    Bs = B * s
    return d * ca.sin(c * ca.atan(Bs - e * (Bs - ca.atan(Bs))))


def _loss(c, r1, r2, s, o):
    return ca.cos(c * ca.atan(s * r1 / ca.sqrt(1 + r2**2 * o**2)))   # standard form (docs/paper-errata.md E10)


def _tire(p, side, kappa, beta):
    def g(n):
        return p[f"{n}_{side}"]
    fx0 = _pure(g("d_x"), g("c_x"), g("b_x"), g("e_x"), kappa)
    fy0 = _pure(g("d_y"), g("c_y"), g("b_y"), g("e_y"), beta)
    gx = _loss(g("c_xbeta"), g("r_bx1"), g("r_bx2"), beta, kappa)
    gy = _loss(g("c_ykappa"), g("r_by1"), g("r_by2"), kappa, beta)
    return fx0 * gx, -fy0 * gy


def casadi_dynamics(p: dict) -> ca.Function:
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    m, a, b, h, Izz, Ixz, grav = (p[k] for k in ("m", "a", "b", "h", "I_zz", "I_xz", "g"))
    L = a + b
    psi, vx, vy, r = x[2], x[3], x[4], x[5]
    delta, kf, kr = u[0], u[1], u[2]
    cd, sd = ca.cos(delta), ca.sin(delta)
    vfy = vy + L * r
    vfxw = cd * vx + sd * vfy
    vfyw = cd * vfy - sd * vx
    beta_r = ca.atan(vy / vx)
    beta_f = ca.atan(vfyw / vfxw)
    mufx, mufy = _tire(p, "front", kf, beta_f)
    murx, mury = _tire(p, "rear", kr, beta_r)
    mufxb = mufx * cd - mufy * sd
    mufyb = mufx * sd + mufy * cd
    A = ca.SX.zeros(5, 5)
    A[0, 0] = m
    A[0, 3] = mufxb
    A[0, 4] = murx
    A[1, 1] = m
    A[1, 2] = m * b
    A[1, 3] = mufyb
    A[1, 4] = mury
    A[2, 1] = m * b
    A[2, 2] = Izz + m * b * b
    A[2, 3] = L * mufyb
    A[3, 3] = -1
    A[3, 4] = -1
    A[4, 0] = -m * h
    A[4, 3] = L
    rhs = ca.vertcat(m * b * r**2 + m * vy * r, -m * vx * r, -m * b * vx * r, m * grav,
                     -((Ixz + m * h * b) * r**2 + m * h * vy * r + m * grav * b))
    z = ca.solve(A, rhs)
    f = ca.vertcat(ca.cos(psi) * vx - ca.sin(psi) * vy, ca.sin(psi) * vx + ca.cos(psi) * vy, r, z[0], z[1], z[2])
    return ca.Function("f", [x, u], [f])


def restricted(f: ca.Function, names) -> ca.Function:
    """f(x, u) with u the named inputs only, the FMU's others held at 0 (as FmiModel holds them)."""
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", len(names))
    full = [ca.SX(0)] * len(INPUTS)
    for j, c in enumerate(input_columns(names)):
        full[c] = u[j]
    return ca.Function("f", [x, u], [f(x, ca.vertcat(*full))])


def check_against_fmu(f: ca.Function, params: dict, n: int = 2000) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    J = ca.Function("J", [xs, us], [ca.jacobian(f(xs, us), ca.vertcat(xs, us))])
    ef = ej = 0.0
    with ModelExchangeEvaluator(parameters=params) as ev:
        for _ in range(n):
            x = np.array([rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(-3, 3), rng.uniform(5, 45),
                          rng.uniform(-2, 2), rng.uniform(-0.6, 0.6)])
            u = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)])
            fa = ev.derivatives(x, u)
            fb = np.array(f(x, u)).ravel()
            ef = max(ef, np.abs(fa - fb).max() / max(1.0, np.abs(fa).max()))
            Ax, Bu = ev.jacobian(x, u)
            Jb = np.array(J(x, u))
            ej = max(ej, np.abs(np.hstack([Ax, Bu]) - Jb).max() / max(1.0, np.abs(Jb).max()))
    return ef, ej


def rk4(f: ca.Function, hstep: float) -> ca.Function:
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", f.size1_in(1))
    k1 = f(x, u)
    k2 = f(x + hstep / 2 * k1, u)
    k3 = f(x + hstep / 2 * k2, u)
    k4 = f(x + hstep * k3, u)
    return ca.Function("F", [x, u], [x + hstep / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def solve_ipopt(f, cost: LeastSquaresCost, x0, init: Trajectory, tol: float, u_lo=None, u_hi=None):
    """Multiple shooting; the inputs bounded by the FMU's ranges (u_lo, u_hi), the domain PRONTO's
    projections stay in."""
    n = len(cost.h)
    nu = cost.nu
    hstep = float(cost.h[0])
    assert np.allclose(cost.h, hstep)
    F = rk4(f, hstep).map(n, "serial")
    X = ca.MX.sym("X", 6, n + 1)
    U = ca.MX.sym("U", nu, n)
    ex = X - ca.DM(cost.xd.T)
    eu = U - ca.DM(cost.ud.T)
    J = 0.5 * (ca.sum2(ca.DM(cost.wx).T * ca.sum1(ex * ca.mtimes(ca.DM(cost.Q), ex)))
               + ca.sum2(ca.DM(cost.h).T * ca.sum1(eu * ca.mtimes(ca.DM(cost.R), eu)))
               + ca.mtimes([ex[:, n].T, ca.DM(cost.P1), ex[:, n]]))
    g = ca.vertcat(ca.vec(X[:, 0] - ca.DM(x0)), ca.vec(X[:, 1:] - F(X[:, :n], U)))
    w = ca.vertcat(ca.vec(X), ca.vec(U))
    t_build = time.perf_counter()
    solver = ca.nlpsol("ipopt", "ipopt", {"x": w, "f": J, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": tol,
                        "ipopt.max_iter": 500})
    t_build = time.perf_counter() - t_build
    w0 = np.concatenate([init.X.T.ravel(order="F"), init.U.T.ravel(order="F")])
    lbx = np.full(len(w0), -np.inf)
    ubx = np.full(len(w0), np.inf)
    if u_lo is not None:
        lbx[6 * (n + 1):] = np.tile(u_lo, n)
        ubx[6 * (n + 1):] = np.tile(u_hi, n)
    t0 = time.perf_counter()
    sol = solver(x0=w0, lbg=0, ubg=0, lbx=lbx, ubx=ubx)
    t_solve = time.perf_counter() - t0
    wopt = np.array(sol["x"]).ravel()
    Xo = wopt[: 6 * (n + 1)].reshape(n + 1, 6)
    Uo = wopt[6 * (n + 1):].reshape(n, nu)
    st = solver.stats()
    return Xo, Uo, float(sol["f"]), t_build, t_solve, st["iter_count"], st["return_status"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--desired", choices=("quasi-static", "reference"), default="quasi-static",
                    help="desired curve: the quasi-static curve of the chicane path and speed profile (sports car, "
                         "inputs driven), or the explore study's: the chicane reference trace (its car, all inputs, "
                         "the explore command's chicane weights, the reference's 50 Hz grid)")
    ap.add_argument("--car", default=None, help="default: sports (quasi-static), the reference's car (reference)")
    ap.add_argument("--percent", type=int, default=100)
    ap.add_argument("--dt", type=float, default=0.02, help="grid step of the quasi-static curve [s]")
    ap.add_argument("--inputs", choices=("driven", "all"), default=None,
                    help="default: driven (quasi-static), all (reference)")
    ap.add_argument("--fallback", choices=("best", "first-order", "stagewise", "shift"), default="best",
                    help="PRONTO where the second-order LQ problem is not positive definite")
    ap.add_argument("--tol", type=float, default=1e-8, help="PRONTO: -Dg.zeta tolerance; IPOPT: its tol")
    ap.add_argument("--max-iter", type=int, default=100, help="PRONTO's iteration limit")
    args = ap.parse_args(argv)
    case = None
    if args.desired == "reference":
        from harness.crosscheck import REFERENCE_DIR, read_case
        case = read_case(REFERENCE_DIR / f"chicane_{args.percent:03d}")
    car = resolve_car(args.car or (case.thresholds.car if case is not None else "sports"))
    f_full = casadi_dynamics(car.parameters)
    ef, ej = check_against_fmu(f_full, car.parameters)
    print(f"CasADi model vs FMU at 2000 random points: max relative error f {ef:.2e}, Jacobian {ej:.2e}")
    if ef > 1e-10 or ej > 1e-8:
        print("the CasADi copy does not match the FMU: stopping")
        return 1
    names = controlled_inputs(car.driven_axle, args.inputs or ("all" if case is not None else "driven"))
    f = restricted(f_full, names)
    if case is None:
        man = chicane(args.percent)
        with QuasiStaticSolver(car) as qs, QuasiStaticSolver(car, variant="lt2_car") as lt2:
            curve = quasi_static_curve(man.name, man.path, man.speed, man.s_start, man.s_stop, args.dt, qs, lt2)
        what = (f"{man.name} quasi-static curve, {int(curve.lt2_fallback.sum())} points beyond the fold (LT2-CAR)")
    else:
        from harness.exploration import reference_curve
        curve = reference_curve(case)
        what = f"{case.name} reference trace, car {car.name}"
    Qc, R = CHICANE_Q, input_weights(CHICANE_R, names, car.driven_axle)
    reg = RegulatorWeights(REG_Q, input_weights(REG_R, names, car.driven_axle))
    ud = curve.ud[:, input_columns(names)]
    cost = LeastSquaresCost(curve.t, curve.xd, ud, Qc, R, Qc)
    model = FmiModel(parameters=car.parameters, inputs=names)
    n = len(cost.h)
    print(f"problem: {what}, {n + 1} grid points, dt {cost.h[0]:.4g} s, T {curve.t[-1]:.2f} s; inputs "
          f"{', '.join(names)} ({', '.join(k for k in INPUTS if k not in names) or 'none'} held at 0); "
          f"R diag {np.diag(R).tolist()}")
    # the shared initial trajectory: xi_0 = P(xi_d)
    desired = Trajectory(curve.xd, ud[:-1])
    _, Fz = model.linearize(cost.h, desired.X[:-1], desired.U)
    xi0 = project(model, cost.h, curve.x0, desired, lqr_gains(Fz, cost.h, reg))
    g_init = cost.value(xi0.X, xi0.U)

    t0 = time.perf_counter()
    res = pronto(model, cost, curve.x0, xi0, reg, ProntoOptions(tol=args.tol, max_iter=args.max_iter,
                                                               fallback=args.fallback))
    t_pronto = time.perf_counter() - t0
    u_lo, u_hi = model.bounds[0][6:], model.bounds[1][6:]
    Xi, Ui, J_ipopt, t_build, t_ipopt, it_ipopt, status = solve_ipopt(f, cost, curve.x0, xi0, args.tol, u_lo, u_hi)
    # IPOPT's optimum evaluated with the same discrete cost and checked against the FMU's RK4 map
    g_ipopt = cost.value(Xi, Ui)
    defect = float(np.abs(model.step_all(cost.h, Xi[:-1], Ui) - Xi[1:]).max())
    # PRONTO's cost after each iteration and the time it took to get there
    # (log[k + 1].cost is the cost after iteration k, reached after the seconds of records 0..k)
    elapsed = np.cumsum([r.seconds for r in res.log])
    within = [k for k in range(len(res.log) - 1) if res.log[k + 1].cost <= 1.01 * g_ipopt]
    t_within = float(elapsed[within[0]]) if within else float("nan")
    print(f"initial cost g(xi_0)          {g_init:.10g}")
    print(f"PRONTO  cost {res.cost:.10g}  iterations {res.iterations}  {res.status}  wall {t_pronto:.3f} s  "
          f"(-Dg.zeta last {-res.log[-1].dg_zeta:.2e}; full steps {sum(r.step == 1.0 for r in res.log)}; "
          f"first-order fallbacks {sum(r.direction == 'first-order' for r in res.log)}; shifted "
          f"{sum(r.direction == 'second-order-shifted' for r in res.log)})")
    active = int(np.sum((Ui <= u_lo + 1e-9) | (Ui >= u_hi - 1e-9)))
    print(f"IPOPT   cost {g_ipopt:.10g}  iterations {it_ipopt}  {status}  wall {t_ipopt:.3f} s solve "
          f"+ {t_build:.3f} s build  (its objective {J_ipopt:.10g}; FMU RK4 defect of its optimum {defect:.2e}; "
          f"{active} input bounds active)")
    print(f"cost ratio PRONTO/IPOPT {res.cost / g_ipopt:.6f}   time ratio IPOPT solve / PRONTO "
          f"{t_ipopt / t_pronto:.3f}  (with build {(t_ipopt + t_build) / t_pronto:.3f})")
    print(f"PRONTO within 1 % of IPOPT's cost after {within[0] + 1 if within else '-'} iterations, "
          f"{t_within:.3f} s (IPOPT solve / that: {t_ipopt / t_within:.3f})")
    print("log:", [(r.iteration, f"{r.cost:.6g}", f"{r.dg_zeta:.2e}", round(r.step, 3), r.direction[:1]) for r in res.log])
    model.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
