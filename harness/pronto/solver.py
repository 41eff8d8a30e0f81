"""Algorithm 2, the projection operator Newton method:
for i = 0, 1, ...: design K about xi_i; zeta_i = argmin Dg.zeta + 1/2 D2g(zeta, zeta);
gamma_i by Armijo backtracking; xi_{i+1} = P(xi_i + gamma_i zeta_i); stop when -Dg.zeta < tol.
The trial curves of the exact Newton and Levenberg-Marquardt steps are projected with the LQ problem's own
feedback by default (ProntoOptions.trial_feedback; K is used for the second-order model's costate).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from .barrier import BarrierCost, ConstraintSet
from .cost import LeastSquaresCost
from .line_search import armijo
from .model import DiscreteModel, ModelEvaluationError
from .projection import ProjectionError, Trajectory, dynamics_residual, project
from .regulator import RegulatorWeights, lqr_gains
from .search_direction import (
    FALLBACKS,
    FIRST_ORDER,
    REGULARIZE,
    SECOND_ORDER,
    SearchDirection,
    optimality_residual,
    search_direction,
)
from .steihaug import TRUST_REGION, TrOptions, TrState, tr_step
from .trust_region import REGULARIZED, LmOptions, LmState, lm_step

TRIAL_FEEDBACKS = ("lq", "regulator")


@dataclass
class ProntoOptions:
    tol: float = 1e-8               # stop when -Dg(xi).zeta < tol
    max_iter: int = 50
    direction: str = SECOND_ORDER   # or FIRST_ORDER to never use the dynamics' second derivatives
    armijo_c: float = 0.4
    armijo_beta: float = 0.7
    max_backtracks: int = 30
    hessian_central: bool = False   # central (else forward) differences of exact first derivatives
    hessian_rel_step: float | None = None  # relative difference step (default 1e-5 central, 1e-7 forward)
    # where the second-order LQ problem is not positive definite (search_direction.py): "best" (the
    # stagewise-modified Newton and the first-order direction, whichever step ends lower), "first-order",
    # "stagewise", "shift", "lm" (Levenberg-Marquardt, trust_region.py), "lm-best" (LM or first-order,
    # whichever ends lower), "tr" (trust region by truncated conjugate gradients, steihaug.py) or "tr-best"
    fallback: str = "best"
    shift_min: float = 1e-4
    shift_max: float = 1e6
    # the initial curve is projected with the regulator's Q scaled by the first of these factors whose
    # projection stays in the model's domain (a curve beyond the tire limit tracked stiffly can spin the
    # car); the iterations then design K about the current trajectory with the regulator as given
    initial_regulator_scales: tuple[float, ...] = (1.0, 0.1, 0.01, 0.001)
    # True: the iterations too design K with Q and P1 scaled by the factor the initial projection needed
    # (the first of initial_regulator_scales that worked); False: with the regulator as given
    regulator_from_initial: bool = False
    # with constraints: the initial curve's projection must also be strictly feasible, every barrier constraint's
    # scaled value c_j / s_j above initial_margin (else the next, softer, scale; if none is, the first inside
    # the model's domain). On by default: a start at a constraint (e.g. steering at its limit in a hairpin)
    # cuts the first steps short by the fraction to the boundary; measured at the tire limit (docs/pronto.md)
    # it turns the starts without continuation from the iteration cap into converged runs and leaves the
    # continuation steps as they were
    initial_feasible: bool = True
    initial_margin: float = 0.1
    # the feedback that projects the trial curves xi + gamma zeta of the exact Newton and Levenberg-Marquardt
    # steps: "lq" (default), the search direction's own LQ feedback G (its Riccati solution: v = -G z - g), so
    # that the trial trajectory answers a state deviation as the second-order model's optimal policy does
    # (the forward pass of differential dynamic programming); "regulator": K, the regulator designed about
    # xi_i (also for the other directions: first-order, stagewise, shifted, trust-region). Any K gives the
    # same Dg.zeta (a tangent zeta is a fixed point of DP), so the Armijo condition and the descent argument
    # hold for both; measured at the tire limit (docs/pronto.md)
    trial_feedback: str = "lq"
    # fallback="lm" (trust_region.py)
    lm: LmOptions = field(default_factory=LmOptions)
    # fallback="tr" (steihaug.py)
    tr: TrOptions = field(default_factory=TrOptions)
    # constraints (barrier.py): a ConstraintSet, or a function of the model giving one (e.g.
    # barrier.vehicle_constraints); None: unconstrained. The barrier parameter eps starts at barrier_eps0
    # and, whenever -Dg.zeta < barrier_kappa eps, becomes max(barrier_eps_min, min(barrier_shrink eps,
    # eps^1.5)) (the monotone rule of IPOPT); convergence needs eps = barrier_eps_min.
    constraints: object = None
    barrier_eps0: float = 1e-4
    barrier_eps_min: float = 1e-9
    barrier_shrink: float = 0.1
    barrier_kappa: float = 10.0
    barrier_delta: float = 1e-2

    def __post_init__(self) -> None:
        if self.direction not in (SECOND_ORDER, FIRST_ORDER):
            raise ValueError(f"direction must be {SECOND_ORDER!r} or {FIRST_ORDER!r}")
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {FALLBACKS}")
        if not self.initial_regulator_scales or not all(s > 0 for s in self.initial_regulator_scales):
            raise ValueError("initial_regulator_scales must be positive factors")
        if not (self.tol > 0 and self.max_iter >= 0 and 0 < self.armijo_c < 1 and 0 < self.armijo_beta < 1):
            raise ValueError("invalid PRONTO options")
        if self.trial_feedback not in TRIAL_FEEDBACKS:
            raise ValueError(f"trial_feedback must be one of {TRIAL_FEEDBACKS}, got {self.trial_feedback!r}")
        if not self.initial_margin >= 0:
            raise ValueError("initial_margin must be >= 0")
        if not (0 < self.barrier_eps_min <= self.barrier_eps0 and 0 < self.barrier_shrink < 1
                and self.barrier_kappa > 0 and self.barrier_delta > 0):
            raise ValueError("invalid barrier options: need 0 < eps_min <= eps0, 0 < shrink < 1, kappa, delta > 0")


@dataclass
class IterationRecord:
    iteration: int
    cost: float        # g(xi_i)
    dg_zeta: float     # Dg(xi_i).zeta_i
    step: float        # gamma_i (0 for the last, converged record)
    direction: str
    backtracks: int
    seconds: float
    note: str = ""
    shift: float = 0.0  # inertia correction delta of the direction (fallback="shift")


@dataclass
class ProntoResult:
    traj: Trajectory
    cost: float
    converged: bool
    iterations: int
    log: list[IterationRecord] = field(default_factory=list)
    K: np.ndarray | None = None
    status: str = ""
    optimality: float = float("nan")
    residual: float = float("nan")
    least_squares_cost: float = float("nan")   # h at the result (cost: g with the barrier term, if any)
    barrier_eps: float = 0.0                    # the final barrier parameter (0: unconstrained)
    constraint_margins: dict = field(default_factory=dict)  # smallest raw value of each constraint

    def log_rows(self) -> list[dict]:
        return [asdict(r) for r in self.log]


def pronto(model: DiscreteModel, cost: LeastSquaresCost, x0, initial: Trajectory,
           regulator: RegulatorWeights, options: ProntoOptions | None = None,
           callback: Callable[[IterationRecord], None] | None = None) -> ProntoResult:
    """Minimizes g(xi) = h(P(xi)) from `initial` (a curve: it is projected first, xi_0 = P(initial))."""
    opt = options or ProntoOptions()
    cost.check_model(model.nx, model.nu)
    h, n = cost.h, len(cost.h)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (model.nx,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be {model.nx} finite numbers")
    if initial.X.shape != (n + 1, model.nx) or initial.U.shape[0] not in (n, n + 1) or initial.U.shape[1] != model.nu:
        raise ValueError(f"initial curve shapes {initial.X.shape}, {initial.U.shape} do not match the grid of "
                         f"{n + 1} points and the model's {model.nx} states, {model.nu} inputs")
    if not (np.all(np.isfinite(initial.X)) and np.all(np.isfinite(initial.U))):
        raise ValueError("the initial curve contains NaN or inf")
    curve = Trajectory(np.asarray(initial.X, float), np.asarray(initial.U[:n], float))
    regulator = regulator.validated(model.nx, model.nu)
    cs = opt.constraints(model) if callable(opt.constraints) else opt.constraints
    if cs is not None:
        if not isinstance(cs, ConstraintSet) or (cs.nx, cs.nu) != (model.nx, model.nu):
            raise ValueError("constraints must be a barrier.ConstraintSet for the model's states and inputs")
        base_cost = cost
        eps = opt.barrier_eps0
        cost = BarrierCost(base_cost, cs, eps, opt.barrier_delta)

    # xi_0 = P(initial), K designed about the initial curve
    _, Fz = model.linearize(h, curve.X[:n], curve.U)
    first_note = ""
    init_scale = 1.0
    in_domain = None          # (scale, trajectory, note) of the first projection inside the model's domain
    why = "left the model's domain"
    for j, scale in enumerate(opt.initial_regulator_scales):
        try:
            traj = project(model, h, x0, curve,
                           lqr_gains(Fz, h, RegulatorWeights(scale * regulator.Q, regulator.R, scale * regulator.P1)),
                           cs)
        except ProjectionError as exc:
            if j == len(opt.initial_regulator_scales) - 1 and in_domain is None:
                raise ProjectionError(f"projecting the initial curve: {exc}") from exc
            continue
        note = "" if j == 0 else (f"initial curve projected with the regulator's Q scaled by {scale:g} "
                                  f"(stiffer projections {why})")
        if in_domain is None:
            in_domain = (scale, traj, note)
        if opt.initial_feasible and cs is not None and not (cost.feasible(traj.X, traj.U)
                                                            and cost.margin(traj.X, traj.U) > opt.initial_margin):
            why = "left the model's domain or the constraints" + (f" (margin {opt.initial_margin:g})"
                                                                    if opt.initial_margin > 0 else "")
            continue          # initial_feasible: a softer regulator whose projection is strictly feasible
        in_domain = (scale, traj, note)
        break
    init_scale, traj, first_note = in_domain
    if opt.initial_feasible and cs is not None and not cost.feasible(traj.X, traj.U):
        first_note = (first_note + "; " if first_note else "") + \
            "no initial projection strictly feasible: the first inside the model's domain"
    g = cost.value(traj.X, traj.U)
    log: list[IterationRecord] = []
    status, converged, K = "maximum iterations", False, None
    shift = 0.0
    lm_state = LmState()
    tr_state = TrState()
    eps_note = ""
    prev_measure = np.inf
    reg_scale = init_scale if opt.regulator_from_initial else 1.0
    model.expect_second_derivatives()      # each iteration's linearization is followed by weighted_hessians
    for i in range(opt.max_iter + 1):
        t0 = time.perf_counter()
        if cs is not None and cost.delta > 0 and cost.feasible(traj.X, traj.U):
            cost.delta = 0.0                       # inside: the exact log barrier from now on
            g = cost.value(traj.X, traj.U)
        try:
            _, Fz = model.linearize(h, traj.X[:n], traj.U)
            reg_i = regulator if reg_scale == 1.0 else RegulatorWeights(reg_scale * regulator.Q, regulator.R,
                                                                         reg_scale * regulator.P1)
            K = lqr_gains(Fz, h, reg_i)                           # design K defining P about xi_i
            d = search_direction(model, cost, traj, Fz, K, kind=opt.direction, rel_step=opt.hessian_rel_step,
                                 central=opt.hessian_central, fallback=opt.fallback, shift_prev=shift,
                                 shift_min=opt.shift_min, shift_max=opt.shift_max)
        except ModelEvaluationError as exc:   # derivatives at the current trajectory refused by the model
            status = f"model evaluation failed: {exc}"
            break
        shift = d.shift or shift   # IPOPT keeps the last nonzero delta
        # the barrier problem's optimality measure: -Dg.zeta (for a Levenberg-Marquardt iteration, whose
        # direction comes later, that of the previous step)
        measure = -d.dg if d.kind != REGULARIZE else prev_measure
        if cs is not None and eps > opt.barrier_eps_min and measure < max(opt.tol, opt.barrier_kappa * eps):
            # the barrier problem is solved to ~eps: decrease eps and recompute the direction
            eps = max(opt.barrier_eps_min, min(opt.barrier_shrink * eps, eps ** 1.5))
            if eps <= opt.barrier_eps_min * (1 + 1e-9):
                eps = opt.barrier_eps_min
            cost.eps = eps
            g = cost.value(traj.X, traj.U)
            eps_note = f"barrier parameter decreased to {eps:.3g}"
            try:
                d = search_direction(model, cost, traj, Fz, K, kind=opt.direction, rel_step=opt.hessian_rel_step,
                                     central=opt.hessian_central, fallback=opt.fallback, shift_prev=shift,
                                     shift_min=opt.shift_min, shift_max=opt.shift_max)
            except ModelEvaluationError as exc:
                status = f"model evaluation failed: {exc}"
                break
        if -d.dg < opt.tol and (cs is None or eps <= opt.barrier_eps_min):
            rec = IterationRecord(i, g, d.dg, 0.0, d.kind, 0, time.perf_counter() - t0, d.note, d.shift)
            log.append(rec)
            if callback:
                callback(rec)
            converged, status = True, "converged"
            break
        if i == opt.max_iter:
            dg, note = d.dg, d.note
            if d.kind == REGULARIZE:   # its Levenberg-Marquardt direction would come later: none at the cap
                dg, note = -measure, (note + "; Dg.zeta of the previous step (no Levenberg-Marquardt direction "
                                              "is computed at the iteration cap)").strip("; ")
            if eps_note:
                note = "; ".join(x for x in (eps_note, note.strip("; ")) if x)
            log.append(IterationRecord(i, g, dg, 0.0, d.kind, 0, time.perf_counter() - t0, note, d.shift))
            break
        if d.kind == REGULARIZE:
            ls = None
        else:
            Kt = d.feedback if opt.trial_feedback == "lq" and d.feedback is not None else K
            ls = armijo(model, cost, x0, traj, g, d.zeta, d.dg, Kt, c=opt.armijo_c, beta=opt.armijo_beta,
                        max_backtracks=opt.max_backtracks, constraints=cs)
        if d.blocks is not None and (ls is None or ls.traj is None):
            # fallback="lm": the model is indefinite (or the Newton step found no decrease): Levenberg-Marquardt
            W2, PN, q, r = d.blocks
            if opt.fallback in ("tr", "tr-best"):
                st = tr_step(model, cost, x0, traj, g, Fz, K, W2, PN, q, r, tr_state, opt.tr, cs)
                kind = TRUST_REGION
            else:
                st = lm_step(model, cost, x0, traj, g, Fz, K, W2, PN, q, r, lm_state, opt.lm, cs, opt.trial_feedback)
                kind = REGULARIZED
            if st is not None:
                d = SearchDirection(st.zeta, st.dg, st.d2g, kind, (d.note + "; " + st.note).strip("; "), st.lam)
                ls = st.result
                if opt.fallback in ("lm-best", "tr-best"):       # the first-order direction too, keep the lower
                    d0 = search_direction(model, cost, traj, Fz, K, kind=FIRST_ORDER)
                    ls0 = armijo(model, cost, x0, traj, g, d0.zeta, d0.dg, K, c=opt.armijo_c, beta=opt.armijo_beta,
                                 max_backtracks=opt.max_backtracks, constraints=cs)
                    if ls0.traj is not None and ls0.cost < ls.cost:
                        d = SearchDirection(d0.zeta, d0.dg, d0.d2g, FIRST_ORDER,
                                            d.note + f"; first-order chosen over the LM step (cost {ls.cost:.6g})")
                        ls = ls0
                    else:
                        d.note += f"; chosen over the first-order direction (cost {ls0.cost:.6g})"
            else:                                         # no lambda worked: the first-order direction
                d0 = search_direction(model, cost, traj, Fz, K, kind=FIRST_ORDER)
                d = SearchDirection(d0.zeta, d0.dg, d0.d2g, FIRST_ORDER,
                                    (d.note + ("; no trust-region step: first-order direction" if kind == TRUST_REGION
                                               else "; no Levenberg-Marquardt step up to lambda "
                                               f"{opt.lm.lam_max:g}: first-order direction")).strip("; "))
                ls = armijo(model, cost, x0, traj, g, d.zeta, d.dg, K, c=opt.armijo_c, beta=opt.armijo_beta,
                            max_backtracks=opt.max_backtracks, constraints=cs)
        for alt in d.alternatives:          # fallback="best": keep the direction whose step ends lower
            ls_alt = armijo(model, cost, x0, traj, g, alt.zeta, alt.dg, K, c=opt.armijo_c, beta=opt.armijo_beta,
                            max_backtracks=opt.max_backtracks, constraints=cs)
            if ls_alt.traj is not None and (ls.traj is None or ls_alt.cost < ls.cost):
                d = SearchDirection(alt.zeta, alt.dg, alt.d2g, alt.kind,
                                    alt.note + f"; chosen over the {d.kind} direction (cost {ls.cost:.6g})", alt.shift)
                ls = ls_alt
            else:
                d = SearchDirection(d.zeta, d.dg, d.d2g, d.kind,
                                    d.note + f"; chosen over the {alt.kind} direction (cost {ls_alt.cost:.6g})",
                                    d.shift)
        note = d.note + (f"; {ls.failures} trial projection(s) left the model's domain" if ls.failures else "")
        if i == 0 and first_note:
            note = first_note + "; " + note
        if eps_note:
            note, eps_note = "; ".join(x for x in (eps_note, note.strip("; ")) if x), ""
        rec = IterationRecord(i, g, d.dg, ls.gamma, d.kind, ls.backtracks, time.perf_counter() - t0,
                              note.strip("; "), d.shift)
        log.append(rec)
        if callback:
            callback(rec)
        if ls.traj is None:
            status = "line search failed"
            break
        traj, g = ls.traj, ls.cost
        prev_measure = -d.dg
    res = ProntoResult(traj, g, converged, len([r for r in log if r.step > 0]), log, K, status)
    if cs is not None:
        res.least_squares_cost = base_cost.value(traj.X, traj.U)
        res.barrier_eps = eps
        res.constraint_margins = cs.violations(traj.X, traj.U)
        cost = base_cost
    else:
        res.least_squares_cost = g
    try:
        _, Fz = model.linearize(h, traj.X[:n], traj.U)
        res.optimality = optimality_residual(cost, traj, Fz)
        res.residual = dynamics_residual(model, h, traj)
    except (ProjectionError, ModelEvaluationError):
        pass
    return res
