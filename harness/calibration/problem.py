"""Calibration of LT-CAR parameters from traces alone: weighted least squares on the open-loop
co-simulated signals of several cases (or, loop="closed", on the signals and path error of the FMU driven by
each case's driver: harness.calibration.closed_loop), Levenberg-Marquardt within bounds, sensitivities from
the FMU (harness.calibration.sensitivity), cases run through an executor (harness.calibration.sweep).

Residual of case c, signal s, sample k: r = w_cs (y_model - y_data), w_cs = 1 / mean_k |y_data| (signals
of different units and sizes weigh alike; a signal whose data are all ~0 gets weight 1 / max(mean, floor)).
Cost J = sum r^2 / (number of residuals). Parameters are solved for in units of their start values
(theta = p / p_start), which is also how the intervals are first computed.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time as _time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from harness.calibration.intervals import sandwich_intervals
from harness.calibration.sensitivity import (
    DEFAULT_SUBSTEPS,
    DIFFERENCES,
    PARAMETER_DERIVATIVES,
    SIMULATIONS,
    CaseData,
    CaseResponse,
    loaded_fmu,
    respond,
)
from harness.calibration.solver import CalibrationError, Confidence, LmResult, confidence, determined, levenberg_marquardt
from harness.calibration.sweep import SerialExecutor, run_all
from harness.fmi import STATE_NAMES

DEFAULT_SIGNALS = ("v_x", "v_y", "psi_dot", "load_front", "load_rear")
SIGNAL_FLOORS = {"v_x": 0.1, "v_y": 0.01, "psi_dot": 0.001, "load_front": 10.0, "load_rear": 10.0,
                 "x": 0.1, "y": 0.1, "psi": 0.001,
                 "path_error": 0.1}   # closed loop: fitted to zero, so its weight is 1 / 0.1 m
LOOPS = ("open", "closed")
# parameters a calibration must not touch: solver settings, switches and the gravity constant
NOT_CALIBRATED = ("g", "v_min", "det_tolerance", "cs_rel_tol", "cs_max_step", "variant", "loss_function_form")


def case_step(case) -> float:
    """The communication step a case is fitted on: its own StepSize (the _ref.opt file), or, where that
    is 0 (not given), harness.cosim.DEFAULT_STEP (0.01 s, `harness validate`'s default step)."""
    from harness.cosim import DEFAULT_STEP
    step = float(case.options.get("StepSize", 0.0) or 0.0)
    return step if step > 0 else DEFAULT_STEP


def start_car_name(cases, car: str | None = None) -> str:
    """The start parameters of a calibration: `car` (a preset name or car file), else the car every fitted case
    names in its thresholds.json; ValueError listing the cases' cars when they name none or different ones
    (no silent default car)."""
    if car is not None:
        return car
    named = {c.name: c.thresholds.car for c in cases}
    cars = set(named.values())
    if None in cars or len(cars) != 1:
        listing = ", ".join(f"{n}: {v or 'none'}" for n, v in named.items())
        raise ValueError(f"the fitted cases name {'no car' if cars == {None} else 'different cars'} "
                         f"({listing}): give the start parameters with --car")
    return cars.pop()


def case_data(case, step: float | None = None, start: float | None = None, stop: float | None = None) -> CaseData:
    """A reference case (harness.crosscheck.Case) as measured traces: the reference sampled on the
    communication grid (of `step`, by default the case's own StepSize, case_step), its inputs there, its
    state at the window's start. A window (start, stop) is clipped to the case's [StartTime, StopTime];
    CalibrationError if nothing of it is left."""
    from harness.cosim import communication_grid, resample_inputs
    t0 = case.start_time if start is None else max(start, case.start_time)
    t1 = case.stop_time if stop is None else min(stop, case.stop_time)
    if not t1 > t0:
        given = (f"--window {start:g} {stop:g}" if start is not None and stop is not None else
                 f"the window [{t0:g}, {t1:g}] s")
        raise CalibrationError(f"case {case.name}: {given} leaves nothing of the case, which runs from "
                               f"{case.start_time:g} s to {case.stop_time:g} s")
    grid = communication_grid(t0, t1, case_step(case) if step is None else step)
    ref = case.reference
    data = {n: np.interp(grid, ref.time, ref[n]) for n in ref.columns if n != "time"}
    x0 = np.array([float(np.interp(t0, ref.time, ref[n])) for n in STATE_NAMES])
    return CaseData(case.name, grid, resample_inputs(case.inputs, grid), x0, data,
                    {"directory": str(case.directory), "window": [float(t0), float(t1)]})


def weights_for(case: CaseData, signals: Sequence[str]) -> np.ndarray:
    """1 / mean|data| per signal (floored)."""
    return np.array([1.0 / max(float(np.mean(np.abs(case.data[s]))), SIGNAL_FLOORS.get(s, 1e-6)) for s in signals])


def parse_bounds(texts: Sequence[str] | None) -> dict[str, tuple[float, float]]:
    """NAME=LO:HI items."""
    out: dict[str, tuple[float, float]] = {}
    for text in texts or ():
        name, sep, rng = text.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            if not (sep and sep2):
                raise ValueError
            pair = (float(lo), float(hi))
        except ValueError:
            raise CalibrationError(f"--bounds {text!r}: expected NAME=LO:HI, e.g. I_zz=1000:3000") from None
        if not (math.isfinite(pair[0]) and math.isfinite(pair[1]) and pair[0] < pair[1]):
            raise CalibrationError(f"--bounds {text!r}: need finite LO < HI")
        out[name.strip()] = pair
    return out


@dataclass
class CalibrationProblem:
    fmu: str
    cases: list[CaseData]
    base: dict[str, float]                    # the car's parameters (start values of the calibrated ones)
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    signals: tuple[str, ...] = DEFAULT_SIGNALS
    weights: dict[str, np.ndarray] = field(default_factory=dict)   # case name -> per-signal weights
    substeps: int = DEFAULT_SUBSTEPS
    sensitivity_substeps: int | None = None
    differences: str = "forward"              # F_p by forward or central differences (sensitivity.respond)
    parameter_derivatives: str = "auto"       # exact F_p where the FMU can ("auto"), or always "differences"
    simulation: str = "cosimulation"          # open loop: residuals from the FMU's Co-Simulation, or "rk4"
    loop: str = "open"                        # "closed": the driver in the loop (harness.calibration.closed_loop)
    closed: dict[str, object] = field(default_factory=dict)   # case name -> closed_loop.ClosedLoopCase
    simulations: int = 0
    sensitivity_runs: int = 0
    last_failures: list[str] = field(default_factory=list)

    @property
    def start(self) -> np.ndarray:
        return np.array([self.base[n] for n in self.names])

    def parameters(self, values: np.ndarray) -> dict[str, float]:
        return {**self.base, **{n: float(v) for n, v in zip(self.names, values)}}

    def responses(self, values: np.ndarray, executor=None, sensitivities: bool = True) -> list[CaseResponse]:
        if self.loop == "closed":
            from harness.calibration.closed_loop import closed_loop_task
            task = functools.partial(closed_loop_task, self.fmu, self.parameters(values), self.names, self.signals,
                                     sensitivities, self.substeps, self.sensitivity_substeps, self.differences)
            out = run_all(executor or SerialExecutor(), task, [(c, self.closed[c.name]) for c in self.cases])
        else:
            task = functools.partial(_case_task, self.fmu, self.parameters(values), self.names, self.signals,
                                     sensitivities, self.substeps, self.sensitivity_substeps, self.differences,
                                     self.parameter_derivatives, self.simulation)
            out = run_all(executor or SerialExecutor(), task, self.cases)
        self.simulations += sum(1 for r in out if r.simulated)    # a trial's trajectory reused is not simulated again
        self.sensitivity_runs += len(self.cases) if sensitivities else 0
        return out

    def residuals(self, responses: Sequence[CaseResponse], values: np.ndarray | None = None):
        """(r, J in units of the parameters) or None if a case failed."""
        rs, Js = [], []
        self.last_failures = [r.failure for r in responses if r.failure]
        if self.last_failures:
            return None
        for case, resp in zip(self.cases, responses):
            w = self.weights[case.name]
            d = np.column_stack([case.data[s] for s in self.signals])
            rs.append(((resp.y - d) * w).ravel())
            if resp.dy_dp is not None:
                Js.append((resp.dy_dp * w[None, :, None]).reshape(-1, len(self.names)))
        r = np.concatenate(rs)
        if not np.all(np.isfinite(r)):
            self.last_failures = ["non-finite model output"]
            return None
        return r, (np.concatenate(Js) if Js else None)


def _case_task(fmu, parameters, names, signals, sensitivities, substeps, sensitivity_substeps, differences,
               parameter_derivatives, simulation, case):
    return respond(fmu, parameters, names, case, signals, sensitivities=sensitivities, substeps=substeps,
                   sensitivity_substeps=sensitivity_substeps, differences=differences,
                   parameter_derivatives=parameter_derivatives, simulation=simulation)


def build_problem(fmu: str, cases: Sequence[CaseData], car_parameters: Mapping[str, float], names: Sequence[str],
                  bounds: Mapping[str, tuple[float, float]] | None = None, signals: Sequence[str] = DEFAULT_SIGNALS,
                  start: Mapping[str, float] | None = None, default_bounds: tuple[float, float] = (0.5, 1.5),
                  substeps: int = DEFAULT_SUBSTEPS, sensitivity_substeps: int | None = None,
                  differences: str = "forward", loop: str = "open",
                  closed: Mapping[str, object] | None = None,
                  parameter_derivatives: str = "auto", simulation: str = "cosimulation") -> CalibrationProblem:
    """Checks the inputs and sets up the problem; bounds default to default_bounds x the start value.
    simulation (open loop): "cosimulation", the residuals from the FMU's own Co-Simulation (the signals
    the validation compares; the sensitivities from the RK4 map of sensitivity_substeps steps, by default
    `substeps`, restarted at each communication point), or "rk4", the RK4 map of `substeps` steps per
    interval (sensitivity.respond).
    loop="closed": every case needs its closed_loop.ClosedLoopCase in `closed` (by case name).
    parameter_derivatives (open loop): "auto", F_p exact where the FMU exports the vector entry point, or
    "differences" (sensitivity.respond)."""
    names = tuple(names)
    if loop not in LOOPS:
        raise CalibrationError(f"loop {loop!r}: expected one of {', '.join(LOOPS)}")
    if loop == "open" and "path_error" in signals:
        raise CalibrationError("signal path_error is a closed-loop signal (the replayed inputs follow no path): "
                               "give --loop closed or drop it from --signals")
    if loop == "closed":
        absent = [c.name for c in cases if c.name not in (closed or {})]
        if absent:
            raise CalibrationError(f"closed loop: no driver for case(s) {absent}")
    if not cases:
        raise CalibrationError("no case to calibrate on (give --cases NAME ...)")
    if not names:
        raise CalibrationError("no parameter to calibrate (give --parameters NAME ...)")
    if len(set(names)) != len(names):
        raise CalibrationError(f"parameters named twice: {list(names)}")
    loaded = loaded_fmu(fmu)   # unpacked once per process, kept for the simulations
    tunable = {v.name for v in loaded.model_description.modelVariables
               if v.causality == "parameter" and v.type == "Real"}
    unknown = [n for n in names if n not in tunable or n in NOT_CALIBRATED]
    if unknown:
        choices = sorted(tunable - set(NOT_CALIBRATED))
        raise CalibrationError(f"unknown or non-calibratable parameter(s) {unknown}; the FMU's real parameters are "
                               f"{', '.join(choices)}")
    base = {k: float(v) for k, v in car_parameters.items()}
    for n, v in (start or {}).items():
        base[n] = float(v)
    missing = [n for n in names if n not in base]
    if missing:
        raise CalibrationError(f"the car gives no start value for {missing}")
    bounds = dict(bounds or {})
    extra = [n for n in bounds if n not in names]
    if extra:
        raise CalibrationError(f"--bounds for {extra}, which are not calibrated (--parameters {' '.join(names)})")
    lower, upper = [], []
    for n in names:
        p0 = base[n]
        lo, hi = bounds.get(n, tuple(sorted((default_bounds[0] * p0, default_bounds[1] * p0))))
        if not lo <= p0 <= hi:
            raise CalibrationError(f"bounds of {n} [{lo:g}, {hi:g}] do not contain its start value {p0:g}")
        if lo == hi:
            raise CalibrationError(f"bounds of {n} are empty ([{lo:g}, {hi:g}]); a start value 0 needs --bounds")
        lower.append(lo)
        upper.append(hi)
    signals = tuple(signals)
    for c in cases:
        absent = [s for s in signals if s not in c.data]
        if absent:
            raise CalibrationError(f"case {c.name}: no measured {absent} (it has {sorted(c.data)})")
    names_seen = [c.name for c in cases]
    if len(set(names_seen)) != len(names_seen):
        raise CalibrationError(f"cases named twice: {names_seen}")
    weights = {c.name: weights_for(c, signals) for c in cases}
    free_grid = simulation == "cosimulation" and loop == "open"   # the RK4 map then needs no common grid
    if substeps < 1:
        raise CalibrationError(f"--substeps {substeps}: the RK4 steps per communication interval must be >= 1")
    if sensitivity_substeps is not None and sensitivity_substeps < 1:
        raise CalibrationError(f"--sensitivity-substeps {sensitivity_substeps}: the RK4 steps per communication "
                               f"interval of the sensitivities must be >= 1")
    if sensitivity_substeps is not None and not free_grid and substeps % sensitivity_substeps:
        raise CalibrationError(f"--substeps {substeps} must be a multiple of --sensitivity-substeps "
                               f"{sensitivity_substeps} (the sensitivities' RK4 map runs along the simulated one)")
    if differences not in DIFFERENCES:
        raise CalibrationError(f"parameter differences {differences!r}: expected one of {', '.join(DIFFERENCES)}")
    if parameter_derivatives not in PARAMETER_DERIVATIVES:
        raise CalibrationError(f"parameter derivatives {parameter_derivatives!r}: expected one of "
                               f"{', '.join(PARAMETER_DERIVATIVES)}")
    if simulation not in SIMULATIONS:
        raise CalibrationError(f"simulation {simulation!r}: expected one of {', '.join(SIMULATIONS)}")
    return CalibrationProblem(fmu, list(cases), base, names, np.array(lower), np.array(upper), signals, weights,
                              substeps, sensitivity_substeps, differences, parameter_derivatives,
                              simulation=simulation, loop=loop,
                              closed={c.name: (closed or {})[c.name] for c in cases} if loop == "closed" else {})


@dataclass
class ParameterEstimate:
    name: str
    start: float
    value: float
    lower_bound: float
    upper_bound: float
    ci_low: float
    ci_high: float
    std: float
    undetermined: str      # '' when determined, else why not

    @property
    def at_bound(self) -> bool:
        tol = 1e-9 * max(1.0, abs(self.value))
        return abs(self.value - self.lower_bound) <= tol or abs(self.value - self.upper_bound) <= tol

    @property
    def interval(self) -> tuple[float, float] | None:
        """The 95 % interval, or None for an estimate at a bound: the normal approximation the intervals rest
        on holds for an optimum inside the bounds only (value +- 1.96 std would be no interval of anything
        there, and may hold impossible values, e.g. a negative inertia)."""
        return None if self.at_bound else (self.ci_low, self.ci_high)


@dataclass
class CalibrationResult:
    problem: CalibrationProblem
    lm: LmResult
    estimates: list[ParameterEstimate]
    correlation: np.ndarray
    conf: Confidence
    elapsed: float
    per_case: list[dict[str, object]]      # residual statistics per case and signal
    holdout: tuple | None = None           # (validation with the start car, with the calibrated car)

    @property
    def parameters(self) -> dict[str, float]:
        return {e.name: e.value for e in self.estimates}

    @property
    def cost(self) -> float:
        return self.lm.cost


INTERVALS = ("hac", "independent")


def calibrate(problem: CalibrationProblem, executor=None, max_iterations: int = 50,
              xtol: float = 1e-10, ftol: float = 1e-14, intervals: str = "hac") -> CalibrationResult:
    """intervals: "hac" (default) confidence intervals that allow for residuals correlated along time and
    between the signals of a case (harness.calibration.intervals), or "independent" (s^2 (J^T J)^-1)."""
    if intervals not in INTERVALS:
        raise CalibrationError(f"intervals {intervals!r}: expected one of {', '.join(INTERVALS)}")
    started = _time.perf_counter()
    scale = problem.start.copy()
    scale[scale == 0] = 1.0

    def evaluate(theta, with_jacobian):
        resp = problem.responses(theta * scale, executor, sensitivities=with_jacobian)
        out = problem.residuals(resp)
        if out is None:
            return None
        r, J = out
        return r, (J * scale[None, :] if J is not None else None)

    def refusal():
        return "; ".join(problem.last_failures)

    lo, hi = problem.lower / scale, problem.upper / scale
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    lm = levenberg_marquardt(evaluate, problem.start / scale, lo, hi, max_iterations=max_iterations,
                             xtol=xtol, ftol=ftol, refusal=refusal)
    conf = confidence(lm.residuals, lm.jacobian)
    if intervals == "hac":
        hac = sandwich_intervals(lm.residuals, lm.jacobian, residual_streams(problem))
        conf = dataclasses.replace(conf, std=hac.std, half_width=hac.half_width, correlation=hac.correlation,
                                   singular=conf.singular or hac.singular, method="hac", lags=hac.lags)
    values = lm.theta * scale
    tol = 1e-9 * np.maximum(1.0, np.abs(values))
    at_bound = (np.abs(values - problem.lower) <= tol) | (np.abs(values - problem.upper) <= tol)
    why = determined(_in_units(conf, scale), values, at_bound=at_bound)
    estimates = []
    for i, n in enumerate(problem.names):
        hw = conf.half_width[i] * abs(scale[i])
        estimates.append(ParameterEstimate(n, float(problem.start[i]), float(values[i]), float(problem.lower[i]),
                                           float(problem.upper[i]), float(values[i] - hw), float(values[i] + hw),
                                           float(conf.std[i] * abs(scale[i])), why[i]))
    per_case = residual_table(problem, lm.residuals)
    return CalibrationResult(problem, lm, estimates, conf.correlation, conf, _time.perf_counter() - started, per_case)


def _in_units(conf: Confidence, scale: np.ndarray) -> Confidence:
    s = np.abs(scale)
    return dataclasses.replace(conf, std=conf.std * s, half_width=conf.half_width * s)


def residual_streams(problem: CalibrationProblem) -> list[np.ndarray]:
    """Per case, the (samples, signals) row indices of its residuals in CalibrationProblem.residuals'
    layout (cases one after the other, each sample's signals side by side)."""
    out, k, ns = [], 0, len(problem.signals)
    for c in problem.cases:
        n = len(c.time) * ns
        out.append(np.arange(k, k + n).reshape(len(c.time), ns))
        k += n
    return out


def residual_table(problem: CalibrationProblem, r: np.ndarray) -> list[dict[str, object]]:
    """RMS and max of the (unweighted) error per case and signal at the optimum, and the weighted cost."""
    rows = []
    k = 0
    ns = len(problem.signals)
    for c in problem.cases:
        n = len(c.time) * ns
        rc = r[k:k + n].reshape(len(c.time), ns)
        k += n
        w = problem.weights[c.name]
        for j, s in enumerate(problem.signals):
            e = rc[:, j] / w[j]
            rows.append({"case": c.name, "signal": s, "weight": float(w[j]), "rms": float(np.sqrt(np.mean(e ** 2))),
                         "max": float(np.max(np.abs(e))), "weighted_cost": float(np.mean(rc[:, j] ** 2))})
    return rows
