"""One case of a calibration: the FMU's open-loop response to the measured inputs and its sensitivities
with respect to the calibrated parameters, along the trajectory.

The model is the FMU's Model Exchange right-hand side f(x, u; p), discretized by classical RK4
(harness.pronto.FmiModel, C kernels) with `substeps` steps per communication interval and the measured
inputs interpolated linearly between the samples, as `harness validate` replays them (CoSimulator.open_loop
with fmi2SetRealInputDerivatives, the FMU's Co-Simulation ramping each input over the interval): each RK4
step sees the interpolation at its start, midpoint and end (its stages' times t, t + h/2, t + h).

Forward sensitivities S_j = dx_j/dp of the discrete trajectory x_{j+1} = F(x_j, u_j; p):

    S_{j+1} = F_x(x_j, u_j) S_j + F_p(x_j, u_j),   S_0 = 0 (the initial state is measured)

The whole recursion is one C call, by one of two paths:
- exact (the default where the FMU exports the LT-CAR extension ltcar_fmi2GetVectorDirectionalDerivative,
  docs/model.md; pk_sensitivities_exact, FmiModel.exact_sensitivities): the chain rule through the four
  RK4 stages, one call of the extension per stage for all parameters, direction a seeded with the stage
  tangent S_j[:, a] + c_s h dk_{s-1}[:, a] on the states and 1 on parameter a, so each stage gives
  f_x (tangent) + f_p: F_x S_j + F_p exactly (to round-off), the derivative of the very map that is
  iterated, with no step to choose. Outputs get dy/dp = g_x S + g_p from the same extension at the
  communication points (FmiModel.output_sensitivities).
- FMI 2.0 only (any other FMU, or parameter_derivatives="differences"; pk_sensitivities,
  FmiModel.sensitivities): F_x S_j exact, the chain rule through the stages with
  fmi2GetDirectionalDerivative seeded by the columns of S_j (one directional derivative per parameter and
  stage); F_p a difference of the one-step map in p against instances with one parameter perturbed, all
  parameters in the same pass: forward by default (one instance per parameter, relative step ~sqrt(eps);
  the base increment comes from the stages the tangent pass evaluates anyway), or central (two per
  parameter, O(dp^2)). The difference is of the RK4 increment F - x, summed without adding x, so that it
  keeps its digits instead of rounding to the size of the state. FMI 2.0 defines directional derivatives
  only with respect to states and inputs (the "known" variables), not parameters, so there is nothing
  exact to call; a difference of one RK4 step (not of a whole simulation) is of a smooth function at the
  same point, with no error that accumulates along the trajectory. Outputs y = g(x, u; p) that are not
  states (the axle loads) get dy/dp = g_x S + g_p: g_x exact from fmi2GetDirectionalDerivative of the
  output, g_p a central difference of g in p at the same (x, u) (always central: an output is not an
  increment, a forward difference at ~sqrt(eps) would round to its size).

A trial evaluated without sensitivities keeps its trajectory (per process); the Jacobian asked next at
the same parameters (the solver accepted the trial) reuses it instead of simulating again.
"""
from __future__ import annotations

import atexit
import math
import os
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from harness.fmi import INPUT_NAMES, STATE_NAMES, FmuError, LoadedFmu

DEFAULT_SUBSTEPS = 8
DIFFERENCES = ("forward", "central")
SIMULATIONS = ("rk4", "cosimulation")   # where the residuals come from (respond)
PARAMETER_DERIVATIVES = ("auto", "differences")   # exact where the FMU can, or always differences in p
FD_REL_STEP = 1e-5       # central differences in p: truncation ~ (1e-5)^2, rounding ~ 1e-16 / 1e-5
FORWARD_REL_STEP = 2e-8  # forward differences in p: truncation ~ 2e-8, rounding ~ 1e-16 / 2e-8 (~ sqrt(eps))


@dataclass(frozen=True)
class CaseData:
    """The measured traces of one case (or a window of it) as the calibration sees them."""

    name: str
    time: np.ndarray                 # communication points (the samples compared)
    inputs: np.ndarray               # (len(time), 3) delta, kappa_front, kappa_rear, interpolated linearly between
    x0: np.ndarray                   # measured state at time[0]
    data: dict[str, np.ndarray]      # measured signal name -> (len(time),)
    provenance: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.time)
        if n < 2 or np.any(np.diff(self.time) <= 0):
            raise ValueError(f"case {self.name}: time must be a strictly increasing grid of at least two points")
        if self.inputs.shape != (n, 3):
            raise ValueError(f"case {self.name}: inputs must have shape ({n}, 3), got {self.inputs.shape}")
        for s, v in self.data.items():
            if v.shape != (n,):
                raise ValueError(f"case {self.name}: signal {s} has {v.shape}, expected ({n},)")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"case {self.name}: signal {s} has non-finite samples")

    def window(self, start: float, stop: float) -> "CaseData":
        keep = (self.time >= start - 1e-9) & (self.time <= stop + 1e-9)
        if keep.sum() < 2:
            raise ValueError(f"case {self.name}: window [{start}, {stop}] holds fewer than two samples")
        i0 = int(np.argmax(keep))
        # the measured state at the window's start (the states are all measured in a reference case)
        x0 = self.x0 if i0 == 0 else np.array([self.data[n][i0] for n in STATE_NAMES])
        return CaseData(self.name, self.time[keep], self.inputs[keep], x0,
                        {k: v[keep] for k, v in self.data.items()}, dict(self.provenance))


@dataclass
class CaseResponse:
    """The model's signals at the case's samples and, when asked, their sensitivities."""

    name: str
    signals: tuple[str, ...]
    y: np.ndarray | None                  # (n, len(signals)); None when the FMU refused
    dy_dp: np.ndarray | None = None       # (n, len(signals), len(parameters))
    failure: str | None = None            # the FMU's refusal (this trial's parameters), or None
    evaluations: int = 0                  # whole-grid passes: the simulation (0 if reused) + 1 per perturbed instance
                                          # (+ 1 for the exact pass of the vector entry point instead)
    simulated: bool = True                # False when the trajectory of the same trial was reused


_FMU_CACHE: dict[str, LoadedFmu] = {}


def release() -> None:
    """Frees this process's FMU instances and unpacked FMUs (run at exit)."""
    for model in _MODEL_POOL.values():
        model.close()
    _MODEL_POOL.clear()
    for sim in _COSIMULATORS.values():
        sim.close()
    _COSIMULATORS.clear()
    for fmu in _FMU_CACHE.values():
        fmu.cleanup()
    _FMU_CACHE.clear()


def loaded_fmu(fmu: str) -> LoadedFmu:
    """The FMU unpacked once per process (each Dask worker or pool process keeps its own; freed at exit)."""
    return _loaded(fmu)


def _loaded(fmu: str) -> LoadedFmu:
    key = os.path.abspath(fmu)
    if key not in _FMU_CACHE:
        _FMU_CACHE[key] = LoadedFmu.load(key)
    return _FMU_CACHE[key]


_MODEL_POOL: dict[tuple[str, int], object] = {}
atexit.register(release)


def _model(fmu: LoadedFmu, parameters: Mapping[str, float], slot: int = 0):
    """FmiModel number `slot` of this process for this FMU, set to `parameters` (instances are reused:
    instantiating one costs more than a whole-grid pass)."""
    from harness.pronto.fmi_model import FmiModel
    key = (str(fmu.path), slot)
    model = _MODEL_POOL.get(key)
    if model is None:
        model = FmiModel(fmu, parameters, states=STATE_NAMES, inputs=INPUT_NAMES)
        _MODEL_POOL[key] = model
    elif model.parameters != parameters:   # the same values (a trial, then its Jacobian): no reset needed
        try:
            model.set_parameters(parameters)
        except FmuError:
            model.parameters = {}   # refused: the next use resets and initializes it again
            raise
    return model


def substep_grid(time: np.ndarray, inputs: np.ndarray, substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 step lengths and the inputs at each step's start and end: each communication interval cut into
    `substeps` equal steps, the inputs interpolated linearly between the interval's two samples (what the
    FMU's Co-Simulation does with the input derivatives `harness validate` sets), so a step's stages see
    that interpolation at its start, midpoint and end (FmiModel.step_all with U1)."""
    h = np.repeat(np.diff(time) / substeps, substeps)
    frac = np.arange(substeps + 1) / substeps              # the steps' ends within an interval
    du = np.diff(inputs, axis=0)                           # (n - 1, 3)
    at = inputs[:-1, None, :] + frac[None, :, None] * du[:, None, :]   # (n - 1, substeps + 1, 3)
    at[:, -1, :] = inputs[1:]                              # the interval's end exactly its sample
    U0 = at[:, :-1, :].reshape(-1, inputs.shape[1])
    U1 = at[:, 1:, :].reshape(-1, inputs.shape[1])
    return np.ascontiguousarray(h), np.ascontiguousarray(U0), np.ascontiguousarray(U1)


SENSITIVITY_STEP = 0.01   # s: the longest RK4 step of the sensitivities' map by default with Co-Simulation residuals


def default_sensitivity_substeps(case: CaseData, substeps: int, simulation: str) -> int:
    """RK4 steps per interval of the sensitivities' map when none is given: with Co-Simulation residuals
    as few as keep each step within SENSITIVITY_STEP (1 at 100 Hz samples; their derivatives then differ
    from the 8-step map's by ~1e-5 relative, which changes a Gauss-Newton step, not the optimum), with
    the RK4 residuals `substeps` (the exact derivatives of the simulated map)."""
    if simulation != "cosimulation":
        return substeps
    return max(1, math.ceil(float(np.max(np.diff(case.time))) / SENSITIVITY_STEP - 1e-9))


def respond(fmu: str, parameters: Mapping[str, float], names: Sequence[str], case: CaseData,
            signals: Sequence[str], sensitivities: bool = True, substeps: int = DEFAULT_SUBSTEPS,
            rel_step: float | None = None, sensitivity_substeps: int | None = None,
            differences: str = "forward", parameter_derivatives: str = "auto",
            simulation: str = "rk4") -> CaseResponse:
    """The response of one case for one parameter set (a picklable task for an executor).

    simulation: where the residuals' signals come from. "cosimulation": the FMU's own Co-Simulation
    (fmi2DoStep through the C replay loop, the inputs interpolated linearly between the samples with
    fmi2SetRealInputDerivatives, as `harness validate` replays them and as the RK4 path ramps them), with the
    sensitivities of the RK4 map of `sensitivity_substeps` steps per interval restarted at each
    communication point of that trajectory (their error, the RK4 map's against the Co-Simulation's, ~1e-9
    at 4 steps, changes a Gauss-Newton step, not the optimum); `substeps` is then unused. "rk4": the RK4
    map of `substeps` steps per interval (the default; the sensitivities are then of the simulated map
    itself, exact with sensitivity_substeps = substeps).

    A parameter set the FMU refuses (at initialization or anywhere along the trajectory) gives a
    CaseResponse with `failure` set, never an exception: it costs the trial, not the calibration.

    sensitivity_substeps (a divisor of substeps, default substeps): the RK4 steps per communication
    interval of the map whose sensitivities are propagated. Equal to substeps, they are the exact
    derivatives (up to the F_p differences) of the simulated trajectory; fewer give the derivatives of a
    coarser RK4 map linearized along the same fine trajectory: cheaper, and accurate to that coarser
    map's truncation error, which changes a Gauss-Newton step's direction, not the optimum (the residuals
    stay those of the fine map).

    differences: F_p (and g_p) by "forward" differences (one perturbed instance per parameter, the base
    increment from the same pass; relative step FORWARD_REL_STEP, ~1e-8 relative error) or "central"
    (two per parameter, FD_REL_STEP, ~1e-10): forward costs about 30 % less per Jacobian.

    parameter_derivatives: "auto" (default) takes F_p and g_p exactly from the FMU's vector entry point
    ltcar_fmi2GetVectorDirectionalDerivative where it exports one (then `differences` and `rel_step` do
    not apply); "differences" always uses the FMI 2.0 path above (any FMU)."""
    if differences not in DIFFERENCES:
        raise ValueError(f"differences must be one of {DIFFERENCES}, got {differences!r}")
    if simulation not in SIMULATIONS:
        raise ValueError(f"simulation must be one of {SIMULATIONS}, got {simulation!r}")
    if parameter_derivatives not in PARAMETER_DERIVATIVES:
        raise ValueError(f"parameter_derivatives must be one of {PARAMETER_DERIVATIVES}, got {parameter_derivatives!r}")
    central = differences == "central"
    if rel_step is None:
        rel_step = FD_REL_STEP if central else FORWARD_REL_STEP
    from harness.fmi import ModelEvaluationError
    loaded = _loaded(fmu)
    signals = tuple(signals)
    names = tuple(names)
    try:
        return _respond(loaded, dict(parameters), names, case, signals, sensitivities, substeps, rel_step,
                        sensitivity_substeps or default_sensitivity_substeps(case, substeps, simulation), central,
                        parameter_derivatives == "auto", simulation)
    except ModelEvaluationError as exc:
        return CaseResponse(case.name, signals, None, None, failure=f"case {case.name}: {_with_time(str(exc), case, substeps)}")
    except FmuError as exc:  # e.g. a parameter outside the FMU's range, refused at initialization
        return CaseResponse(case.name, signals, None, None, failure=f"case {case.name}: {exc}")


def _respond(loaded: LoadedFmu, parameters: dict[str, float], names: tuple[str, ...], case: CaseData,
             signals: tuple[str, ...], sensitivities: bool, substeps: int, rel_step: float,
             sens_substeps: int, central: bool = True, exact: bool = True,
             simulation: str = "rk4") -> CaseResponse:
    if simulation == "rk4" and (substeps < 1 or sens_substeps < 1 or substeps % sens_substeps):
        raise ValueError(f"sensitivity substeps {sens_substeps} must divide the substeps {substeps}")
    if sens_substeps < 1:
        raise ValueError(f"sensitivity substeps {sens_substeps} must be >= 1")
    model = _model(loaded, parameters)
    Uc = case.inputs                       # the inputs set at each point (as the CS master sets them)
    state_idx = {s: STATE_NAMES.index(s) for s in signals if s in STATE_NAMES}
    out_names = [s for s in signals if s not in STATE_NAMES]
    key = _trajectory_key(loaded, parameters, case, 0 if simulation == "cosimulation" else substeps)
    cached = _TRAJECTORIES.get(key)
    evaluations = 0 if cached is not None else 1   # a trial's trajectory reused for its Jacobian: 0
    if simulation == "cosimulation":
        # the residuals from the FMU's own Co-Simulation (fmi2DoStep, the C replay loop): the signals the
        # validation compares; the sensitivities below from the RK4 map of the Model Exchange interface
        if cached is None:
            sim = _cosimulator(loaded, out_names)
            if not sim.can_interpolate:
                raise FmuError(f"{loaded.path}: the FMU cannot interpolate inputs (canInterpolateInputs), which the "
                               f"calibration's Co-Simulation needs to replay the samples as the validation does; "
                               f"use --simulation rk4")
            tr = sim.open_loop(case.time, case.inputs, case.x0, parameters, interpolate=True)
            if tr.failure:
                return CaseResponse(case.name, signals, None, None, failure=f"case {case.name}: {tr.failure}")
            cached = (np.column_stack([tr.signals[n] for n in STATE_NAMES]),
                      np.column_stack([tr.signals[n] for n in out_names]) if out_names else np.zeros((len(case.time), 0)))
        Xc, Yo = cached
        X = None
    else:
        h, U, U1 = substep_grid(case.time, case.inputs, substeps)
        X = _rollout(model, h, case.x0, U, U1) if cached is None else cached
        Xc = X[::substeps]                     # the communication points
        Yo = model.outputs(Xc, Uc, out_names) if out_names else np.zeros((len(Xc), 0))
    y = np.column_stack([Xc[:, state_idx[s]] if s in state_idx else Yo[:, out_names.index(s)]
                         for s in signals])
    if not sensitivities or not names:
        _remember(key, (Xc, Yo) if X is None else X)
        return CaseResponse(case.name, signals, y, None, evaluations=evaluations)
    _TRAJECTORIES.pop(key, None)
    simulated = evaluations == 1
    if X is None:     # the RK4 map with sens_substeps steps per interval, restarted at each CS point
        h, U, U1, X = _substep_points(model, case, Xc, sens_substeps)
    else:
        stride = substeps // sens_substeps
        if stride > 1:   # the coarser map, along the fine trajectory
            h, X, U, U1 = (np.ascontiguousarray(h.reshape(-1, stride).sum(axis=1)), np.ascontiguousarray(X[::stride]),
                           np.ascontiguousarray(U[::stride]), np.ascontiguousarray(U1[stride - 1::stride]))
    npar = len(names)
    if exact and model.exact_parameter_derivatives and npar <= 32:
        # S_{j+1} = F_x S_j + F_p and dy/dp = g_x S + g_p exactly, one FMU call per RK4 stage (or point)
        S = model.exact_sensitivities(h, X[:-1], U, names, U1=U1)[::sens_substeps]   # (n_c, nx, npar)
        dy = np.empty((len(Xc), len(signals), npar))
        if out_names:
            _, dYo = model.output_sensitivities(Xc, Uc, out_names, S, names)
        for j, s in enumerate(signals):
            dy[:, j, :] = S[:, state_idx[s], :] if s in state_idx else dYo[:, out_names.index(s), :]
        return CaseResponse(case.name, signals, y, dy, evaluations=evaluations + 1, simulated=simulated)
    dp = np.array([rel_step * max(abs(float(parameters[n])), 1e-8) for n in names])
    perturbed = []
    slot = 1
    for name, d in zip(names, dp):
        p0 = float(parameters[name])
        for sign in ((1.0, -1.0) if central else (1.0,)):
            perturbed.append(_model(loaded, {**parameters, name: p0 + sign * d}, slot))
            slot += 1
    # S_{j+1} = F_x S_j + F_p along the trajectory, one C pass (FmiModel.sensitivities)
    S = model.sensitivities(h, X[:-1], U, perturbed, dp, central=central, U1=U1)[::sens_substeps]  # (n_c, nx, npar)
    evaluations += len(perturbed)
    if out_names:
        Gx = model.output_jacobian(Xc, Uc, out_names)[:, :, :len(STATE_NAMES)]
        Gp = np.empty((len(Xc), len(out_names), npar))
        # g_p always by central differences: an output (an axle load ~ 4 kN) is not an increment, a forward
        # difference at FORWARD_REL_STEP would round to its size
        for i, name in enumerate(names):
            if central:
                plus, minus, d = perturbed[2 * i], perturbed[2 * i + 1], dp[i]
            else:
                p0 = float(parameters[name])
                d = FD_REL_STEP * max(abs(p0), 1e-8)
                plus = _model(loaded, {**parameters, name: p0 + d}, slot)
                minus = _model(loaded, {**parameters, name: p0 - d}, slot + 1)
            Gp[:, :, i] = (plus.outputs(Xc, Uc, out_names) - minus.outputs(Xc, Uc, out_names)) / (2 * d)
    dy = np.empty((len(Xc), len(signals), npar))
    for j, s in enumerate(signals):
        if s in state_idx:
            dy[:, j, :] = S[:, state_idx[s], :]
        else:
            o = out_names.index(s)
            dy[:, j, :] = np.einsum("kx,kxp->kp", Gx[:, o, :], S) + Gp[:, o, :]
    return CaseResponse(case.name, signals, y, dy, evaluations=evaluations, simulated=simulated)


_TRAJECTORIES: dict[tuple, np.ndarray] = {}
_MAX_TRAJECTORIES = 16


def _trajectory_key(loaded: LoadedFmu, parameters: Mapping[str, float], case: CaseData, substeps: int) -> tuple:
    """What a simulated trajectory depends on: the FMU, every parameter, the case's grid, inputs and start."""
    return (str(loaded.path), tuple(sorted((k, float(v)) for k, v in parameters.items())), case.name, substeps,
            case.time.tobytes(), case.inputs.tobytes(), np.asarray(case.x0, float).tobytes())


def forget_trajectories() -> None:
    """Drops the kept trial trajectories of this process (e.g. between benchmark repeats)."""
    _TRAJECTORIES.clear()


def _substep_points(model, case: CaseData, Xc: np.ndarray,
                    substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(h, U, U1, X) of the RK4 map with `substeps` steps per communication interval started afresh at each
    communication point Xc[k] (a Co-Simulation trajectory): X[k * substeps] = Xc[k], the points between by
    RK4 steps from there (all intervals at once, one C pass per substep), the inputs ramping as substep_grid."""
    h, U, U1 = substep_grid(case.time, case.inputs, substeps)
    n = len(case.time) - 1
    X = np.empty((n * substeps + 1, Xc.shape[1]))
    X[::substeps] = Xc
    hc = h[::substeps]
    for j in range(1, substeps):
        X[j::substeps] = model.step_all(hc, np.ascontiguousarray(X[j - 1::substeps][:n]),
                                        np.ascontiguousarray(U[j - 1::substeps]), np.ascontiguousarray(U1[j - 1::substeps]))
    return h, U, U1, X


_COSIMULATORS: dict[tuple, object] = {}


def _cosimulator(loaded: LoadedFmu, outputs: Sequence[str]):
    """This process's CoSimulator of this FMU recording the states and `outputs` (reused: instantiating
    costs more than a run; freed at exit)."""
    from harness.cosim import CoSimulator
    key = (str(loaded.path), tuple(outputs))
    sim = _COSIMULATORS.get(key)
    if sim is None:
        sim = CoSimulator(loaded, outputs=tuple(STATE_NAMES) + tuple(outputs), instance_name="calibration")
        _COSIMULATORS[key] = sim
    return sim


def _remember(key: tuple, X) -> None:
    """Keeps the trajectory of a trial without sensitivities: when the solver accepts the trial it asks for
    the Jacobian at the same parameters, which then needs no second simulation."""
    if len(_TRAJECTORIES) >= _MAX_TRAJECTORIES:
        _TRAJECTORIES.pop(next(iter(_TRAJECTORIES)))
    _TRAJECTORIES[key] = X


def _with_time(message: str, case: CaseData, substeps: int) -> str:
    """The kernels name the RK4 step ('grid index k'); say the trace time it falls in."""
    import re
    m = re.search(r"grid index (\d+)", message)
    if m is None:
        return message
    k = int(m.group(1)) // max(substeps, 1)
    t = case.time[min(k, len(case.time) - 1)]
    return f"the model refused the step from t = {t:.4g} s: {message}"


def _rollout(model, h: np.ndarray, x0: np.ndarray, U: np.ndarray, U1: np.ndarray | None = None) -> np.ndarray:
    """x_{j+1} = F(x_j, u_j), sequentially in C (FmiModel.simulate: RK4 steps, the inputs ramping from U[j]
    to U1[j] over step j, or held when U1 is None)."""
    return model.simulate(h, np.asarray(x0, float), U, U1)


def relative_mismatch(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|b|, 1) over the samples (the discrete model against a CS trace)."""
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0))) if a.size else math.nan
