"""One case of a closed-loop calibration: the FMU driven by the case's driver (harness.driver, with the slip
mapping and steering servo of harness.cosim.DriverController, as `harness validate` runs closed loop)
along the case's path and speed profile, and the sensitivities of that closed-loop system with respect
to the calibrated parameters.

The plant is the FMU's Model Exchange right-hand side, classical RK4 with `substeps` steps per
communication interval (harness.pronto.FmiModel, the C kernels). What the controller does at each
communication point t_k is what CoSimulator.closed_loop does with the FMU's Co-Simulation interface:

    measured   x_k and the axle loads g(x_k, u_{k-1}) (after fmi2DoStep the FMU's inputs are still u_{k-1})
    controller u_k = (delta_k, kappa_front_k, kappa_rear_k) and the steering rate r_k (the servo),
               delta_k = delta_{k-1} + r_{k-1} h (the servo integrates its rate over the interval)
    plant      x_{k+1} = Phi(x_k, delta_k, r_k, kappa_k; p): delta ramps at r_k over the interval
               (fmi2SetRealInputDerivatives), kappa held; here each RK4 step holds delta at its
               value at the step's midpoint (a second-order hold of the ramp: the model differs from the
               FMU's own closed-loop Co-Simulation by that hold and the RK4 truncation error)
    recorded   x_k and g(x_k, u_k) (the inputs of t_k set, as the Co-Simulation master reads them)

Augmented state at t_k (before the controller's call): the FMU's states and the controller's memory,

    xi_k = (x_k, delta_{k-1}, r_{k-1}, kappa_front_{k-1}, kappa_rear_{k-1}, psi_{k-1}, a_{k-1})

(the previous inputs and servo rate, the previous heading of the driver's yaw-rate estimate, the
previous acceleration demand of its jerk limit). The path projection's station seed is memory too, but
only selects the branch of the projection, it carries no derivative.

Forward sensitivities Xi_k = d xi_k / dp, Xi_0 = 0 (the start is measured):

    d loads_k  = G_x(x_k, u_{k-1}) Xi_x + G_u(x_k, u_{k-1}) dXi_u{k-1} + G_p
    d v_k      = L_w d w_k + L_p          v = (delta, r, kappa_front, kappa_rear, a) the controller's outputs,
                                          w = (x_k, loads_k, psi_{k-1}, a_{k-1}, delta_{k-1}, r_{k-1}) its inputs
    d x_{k+1}  = Phi_x Xi_x + Phi_delta d delta_k + Phi_r d r_k + Phi_kappa d kappa_k + Phi_p

- Phi_x, Phi_delta, Phi_r, Phi_kappa: products of the one-step Jacobians [F_x | F_u] of the RK4 steps in the
  interval (FmiModel.linearize: fmi2GetDirectionalDerivative through the RK4 stages, exact for the map),
  Phi_r through the ramp's value at each step's midpoint;
- Phi_p: the RK4 increments of instances with one parameter perturbed (FmiModel.increment_all, forward or
  central differences as in harness.calibration.sensitivity: FMI 2.0 has no derivative in parameters),
  propagated through the same products;
- G_x, G_u: fmi2GetDirectionalDerivative of the outputs (FmiModel.output_jacobian), G_p central differences;
- L_w, L_p: central differences of the controller's law at one step (the driver is a cheap function; its
  memory restored before each evaluation), never differences of whole simulations. L_p is non-zero for
  the parameters the controller itself uses (the slip mapping's m and longitudinal tire slopes, the
  wheelbase of a case driven along its own trajectory); the rate limits, clips and the jerk limit are
  piecewise linear, their differences are exact away from the kinks.

With `sensitivity_substeps` fewer than `substeps` the one-step Jacobians are those of a coarser RK4 map
along the same fine trajectory (as in the open loop): the residuals, hence the optimum, are unchanged.

Path error: the station-following lateral offset of the model's rear contact point from the reference's
driven path (harness.metrics.lateral_offset_from_path, what the validation reports), fitted to zero; its
derivative in the position by central differences of that function (piecewise linear along a segment).
"""
from __future__ import annotations

import atexit
import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Mapping, Sequence

import numpy as np

from harness.calibration.sensitivity import (
    DIFFERENCES,
    FD_REL_STEP,
    FORWARD_REL_STEP,
    CaseData,
    CaseResponse,
    loaded_fmu,
)
from harness.fmi import INPUT_NAMES, STATE_NAMES, FmuError, LoadedFmu

PATH_ERROR = "path_error"
LOADS = ("load_front", "load_rear")
NX = len(STATE_NAMES)
PSI = STATE_NAMES.index("psi")
IX, IY = STATE_NAMES.index("x"), STATE_NAMES.index("y")
# augmented state: the FMU's states, then the controller's memory
XI_DELTA, XI_RATE, XI_KF, XI_KR, XI_PSI, XI_A = range(NX, NX + 6)
NXI = NX + 6
# controller inputs w = (x, loads, psi_prev, a_prev, delta_prev, rate_prev) and outputs v
W_LOADS = slice(NX, NX + 2)
W_PSI, W_A, W_DELTA, W_RATE = NX + 2, NX + 3, NX + 4, NX + 5
NW = NX + 6
V_DELTA, V_RATE, V_KF, V_KR, V_A = range(5)
LAW_REL_STEP = 1e-6      # central differences of the driver's law: relative to max(|w_i|, its scale); forward
                         # differences at ~sqrt(eps) measured up to 5e-6 of the largest sensitivity off against
                         # whole-simulation differences (dlc_080 0-3 s), these < 1e-7
LAW_SCALE = np.array([1.0] * NX + [1000.0, 1000.0] + [1.0] * 4)
PATH_STEP = 1e-6         # m: central differences of the path error in the position (the offset from a vertex
                         # is curved at the scale of the error itself, ~cm: the step is far below it)


@dataclass(frozen=True)
class ClosedLoopCase:
    """What a case needs to be driven closed loop: the reference case (harness.crosscheck.Case, from which
    the manoeuvre, path, speed profile and driver are rebuilt, harness.cosim.controller_for_case) and the
    driven axle of the car (the slip mapping)."""

    case: object
    driven_axle: str
    path_x: np.ndarray      # the reference's driven path (its x, y inside the case's window)
    path_y: np.ndarray

    @classmethod
    def of(cls, case, driven_axle: str) -> "ClosedLoopCase":
        ref = case.reference
        keep = (ref.time >= case.start_time - 1e-9) & (ref.time <= case.stop_time + 1e-9)
        return cls(case, driven_axle, np.asarray(ref["x"][keep], float), np.asarray(ref["y"][keep], float))


def closed_loop_data(case, step: float | None = None, stop: float | None = None) -> CaseData:
    """A reference case as the closed-loop calibration sees it: the reference on the communication grid
    (of `step`, by default the case's StepSize: problem.case_step) from its StartTime (where its driver
    starts) to `stop`, and a zero path error to fit."""
    from harness.calibration.problem import case_data
    data = case_data(case, step, None, stop)
    return CaseData(data.name, data.time, data.inputs, data.x0, {**data.data, PATH_ERROR: np.zeros(len(data.time))},
                    {**data.provenance, "loop": "closed"})


# -- the controller (cached per process: rebuilding the manoeuvre costs more than a simulation)

_CONTROLLERS: dict[tuple, object] = {}
_CONTROLLER_KEYS = ("m", "a", "b", "d_x_front", "c_x_front", "b_x_front", "d_x_rear", "c_x_rear", "b_x_rear")


def controller(spec: ClosedLoopCase, parameters: Mapping[str, float]):
    """harness.cosim.controller_for_case for these car parameters (the validation's closed-loop controller)."""
    from harness.cosim import controller_for_case
    case = spec.case
    key = (str(case.directory), case.name, spec.driven_axle,
           tuple(float(parameters[k]) for k in _CONTROLLER_KEYS if k in parameters))
    ctl = _CONTROLLERS.get(key)
    if ctl is None:
        if len(_CONTROLLERS) > 64:
            _CONTROLLERS.clear()
        ctl = controller_for_case(case, SimpleNamespace(parameters=dict(parameters), driven_axle=spec.driven_axle))
        _CONTROLLERS[key] = ctl
    return ctl


def _same_law(a, b) -> bool:
    return a.mapping == b.mapping and a.driver.gains == b.driver.gains and a.servo == b.servo


def _memory(ctl) -> tuple:
    d = ctl.driver
    return (d.station, d.lateral_offset, d._last, d._last_a, ctl.delta, ctl._t_prev, getattr(ctl, "_rate", 0.0))


def _restore(ctl, mem: tuple) -> None:
    d = ctl.driver
    d.station, d.lateral_offset, d._last, d._last_a, ctl.delta, ctl._t_prev, ctl._rate = mem


def _law(ctl, t: float, w: np.ndarray, mem: tuple) -> np.ndarray:
    """The controller's outputs v at t for inputs w, from the memory `mem` (w's psi_prev, a_prev,
    delta_prev, rate_prev replace the memory's values where the memory has them)."""
    station, offset, last, last_a, _, t_prev, _ = mem
    _restore(ctl, (station, offset, None if last is None else (last[0], float(w[W_PSI])),
                   None if last_a is None else (last_a[0], float(w[W_A])), float(w[W_DELTA]), t_prev,
                   float(w[W_RATE])))
    meas = {n: float(w[i]) for i, n in enumerate(STATE_NAMES)}
    meas["load_front"], meas["load_rear"] = float(w[NX]), float(w[NX + 1])
    delta, kf, kr = ctl(t, meas)
    return np.array([delta, ctl._rate if ctl.servo else 0.0, kf, kr, ctl.driver._last_a[1]])


def _clear_log(ctl) -> None:
    for v in ctl.log.values():
        v.clear()


# -- FMU instances (this module's own pool: other slots than the open loop's)

_POOL: dict[tuple[str, int], object] = {}


def _model(fmu: LoadedFmu, parameters: Mapping[str, float], slot: int = 0):
    from harness.pronto.fmi_model import FmiModel
    key = (str(fmu.path), slot)
    model = _POOL.get(key)
    if model is None:
        model = FmiModel(fmu, parameters, states=STATE_NAMES, inputs=INPUT_NAMES)
        _POOL[key] = model
    elif model.parameters != dict(parameters):
        try:
            model.set_parameters(parameters)
        except FmuError:
            model.parameters = {}
            raise
    return model


def release() -> None:
    for model in _POOL.values():
        model.close()
    _POOL.clear()
    _CONTROLLERS.clear()
    _RUNS.clear()


atexit.register(release)


# -- simulation

@dataclass
class ClosedLoopRun:
    time: np.ndarray
    X: np.ndarray           # (n, nx) states at the communication points
    U: np.ndarray           # (n, 3) inputs set at each point (delta_k, kappa_front_k, kappa_rear_k)
    rate: np.ndarray        # (n,) steering-servo rate over [t_k, t_k+1)
    loads: np.ndarray       # (n, 2) loads the controller measured, g(x_k, u_{k-1})
    memory: list            # the controller's memory before its call at each point
    Xf: np.ndarray          # ((n-1) substeps + 1, nx) the RK4 trajectory
    substeps: int


def ramp_inputs(delta: float, rate: float, kf: float, kr: float, h: float, steps: int) -> np.ndarray:
    """The held inputs of the `steps` RK4 steps of an interval of length h: delta at each step's midpoint."""
    tau = (np.arange(steps) + 0.5) * (h / steps)
    return np.column_stack([delta + rate * tau, np.full(steps, kf), np.full(steps, kr)])


def simulate(model, ctl, time: np.ndarray, x0: np.ndarray, substeps: int) -> ClosedLoopRun:
    """The discrete closed loop over the grid (ModelEvaluationError if the FMU refuses a step)."""
    n = len(time)
    X = np.empty((n, NX))
    U = np.empty((n, 3))
    rate = np.zeros(n)
    loads = np.empty((n, 2))
    Xf = np.empty(((n - 1) * substeps + 1, NX))
    memory = []
    X[0] = x0
    Xf[0] = x0
    u_prev = np.zeros(3)     # the co-simulation starts with zero inputs
    zeros_alpha = np.zeros((substeps, NX))
    zeros_k = np.zeros((substeps, 3, NX))
    meas_names = list(LOADS)
    ctl.reset(float(time[0]), {})
    ctl._rate = 0.0
    for k in range(n):
        t = float(time[k])
        loads[k] = model.outputs(X[k][None, :], u_prev[None, :], meas_names)[0]
        memory.append(_memory(ctl))
        meas = {nm: float(X[k, i]) for i, nm in enumerate(STATE_NAMES)}
        meas["load_front"], meas["load_rear"] = float(loads[k, 0]), float(loads[k, 1])
        U[k] = ctl(t, meas)
        rate[k] = ctl._rate if ctl.servo else 0.0
        u_prev = U[k]
        if k == n - 1:
            break
        h = float(time[k + 1] - time[k])
        hs = np.full(substeps, h / substeps)
        Us = ramp_inputs(U[k, 0], rate[k], U[k, 1], U[k, 2], h, substeps)
        Xs, _ = model.project(hs, X[k], zeros_alpha, Us, zeros_k)
        Xf[k * substeps + 1:(k + 1) * substeps + 1] = Xs[1:]
        X[k + 1] = Xs[-1]
    _clear_log(ctl)
    return ClosedLoopRun(np.asarray(time, float), X, U, rate, loads, memory, Xf, substeps)


def steering_mismatch(fmu: str, parameters: Mapping[str, float], case: CaseData, spec: ClosedLoopCase,
                      substeps: int = 8) -> float:
    """How far the case's driver, driving the car `parameters` closed loop, steers from the trace's recorded
    steering: rms(delta_driver - delta_recorded) / rms(delta_recorded) over the case's samples (inf if the FMU
    refuses the run, nan without any recorded steering). A closed-loop fit assumes the trace was driven by
    that driver; where the driver is a reconstruction (an imported trace: harness.cosim.path_from_reference
    with default or stored gains) and steers otherwise even for the right car, the fit matches the driver's
    tracking, not the car, and its parameters are not the trace's. Measured (docs/calibration.md): 0.006-0.20
    on the MB reference cases with the presets as start cars (their drivers are the traces'), 0.43 on an
    imported FMU trace driven by a steering sine, at its true car."""
    from harness.fmi import ModelEvaluationError
    loaded = loaded_fmu(fmu)
    try:
        run = simulate(_model(loaded, parameters), controller(spec, parameters), case.time, case.x0, substeps)
    except (ModelEvaluationError, FmuError):
        return math.inf
    recorded = case.inputs[:, 0]
    scale = float(np.sqrt(np.mean(recorded ** 2)))
    if scale == 0.0:
        return math.nan
    return float(np.sqrt(np.mean((run.U[:, 0] - recorded) ** 2))) / scale


def path_error(spec: ClosedLoopCase, X: np.ndarray) -> np.ndarray:
    from harness.metrics import lateral_offset_from_path
    return lateral_offset_from_path(spec.path_x, spec.path_y, X[:, IX], X[:, IY], follow=True)


def path_error_gradient(spec: ClosedLoopCase, X: np.ndarray) -> np.ndarray:
    """d path_error / d(x, y) at each point, (n, 2)."""
    from harness.metrics import lateral_offset_from_path
    out = np.empty((len(X), 2))
    for j in range(2):
        plus, minus = X[:, [IX, IY]].copy(), X[:, [IX, IY]].copy()
        plus[:, j] += PATH_STEP
        minus[:, j] -= PATH_STEP
        e_plus = lateral_offset_from_path(spec.path_x, spec.path_y, plus[:, 0], plus[:, 1], follow=True)
        e_minus = lateral_offset_from_path(spec.path_x, spec.path_y, minus[:, 0], minus[:, 1], follow=True)
        out[:, j] = (e_plus - e_minus) / (2 * PATH_STEP)
    return out


# -- the response of one case

_RUNS: dict[tuple, ClosedLoopRun] = {}


def _run_key(loaded: LoadedFmu, parameters: Mapping[str, float], case: CaseData, substeps: int) -> tuple:
    return (str(loaded.path), tuple(sorted((k, float(v)) for k, v in parameters.items())), case.name, substeps,
            case.time.tobytes(), np.asarray(case.x0, float).tobytes())


def respond_closed(fmu: str, parameters: Mapping[str, float], names: Sequence[str], case: CaseData,
                   spec: ClosedLoopCase, signals: Sequence[str], sensitivities: bool = True, substeps: int = 8,
                   sensitivity_substeps: int | None = None, differences: str = "forward") -> CaseResponse:
    """The closed-loop response of one case for one parameter set (a picklable task); a parameter set the
    FMU refuses gives a CaseResponse with `failure` set, never an exception."""
    from harness.fmi import ModelEvaluationError
    if differences not in DIFFERENCES:
        raise ValueError(f"differences must be one of {DIFFERENCES}, got {differences!r}")
    sens_substeps = sensitivity_substeps or substeps
    if substeps < 1 or sens_substeps < 1 or substeps % sens_substeps:
        raise ValueError(f"sensitivity substeps {sens_substeps} must divide the substeps {substeps}")
    loaded = loaded_fmu(fmu)
    signals, names = tuple(signals), tuple(names)
    try:
        return _respond(loaded, dict(parameters), names, case, spec, signals, sensitivities, substeps, sens_substeps,
                        differences == "central")
    except ModelEvaluationError as exc:
        return CaseResponse(case.name, signals, None, None, failure=f"case {case.name} (closed loop): {exc}")
    except FmuError as exc:
        return CaseResponse(case.name, signals, None, None, failure=f"case {case.name} (closed loop): {exc}")


def _signals_of(run: ClosedLoopRun, spec: ClosedLoopCase, model, signals: tuple[str, ...]) -> np.ndarray:
    out_names = [s for s in signals if s not in STATE_NAMES and s != PATH_ERROR]
    Yo = model.outputs(run.X, run.U, out_names) if out_names else None
    cols = []
    for s in signals:
        if s in STATE_NAMES:
            cols.append(run.X[:, STATE_NAMES.index(s)])
        elif s == PATH_ERROR:
            cols.append(path_error(spec, run.X))
        else:
            cols.append(Yo[:, out_names.index(s)])
    return np.column_stack(cols)


def _respond(loaded, parameters, names, case, spec, signals, sensitivities, substeps, sens_substeps, central):
    model = _model(loaded, parameters)
    ctl = controller(spec, parameters)
    key = _run_key(loaded, parameters, case, substeps)
    run = _RUNS.pop(key, None)
    simulated = run is None
    if run is None:
        run = simulate(model, ctl, case.time, case.x0, substeps)
    y = _signals_of(run, spec, model, signals)
    if not sensitivities or not names:
        if len(_RUNS) >= 8:
            _RUNS.pop(next(iter(_RUNS)))
        _RUNS[key] = run
        return CaseResponse(case.name, signals, y, None, evaluations=int(simulated), simulated=simulated)
    dxi, dy_out = sensitivities_of(loaded, model, ctl, spec, run, parameters, names, sens_substeps, central, signals)
    return CaseResponse(case.name, signals, y, dy_out, evaluations=int(simulated) + len(names), simulated=simulated)


def sensitivities_of(loaded, model, ctl, spec: ClosedLoopCase, run: ClosedLoopRun, parameters: dict,
                     names: tuple[str, ...], sens_substeps: int, central: bool, signals: tuple[str, ...]):
    """(Xi: (n, nxi, npar) the augmented state's sensitivities, dy/dp: (n, len(signals), npar))."""
    n, npar, ns = len(run.time), len(names), run.substeps
    stride = ns // sens_substeps
    # the one-step maps of the sensitivities: sens_substeps RK4 steps per interval along the fine trajectory
    hk = np.diff(run.time)
    h_lin = np.repeat(hk / sens_substeps, sens_substeps)
    X_lin = np.ascontiguousarray(run.Xf[:-1][::stride])
    U_lin = np.concatenate([ramp_inputs(run.U[k, 0], run.rate[k], run.U[k, 1], run.U[k, 2], hk[k], sens_substeps)
                            for k in range(n - 1)]) if n > 1 else np.zeros((0, 3))
    _, Fz = model.linearize(h_lin, X_lin, U_lin)              # (N, nx, nx + nu)
    base_inc = None if central else model.increment_all(h_lin, X_lin, U_lin)
    rel = FD_REL_STEP if central else FORWARD_REL_STEP
    dp = np.array([rel * max(abs(float(parameters[nm])), 1e-8) for nm in names])
    gdp = np.array([FD_REL_STEP * max(abs(float(parameters[nm])), 1e-8) for nm in names])
    Fp = np.empty((len(h_lin), NX, npar))
    Gm_p = np.empty((n, 2, npar))        # loads measured, g(x_k, u_{k-1})
    U_prev = np.vstack([np.zeros((1, 3)), run.U[:-1]])
    out_names = [s for s in signals if s not in STATE_NAMES and s != PATH_ERROR]
    Go_p = np.empty((n, len(out_names), npar))
    Lp = np.zeros((n, 5, npar))          # the controller's own dependence on p
    slot = 1
    for i, nm in enumerate(names):
        p0 = float(parameters[nm])
        plus = _model(loaded, {**parameters, nm: p0 + dp[i]}, slot)
        if central:
            minus = _model(loaded, {**parameters, nm: p0 - dp[i]}, slot + 1)
            Fp[:, :, i] = (plus.increment_all(h_lin, X_lin, U_lin) - minus.increment_all(h_lin, X_lin, U_lin)) / (2 * dp[i])
        else:
            Fp[:, :, i] = (plus.increment_all(h_lin, X_lin, U_lin) - base_inc) / dp[i]
        gp = _model(loaded, {**parameters, nm: p0 + gdp[i]}, slot)
        gm = _model(loaded, {**parameters, nm: p0 - gdp[i]}, slot + 1)
        Gm_p[:, :, i] = (gp.outputs(run.X, U_prev, list(LOADS)) - gm.outputs(run.X, U_prev, list(LOADS))) / (2 * gdp[i])
        if out_names:
            Go_p[:, :, i] = (gp.outputs(run.X, run.U, out_names) - gm.outputs(run.X, run.U, out_names)) / (2 * gdp[i])
        cp = controller(spec, {**parameters, nm: p0 + gdp[i]})
        if not _same_law(cp, ctl):
            cm = controller(spec, {**parameters, nm: p0 - gdp[i]})
            for k in range(n):
                w = _law_inputs(run, k)
                Lp[k, :, i] = (_law(cp, float(run.time[k]), w, run.memory[k])
                               - _law(cm, float(run.time[k]), w, run.memory[k])) / (2 * gdp[i])
            _clear_log(cp)
            _clear_log(cm)
    Gm = model.output_jacobian(run.X, U_prev, list(LOADS))          # (n, 2, nx + nu)
    Go = model.output_jacobian(run.X, run.U, out_names) if out_names else None
    Xi = np.zeros((n, NXI, npar))
    dU = np.zeros((n, 3, npar))
    for k in range(n):
        xi = Xi[k]
        dw = np.empty((NW, npar))
        dw[:NX] = xi[:NX]
        dw[W_LOADS] = Gm[k, :, :NX] @ xi[:NX] + Gm[k, :, NX:] @ xi[[XI_DELTA, XI_KF, XI_KR]] + Gm_p[k]
        dw[W_PSI], dw[W_A], dw[W_DELTA], dw[W_RATE] = xi[XI_PSI], xi[XI_A], xi[XI_DELTA], xi[XI_RATE]
        Lw = _law_jacobian(ctl, run, k)
        dv = Lw @ dw + Lp[k]
        dU[k] = dv[[V_DELTA, V_KF, V_KR]]
        if k == n - 1:
            break
        dx = xi[:NX]
        for j in range(k * sens_substeps, (k + 1) * sens_substeps):
            tau = (j - k * sens_substeps + 0.5) * h_lin[j]
            B = Fz[j, :, NX:]
            du = np.vstack([dv[V_DELTA] + tau * dv[V_RATE], dv[V_KF], dv[V_KR]])
            dx = Fz[j, :, :NX] @ dx + B @ du + Fp[j]
        nxt = Xi[k + 1]
        nxt[:NX] = dx
        nxt[XI_DELTA], nxt[XI_RATE], nxt[XI_KF], nxt[XI_KR] = dv[V_DELTA], dv[V_RATE], dv[V_KF], dv[V_KR]
        nxt[XI_PSI] = xi[PSI]
        nxt[XI_A] = dv[V_A]
    _clear_log(ctl)
    dy = np.empty((n, len(signals), npar))
    for j, s in enumerate(signals):
        if s in STATE_NAMES:
            dy[:, j] = Xi[:, STATE_NAMES.index(s)]
        elif s == PATH_ERROR:
            g = path_error_gradient(spec, run.X)
            dy[:, j] = g[:, 0:1] * Xi[:, IX] + g[:, 1:2] * Xi[:, IY]
        else:
            o = out_names.index(s)
            dy[:, j] = (np.einsum("kx,kxp->kp", Go[:, o, :NX], Xi[:, :NX])
                        + np.einsum("ku,kup->kp", Go[:, o, NX:], dU) + Go_p[:, o])
    return Xi, dy


def _law_inputs(run: ClosedLoopRun, k: int) -> np.ndarray:
    mem = run.memory[k]
    w = np.zeros(NW)
    w[:NX] = run.X[k]
    w[W_LOADS] = run.loads[k]
    w[W_PSI] = mem[2][1] if mem[2] is not None else 0.0
    w[W_A] = mem[3][1] if mem[3] is not None else 0.0
    w[W_DELTA] = mem[4]
    w[W_RATE] = mem[6]
    return w


def _law_jacobian(ctl, run: ClosedLoopRun, k: int) -> np.ndarray:
    """d v / d w at step k (5, NW) by central differences of the law; memory the controller does not have yet
    (the first call after reset) gives zero columns. The servo state enters only through
    delta_k = delta_{k-1} + r_{k-1} (t_k - t_{k-1}), so the column of r_{k-1} is that of delta_{k-1} times the
    interval, exactly."""
    t = float(run.time[k])
    mem = run.memory[k]
    w0 = _law_inputs(run, k)
    L = np.zeros((5, NW))
    skip = {W_RATE}
    if mem[2] is None:
        skip.add(W_PSI)
    if mem[3] is None:
        skip.add(W_A)
    if mem[5] is None:        # first call: the servo has not integrated yet
        skip.add(W_DELTA)
    for i in range(NW):
        if i in skip:
            continue
        d = LAW_REL_STEP * max(abs(w0[i]), LAW_SCALE[i])
        wp, wm = w0.copy(), w0.copy()
        wp[i] += d
        wm[i] -= d
        L[:, i] = (_law(ctl, t, wp, mem) - _law(ctl, t, wm, mem)) / (2 * d)
    if mem[5] is not None:
        L[:, W_RATE] = L[:, W_DELTA] * (t - mem[5])
    _restore(ctl, mem)
    return L


def closed_loop_task(fmu, parameters, names, signals, sensitivities, substeps, sensitivity_substeps, differences, item):
    """The executor's task of one case: item = (CaseData, ClosedLoopCase)."""
    case, spec = item
    return respond_closed(fmu, parameters, names, case, spec, signals, sensitivities=sensitivities,
                          substeps=substeps, sensitivity_substeps=sensitivity_substeps, differences=differences)


def relative_mismatch(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|b|, 1)."""
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0))) if a.size else math.nan


__all__ = ["PATH_ERROR", "ClosedLoopCase", "ClosedLoopRun", "closed_loop_data",
           "closed_loop_task", "controller", "path_error", "respond_closed", "simulate", "steering_mismatch"]
