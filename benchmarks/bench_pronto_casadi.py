"""PRONTO against CasADi + IPOPT on the same least-squares trajectory problems, one run each.

Problems (`--problem`, default all three):
- chicane: the LT-CAR (sports car) on the chicane path of harness.manoeuvres at the 100 % speed profile,
  desired curve the quasi-static curve (LT-CAR equilibria, LT2-CAR beyond the fold), grid dt = 0.02 s,
  the explore command's chicane weights (harness/exploration_studies.py), inputs u = (delta, kappa) with
  kappa the driven axle's slip as in the paper (`--inputs all`: both slips free);
- reference: the explore chicane study's problem (the 100 % chicane reference trace as desired curve,
  its car, all three inputs, the reference's grid);
- hairpin: one lap of harness.exploration.hairpin_circuit_path() from station 30 m at a constant
  10.7 m/s (`--hairpin-speed`; desired peak a_lat 1.04 x the LT-CAR fold's), the LT2-CAR quasi-static
  desired curve, dt 0.05 s and the track study's weights, as benchmarks/bench_pronto_tire_limit.py.

Both solvers get the same discrete problem (RK4 with held inputs, trapezoidal state cost, rectangle input
cost), the same tolerance number (`--tol`: PRONTO's -Dg.zeta, IPOPT's tol) and the same initial
trajectory xi_0 = P(xi_d) (PRONTO's projection of the desired curve, a trajectory of the FMU; at the tire
limit with the regulator's Q scaled down as PRONTO's own first projection does). IPOPT: multiple
shooting, exact Hessian (CasADi AD), MUMPS, the inputs bounded by the FMU's ranges (|kappa| <= 1:
outside, the FMU refuses to evaluate). PRONTO: FmiModel (exact second derivatives from the FMU where it
exports them), `--fallback` (default lm).

Reported per problem: both final costs (IPOPT's optimum re-evaluated with the same discrete cost, and
its RK4 defect through the FMU), wall times (IPOPT's solve and its NLP build separately) and their ratio,
iterations, the cost ratio, PRONTO's time by part (linearizations, second derivatives, projections, LQ
sweeps, regulator design, line search) and the second derivatives' share of it; then a summary.

The CasADi copy of the model equations below exists for this benchmark only; it is first checked
against the FMU's derivatives and Jacobians at many random points (the FMU stays the implementation).

    .venv/bin/python benchmarks/bench_pronto_casadi.py [--problem chicane|reference|hairpin|all]
        [--fallback lm] [--tol 1e-8] [--hairpin-speed 10.7] [--dt 0.02] [--percent 100] [--inputs driven|all]
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from harness.exploration import INPUTS, controlled_inputs, hairpin_circuit_path, input_columns, quasi_static_curve
from harness.exploration_studies import (
    CHICANE_Q,
    CHICANE_R,
    REG_Q,
    REG_R,
    TRACK_Q,
    TRACK_R,
    input_weights,
    track_curves,
)
from harness.fmi import ModelExchangeEvaluator
from harness.manoeuvres import chicane
from harness.presets import resolve_car
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.fmi_model import FmiModel
from harness.pronto.projection import ProjectionError, Trajectory, project
from harness.pronto.regulator import RegulatorWeights, lqr_gains
from harness.pronto.search_direction import FALLBACKS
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


# ------------------------------------------------------------- where PRONTO's time goes
class Profile:
    """Wall time spent inside PRONTO's parts during one run, by wrapping them (model methods on the
    instance, the LQ sweeps in harness.pronto.lq, the regulator design and the line search in the solver's
    namespace); restored on exit. 'projections' are counted inside the line search too."""

    PARTS = ("linearize", "weighted_hessians", "projections", "LQ sweeps", "regulator", "line search")

    def __init__(self, model: FmiModel) -> None:
        self.model = model
        self.seconds = dict.fromkeys(self.PARTS, 0.0)
        self.calls = dict.fromkeys(self.PARTS, 0)
        self.fused = 0  # linearizations that went through the second-order entry point
        self._undo: list = []

    def _wrap(self, owner, name: str, part: str, instance: bool = False) -> None:
        fn = getattr(owner, name)

        def timed(*a, **kw):
            if part == "linearize" and self.model._stage_size and self.model._second_order_used:
                self.fused += 1  # through the second-order entry point (FmiModel.linearize's condition)
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                self.seconds[part] += time.perf_counter() - t0
                self.calls[part] += 1
        setattr(owner, name, timed)
        self._undo.append((owner, name, None if instance else fn, instance))

    def __enter__(self) -> "Profile":
        from harness.pronto import lq, solver
        self._wrap(self.model, "linearize", "linearize", instance=True)
        self._wrap(self.model, "weighted_hessians", "weighted_hessians", instance=True)
        self._wrap(self.model, "project", "projections", instance=True)
        self._wrap(self.model, "project_constrained", "projections", instance=True)
        for name in ("backward", "forward", "costate"):
            self._wrap(lq, name, "LQ sweeps")
        self._wrap(solver, "lqr_gains", "regulator")
        self._wrap(solver, "armijo", "line search")
        return self

    def __exit__(self, *exc) -> None:
        for owner, name, fn, instance in reversed(self._undo):
            if instance:
                delattr(owner, name)
            else:
                setattr(owner, name, fn)

    def lines(self, total: float) -> str:
        s = self.seconds
        rest = total - (s["linearize"] + s["weighted_hessians"] + s["LQ sweeps"] + s["regulator"] + s["line search"])
        parts = [f"{k} {v:.3f} s ({100 * v / total:.1f} %, {self.calls[k]} calls)" for k, v in s.items()]
        return "; ".join(parts) + f"; rest (Python, cost, other projections) {rest:.3f} s ({100 * rest / total:.1f} %)"


def second_derivative_seconds(model: FmiModel, h, traj: Trajectory, prof: Profile,
                              reps: int = 3) -> tuple[float, float, float, str]:
    """The time PRONTO's run spent on second derivatives. Where FmiModel linearizes through the FMU's
    second-order entry point (keeping f'' for weighted_hessians), a linearization includes them: its extra
    time over the first-order kernel's, measured here at the final trajectory (best of reps), is counted
    for every linearization of the run that went through that entry point, plus the time inside
    weighted_hessians. The first-order kernel takes the FMU's vector entry point where it has one (all
    columns of a stage in one or two calls: the cheapest first derivatives the FMU offers), so the extra
    is what the second derivatives add, not what a slower first-order path would cost. Second figure: the
    same against a first-order kernel of one fmi2GetDirectionalDerivative per column (any ME FMU's path).
    Third figure: the linearizations' extra alone (what the share would be with a free contraction)."""
    n = len(h)
    t_wh = prof.seconds["weighted_hessians"]
    if not model._stage_size:
        return t_wh, t_wh, 0.0, "inside weighted_hessians"

    def best(fn) -> float:
        out = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
        return min(out)
    X, U = traj.X[:n], traj.U
    t_fused = best(lambda: model.linearize(h, X, U))
    size, model._stage_size = model._stage_size, 0
    vdd = model._ctx.get_vector_dir_der
    try:
        t_plain = best(lambda: model.linearize(h, X, U))
        model._ctx.get_vector_dir_der = None       # as for an FMU without the vector entry point
        t_columns = best(lambda: model.linearize(h, X, U))
    finally:
        model._stage_size = size
        model._ctx.get_vector_dir_der = vdd
    extra = max(0.0, t_fused - t_plain)
    extra_columns = max(0.0, t_fused - t_columns)
    # (the second figure: against a first-order kernel of fmi2GetDirectionalDerivative column by column)
    return t_wh + prof.fused * extra, t_wh + prof.fused * extra_columns, prof.fused * extra, (
        f"weighted_hessians {t_wh:.3f} s in {prof.calls['weighted_hessians']} calls + {prof.fused} second-order "
        f"linearizations x {1e3 * extra:.1f} ms, the second-order linearization's {1e3 * t_fused:.1f} ms less the "
        f"first-order kernel's {1e3 * t_plain:.1f} ms; against column-by-column fmi2GetDirectionalDerivative "
        f"({1e3 * t_columns:.1f} ms a linearization) x {1e3 * extra_columns:.1f} ms")


# ------------------------------------------------------------- the problems
PROBLEMS = ("chicane", "reference", "hairpin")
HAIRPIN_SPEED = 10.7     # m/s: desired peak a_lat 11.45 m/s^2, ~1.04 x the LT-CAR fold's (docs/pronto.md)
HAIRPIN_START = 30.0     # m: the tire-limit benchmark's start station


def build_problem(which: str, args):
    """(car, names, curve, Q, R, description) of one problem."""
    if which == "reference":
        from harness.crosscheck import REFERENCE_DIR, read_case
        from harness.exploration import reference_curve
        case = read_case(REFERENCE_DIR / f"chicane_{args.percent:03d}")
        car = resolve_car(args.car or case.thresholds.car)
        names = controlled_inputs(car.driven_axle, args.inputs or "all")
        curve = reference_curve(case)
        return car, names, curve, CHICANE_Q, input_weights(CHICANE_R, names, car.driven_axle), \
            f"{case.name} reference trace, car {car.name}"
    car = resolve_car(args.car or "sports")
    names = controlled_inputs(car.driven_axle, args.inputs or "driven")
    if which == "chicane":
        man = chicane(args.percent)
        with QuasiStaticSolver(car) as qs, QuasiStaticSolver(car, variant="lt2_car") as lt2:
            curve = quasi_static_curve(man.name, man.path, man.speed, man.s_start, man.s_stop, args.dt, qs, lt2)
        return car, names, curve, CHICANE_Q, input_weights(CHICANE_R, names, car.driven_axle), \
            f"{man.name} quasi-static curve, {int(curve.lt2_fallback.sum())} points beyond the fold (LT2-CAR)"
    path = hairpin_circuit_path()
    v = args.hairpin_speed
    curve = track_curves(car, path, [v], args.hairpin_dt, HAIRPIN_START)[0]
    with QuasiStaticSolver(car, variant="lt_car") as qs:
        fold = qs.fold_a_lat(v)
    peak = float(np.abs(curve.extra["a_lat"]).max())
    return car, names, curve, TRACK_Q, input_weights(TRACK_R, names, car.driven_axle), \
        (f"hairpin circuit lap ({path.length:.0f} m) at {v:g} m/s, LT2-CAR quasi-static curve, desired peak a_lat "
         f"{peak:.2f} m/s^2 = {peak / fold:.3f} x the LT-CAR fold's {fold:.2f}, car {car.name}")


def run_problem(which: str, args) -> dict:
    car, names, curve, Qc, R, what = build_problem(which, args)
    f_full = casadi_dynamics(car.parameters)
    ef, ej = check_against_fmu(f_full, car.parameters)
    print(f"[{which}] CasADi model vs FMU at 2000 random points: max relative error f {ef:.2e}, Jacobian {ej:.2e}")
    if ef > 1e-10 or ej > 1e-8:
        raise SystemExit("the CasADi copy does not match the FMU: stopping")
    f = restricted(f_full, names)
    reg = RegulatorWeights(REG_Q, input_weights(REG_R, names, car.driven_axle)).validated(6, len(names))
    ud = curve.ud[:, input_columns(names)]
    cost = LeastSquaresCost(curve.t, curve.xd, ud, Qc, R, Qc)
    model = FmiModel(parameters=car.parameters, inputs=names)
    exact = model._ctx.get_second_dir_der is not None
    n = len(cost.h)
    print(f"[{which}] problem: {what}, {n + 1} grid points, dt {cost.h[0]:.4g} s, T {curve.t[-1]:.2f} s; inputs "
          f"{', '.join(names)} ({', '.join(k for k in INPUTS if k not in names) or 'none'} held at 0); "
          f"R diag {np.diag(R).tolist()}; second derivatives {'exact (FMU)' if exact else 'differences'}")
    # the shared initial trajectory: xi_0 = P(xi_d)
    desired = Trajectory(curve.xd, ud[:-1])
    # (at the tire limit the stiff regulator spins the car: its Q scaled down as PRONTO's first projection does)
    opts = ProntoOptions(tol=args.tol, max_iter=args.max_iter, fallback=args.fallback, trial_feedback=args.trial_feedback)
    _, Fz = model.linearize(cost.h, desired.X[:-1], desired.U)
    for scale in opts.initial_regulator_scales:
        try:
            xi0 = project(model, cost.h, curve.x0, desired,
                          lqr_gains(Fz, cost.h, RegulatorWeights(scale * reg.Q, reg.R, scale * reg.P1)))
            break
        except ProjectionError:
            if scale == opts.initial_regulator_scales[-1]:
                raise
    print(f"[{which}] xi_0 = P(xi_d) with the regulator's Q x {scale:g}")
    g_init = cost.value(xi0.X, xi0.U)
    with Profile(model) as prof:
        t0 = time.perf_counter()
        res = pronto(model, cost, curve.x0, xi0, reg, opts)
        t_pronto = time.perf_counter() - t0
    d2_seconds, d2_columns, d2_linearizations, d2_how = second_derivative_seconds(model, cost.h, res.traj, prof)
    u_lo, u_hi = model.bounds[0][6:], model.bounds[1][6:]
    Xi, Ui, J_ipopt, t_build, t_ipopt, it_ipopt, status = solve_ipopt(f, cost, curve.x0, xi0, args.tol, u_lo, u_hi)
    # IPOPT's optimum evaluated with the same discrete cost and checked against the FMU's RK4 map
    g_ipopt = cost.value(Xi, Ui)
    defect = float(np.abs(model.step_all(cost.h, Xi[:-1], Ui) - Xi[1:]).max())
    # (log[k + 1].cost is the cost after iteration k, reached after the seconds of records 0..k)
    elapsed = np.cumsum([r.seconds for r in res.log])
    within = [k for k in range(len(res.log) - 1) if res.log[k + 1].cost <= 1.01 * g_ipopt]
    t_within = float(elapsed[within[0]]) if within else float("nan")
    kinds = {}
    for r in res.log:
        if r.step > 0:
            kinds[r.direction] = kinds.get(r.direction, 0) + 1
    active = int(np.sum((Ui <= u_lo + 1e-9) | (Ui >= u_hi - 1e-9)))
    print(f"[{which}] initial cost g(xi_0) {g_init:.10g}")
    print(f"[{which}] PRONTO  cost {res.cost:.10g}  iterations {res.iterations}  {res.status}  wall {t_pronto:.3f} s "
          f"(fallback {args.fallback}; -Dg.zeta last {-res.log[-1].dg_zeta:.2e}; full steps "
          f"{sum(r.step == 1.0 for r in res.log)}; directions {kinds})")
    print(f"[{which}] IPOPT   cost {g_ipopt:.10g}  iterations {it_ipopt}  {status}  wall {t_ipopt:.3f} s solve "
          f"+ {t_build:.3f} s build  (its objective {J_ipopt:.10g}; FMU RK4 defect of its optimum {defect:.2e}; "
          f"{active} input bounds active)")
    print(f"[{which}] PRONTO time by part: {prof.lines(t_pronto)}")
    print(f"[{which}] PRONTO within 1 % of IPOPT's cost after {within[0] + 1 if within else '-'} iterations, "
          f"{t_within:.3f} s")
    print(f"[{which}] log: " + str([(r.iteration, f"{r.cost:.6g}", f"{r.dg_zeta:.2e}", round(r.step, 3), r.direction)
                                     for r in res.log]))
    model.close()
    share, share_columns = d2_seconds / t_pronto, d2_columns / t_pronto
    row = {"problem": which, "t_pronto": t_pronto, "t_ipopt": t_ipopt, "t_build": t_build, "it_pronto": res.iterations,
           "it_ipopt": it_ipopt, "cost_pronto": res.cost, "cost_ipopt": g_ipopt, "share": share,
           "share_columns": share_columns,
           "converged": res.converged, "ipopt_status": status}
    print(f"[{which}] RESULT wall PRONTO {t_pronto:.2f} s / IPOPT {t_ipopt:.2f} s (+{t_build:.2f} s build): "
          f"IPOPT/PRONTO {t_ipopt / t_pronto:.2f}x; iterations PRONTO {res.iterations} / IPOPT {it_ipopt}; "
          f"cost ratio PRONTO/IPOPT {res.cost / g_ipopt:.6f}; second derivatives {100 * share:.1f} % of "
          f"PRONTO's time ({d2_seconds:.3f} s: {d2_how}); against the column-by-column first-order kernel "
          f"{100 * share_columns:.1f} %; the second-order linearizations' extra alone (weighted_hessians not "
          f"counted) {100 * d2_linearizations / t_pronto:.1f} %", flush=True)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", choices=PROBLEMS + ("all",), default="all",
                    help="chicane: the quasi-static curve of the chicane path and speed profile (sports car, inputs "
                         "driven); reference: the explore study's chicane reference trace (its car, all inputs, the "
                         "reference's 50 Hz grid); hairpin: a lap of the hairpin circuit at --hairpin-speed (LT2-CAR "
                         "quasi-static curve, the track study's weights); all: the three, one run each")
    ap.add_argument("--car", default=None, help="default: sports (chicane, hairpin), the reference's car (reference)")
    ap.add_argument("--percent", type=int, default=100)
    ap.add_argument("--dt", type=float, default=0.02, help="grid step of the chicane quasi-static curve [s]")
    ap.add_argument("--hairpin-speed", type=float, default=HAIRPIN_SPEED, help="constant speed of the hairpin lap [m/s]")
    ap.add_argument("--hairpin-dt", type=float, default=0.05, help="grid step of the hairpin lap [s]")
    ap.add_argument("--inputs", choices=("driven", "all"), default=None,
                    help="default: driven (chicane, hairpin), all (reference)")
    ap.add_argument("--fallback", choices=FALLBACKS, default="lm",
                    help="PRONTO where the second-order LQ problem is not positive definite (default lm: the "
                         "fastest on the chicane and the lowest cost on the hairpin lap in trials of best, lm, "
                         "lm-best; docs/pronto.md)")
    ap.add_argument("--tol", type=float, default=1e-8, help="PRONTO: -Dg.zeta tolerance; IPOPT: its tol")
    ap.add_argument("--max-iter", type=int, default=100, help="PRONTO's iteration limit")
    ap.add_argument("--trial-feedback", choices=("lq", "regulator"), default="lq",
                    help="PRONTO: the feedback projecting the Newton / LM trial curves (ProntoOptions.trial_feedback)")
    args = ap.parse_args(argv)
    rows = [run_problem(p, args) for p in (PROBLEMS if args.problem == "all" else (args.problem,))]
    print("summary (wall PRONTO / IPOPT solve, IPOPT/PRONTO, iterations PRONTO / IPOPT, cost ratio PRONTO/IPOPT, "
          "second-derivative share of PRONTO's time against the first-order kernel through the vector entry point, "
          "and against one through fmi2GetDirectionalDerivative column by column):")
    for r in rows:
        print(f"  {r['problem']:9s} {r['t_pronto']:7.2f} s / {r['t_ipopt']:7.2f} s  {r['t_ipopt'] / r['t_pronto']:5.2f}x  "
              f"it {r['it_pronto']:3d} / {r['it_ipopt']:3d}  cost ratio {r['cost_pronto'] / r['cost_ipopt']:.6f}  "
              f"d2 {100 * r['share']:4.1f} % ({100 * r['share_columns']:4.1f} %)  "
              f"{'converged' if r['converged'] else 'NOT converged'} / {r['ipopt_status']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
