"""Co-simulation of the LT-CAR FMU with the harness as master (FMI 2.0 Co-Simulation through fmpy).

One `CoSimulator` owns one FMU2Slave for its whole life: every run resets it (fmi2Reset) instead of
instantiating again, and the value references and ctypes buffers of the per-step calls are resolved
once, so the Python overhead of one communication step is a handful of direct FMI calls.

Order of the calls at each communication point t_k (k = 0 .. N-1), h = t_{k+1} - t_k:

    [open loop]   setRealInputDerivatives(du/dt over [t_k, t_{k+1}])   (linear input interpolation)
                  doStep(t_k, h)
                  setReal(inputs, u_{k+1});  getReal(outputs)          -> sample k+1

Setting u_{k+1} before reading the outputs at t_{k+1} makes the direct-feedthrough outputs (axle
loads, accelerations, tire forces) those of (x(t_{k+1}), u(t_{k+1})), as Model Exchange would give
them, instead of lagging one interval behind. In closed loop the states are read first, the
controller computes u_{k+1} from them, then u_{k+1} is set and the outputs read; inputs are held over
each step (a sampled controller with zero-order hold).

Closed loop: `DriverController` puts the reference's driver (harness/driver.py) in the loop. The
driver's steering demand goes to `delta`; its longitudinal acceleration demand a_dem goes to the
longitudinal slips through `SlipMapping`.
"""
from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from harness.fmi import INPUT_NAMES, STATE_NAMES, FmuError, FmuInstance, LoadedFmu, ParameterSet
from harness.fmi.instance import CO_SIMULATION

DEFAULT_STEP = 0.01
RECORDED_OUTPUTS: tuple[str, ...] = STATE_NAMES + (
    "load_front", "load_rear", "v", "beta", "a_x", "a_y",
    "tire_force_front_x", "tire_force_front_y", "tire_force_rear_x", "tire_force_rear_y",
    "beta_front", "beta_rear",
)


def communication_grid(start: float, stop: float, step: float = DEFAULT_STEP) -> np.ndarray:
    """start, start + h, ..., stop (the last interval shorter when h does not divide the span)."""
    if not step > 0:
        raise ValueError(f"communication step must be positive, got {step}")
    if not stop > start:
        raise ValueError(f"stop time {stop} must exceed start time {start}")
    n = int(math.floor((stop - start) / step + 1e-9))
    grid = start + step * np.arange(n + 1)
    if stop - grid[-1] > 1e-9 * max(1.0, abs(stop)):
        grid = np.append(grid, stop)
    else:
        grid[-1] = stop
    return grid


@dataclass
class Trace:
    """A co-simulation result sampled at the communication points."""

    time: np.ndarray
    signals: dict[str, np.ndarray]
    inputs: np.ndarray  # (len(time), 3): delta, kappa_front, kappa_rear applied from each point on
    mode: str = ""
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # controller signals (demands, ...)
    failure: str | None = None  # set when the FMU refused a step; the arrays then stop there

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def state(self) -> np.ndarray:
        return np.column_stack([self.signals[n] for n in STATE_NAMES])


class Controller(Protocol):
    """Closed-loop input law: called at every communication point with the measured FMU outputs.

    It returns (delta, kappa_front, kappa_rear) to apply from that point on; an attribute `rates`
    (three input time derivatives, or None) makes the FMU ramp the inputs over the coming step.
    """

    def reset(self, t0: float, outputs: Mapping[str, float]) -> None: ...

    def __call__(self, t: float, outputs: Mapping[str, float]) -> tuple[float, float, float]: ...


class CoSimulator:
    """One FMU2Slave, reused across runs (fmi2Reset between them)."""

    def __init__(self, fmu: LoadedFmu | str | os.PathLike | None = None,
                 outputs: Sequence[str] = RECORDED_OUTPUTS, instance_name: str = "cosim") -> None:
        self.fmu = fmu if isinstance(fmu, LoadedFmu) else LoadedFmu.load(fmu)
        self.fmu.require(list(STATE_NAMES) + list(INPUT_NAMES) + list(outputs))
        self.outputs = tuple(outputs)
        self._instance = FmuInstance(self.fmu, CO_SIMULATION, name=instance_name)
        self._logger = self._instance.logger
        self._slave = self._instance.fmu_object
        self._used = False
        self.can_interpolate = bool(getattr(self._instance.interface, "canInterpolateInputs", False))
        vr = self.fmu.vr
        self._n_out = len(self.outputs)
        self._out_vr = (ctypes.c_uint * self._n_out)(*[vr[n] for n in self.outputs])
        self._out_buf = (ctypes.c_double * self._n_out)()
        self._state_idx = [self.outputs.index(n) for n in STATE_NAMES]
        self._in_vr = (ctypes.c_uint * 3)(*[vr[n] for n in INPUT_NAMES])
        self._in_buf = (ctypes.c_double * 3)()
        self._order = (ctypes.c_int * 3)(1, 1, 1)
        self._der_buf = (ctypes.c_double * 3)()
        s = self._slave
        self._c = s.component
        # the per-step calls go straight to fmpy's ctypes functions (the same C calls; the status is checked
        # here) unless fmpy logs the calls
        raw = getattr(s, "_functions", {}) if getattr(s, "fmiCallLogger", None) is None else {}
        self._set_real = raw.get("fmi2SetReal", s.fmi2SetReal)
        self._get_real = raw.get("fmi2GetReal", s.fmi2GetReal)
        self._do_step = raw.get("fmi2DoStep", s.fmi2DoStep)
        self._set_der = raw.get("fmi2SetRealInputDerivatives", s.fmi2SetRealInputDerivatives)

    # -- lifecycle
    def close(self) -> None:
        if self._instance is not None:
            try:
                self._instance.free()
            finally:
                self._instance = None
                self._slave = None

    def __enter__(self) -> "CoSimulator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self, parameters: Mapping[str, float | int | str], x0: Sequence[float], u0: Sequence[float],
               t0: float, t_stop: float) -> None:
        values = ParameterSet.from_mapping(self.fmu, dict(parameters))
        starts = {**dict(zip(STATE_NAMES, map(float, x0))), **dict(zip(INPUT_NAMES, map(float, u0)))}
        if self._used:
            self._instance.reset()
        self._used = True
        self._logger.clear()
        try:
            self._instance.initialize(values, starts, start_time=t0, stop_time=t_stop)
        except FmuError as exc:
            # the FMU's own message where it logged one, else the harness's check (e.g. a start value out of range)
            detail = self._logger.last_error() if self._logger.errors() else str(exc)
            raise FmuError(f"{self.fmu.path}: initializing the co-simulation: {detail}") from exc

    # -- per-step primitives (direct FMI calls on preallocated buffers)
    def _set_inputs(self, u0: float, u1: float, u2: float) -> None:
        b = self._in_buf
        b[0] = u0
        b[1] = u1
        b[2] = u2
        status = self._set_real(self._c, self._in_vr, 3, b)
        if status > 1:
            raise FMICallException("fmi2SetReal", status)

    def _read(self, row: np.ndarray) -> None:
        status = self._get_real(self._c, self._out_vr, self._n_out, self._out_buf)
        if status > 1:
            raise FMICallException("fmi2GetReal", status)
        row[:] = self._out_buf

    def _step(self, t: float, h: float) -> None:
        status = self._do_step(self._c, t, h, 1)
        if status > 1:
            raise FMICallException("fmi2DoStep", status)

    def _stopped_at(self, t: float) -> str:
        return f"the FMU stopped at t = {t:.6g} s: {self._logger.last_error()}"

    def _trace(self, time: np.ndarray, out: np.ndarray, inputs: np.ndarray, last: int, mode: str,
               failure: str | None, progress: Callable[[int], None] | None, extra: dict | None = None) -> Trace:
        """The run up to communication point `last` (the rest never happened), after the last progress tick."""
        if progress is not None:
            progress((len(time) - 1) - 64 * ((len(time) - 1) // 64))
        n = last + 1
        return Trace(time=time[:n].copy(), signals={name: out[:n, i].copy() for i, name in enumerate(self.outputs)},
                     inputs=inputs[:n].copy(), mode=mode, extra=extra or {}, failure=failure)

    # -- runs
    def open_loop(self, time: np.ndarray, inputs: np.ndarray, x0: Sequence[float],
                  parameters: Mapping[str, float | int | str] | None = None,
                  interpolate: bool = True, progress: Callable[[int], None] | None = None,
                  use_c: bool = True) -> Trace:
        """Replays inputs (len(time), 3) given at the communication points.

        interpolate: the FMU sees the inputs linearly interpolated between communication points
        (fmi2SetRealInputDerivatives, when the FMU can interpolate inputs); otherwise each is held.
        use_c: the loop runs in C (harness/fmi/replay.c: the same FMI calls, bitwise the same results);
        the Python loop below when False or when the kernel cannot drive this FMU.
        """
        time = np.asarray(time, dtype=float)
        inputs = np.ascontiguousarray(inputs, dtype=float)
        if time.ndim != 1 or len(time) < 2 or np.any(np.diff(time) <= 0):
            raise ValueError("time must be a strictly increasing grid of at least two points")
        if inputs.shape != (len(time), 3):
            raise ValueError(f"inputs must have shape ({len(time)}, 3), got {inputs.shape}")
        interpolate = interpolate and self.can_interpolate
        out = np.full((len(time), self._n_out), np.nan)
        self._start(parameters or {}, x0, inputs[0], time[0], time[-1])
        if use_c and self._replay_kernel(interpolate) is not None:
            last = self._open_loop_c(time, inputs, out, interpolate, progress)
            failure = None if last == len(time) - 1 else self._stopped_at(time[last])
            return self._trace(time, out, inputs, last, "open_loop", failure, progress)
        failure = None
        last = 0
        try:
            self._read(out[0])
            slopes = np.diff(inputs, axis=0) / np.diff(time)[:, None] if interpolate else None
            for k in range(len(time) - 1):
                h = time[k + 1] - time[k]
                if interpolate:
                    d = self._der_buf
                    d[0], d[1], d[2] = slopes[k]
                    status = self._set_der(self._c, self._in_vr, 3, self._order, d)
                    if status > 1:
                        raise FMICallException("fmi2SetRealInputDerivatives", status)
                self._step(time[k], h)
                u = inputs[k + 1]
                self._set_inputs(u[0], u[1], u[2])
                self._read(out[k + 1])
                last = k + 1
                if progress is not None and (k & 63) == 63:
                    progress(64)
        except FMICallException:
            failure = self._stopped_at(time[last])
        return self._trace(time, out, inputs, last, "open_loop", failure, progress)

    def _replay_kernel(self, interpolate: bool):
        """The C replay loop for this FMU, or None when it cannot drive it (then fmpy's loop runs);
        KernelError when the kernel itself is not built."""
        from harness.fmi import replay as frk
        if frk.unsupported_reason(self._slave, interpolate) is not None:
            return None
        if getattr(self, "_kernel", None) is None:
            self._kernel = frk.ReplayKernel(self._slave, list(self._in_vr), list(self._out_vr))
        return self._kernel

    def _open_loop_c(self, time: np.ndarray, inputs: np.ndarray, out: np.ndarray, interpolate: bool,
                     progress: Callable[[int], None] | None) -> int:
        """The open-loop replay in C; with a progress callback in chunks of 4096 steps, ticking the same
        64-step blocks as the Python loop. Returns the index of the last sampled point."""
        n = len(time)
        chunk = n - 1 if progress is None else 4096
        k0, done = 0, 0
        while True:
            k1 = min(k0 + chunk, n - 1)
            last, refused = self._kernel.run(time[k0:k1 + 1], inputs[k0:k1 + 1], out[k0:k1 + 1], interpolate,
                                             sample_first=k0 == 0)
            last += k0
            if progress is not None and last // 64 > done:
                progress(64 * (last // 64 - done))
                done = last // 64
            if refused is not None or last == n - 1:
                return last
            k0 = k1

    def closed_loop(self, time: np.ndarray, x0: Sequence[float], controller: Controller,
                    parameters: Mapping[str, float | int | str] | None = None,
                    progress: Callable[[int], None] | None = None) -> Trace:
        """Runs the FMU with `controller` computing the inputs at every communication point."""
        time = np.asarray(time, dtype=float)
        if time.ndim != 1 or len(time) < 2 or np.any(np.diff(time) <= 0):
            raise ValueError("time must be a strictly increasing grid of at least two points")
        out = np.full((len(time), self._n_out), np.nan)
        inputs = np.full((len(time), 3), np.nan)
        names = self.outputs
        # initial outputs with zero inputs, then the controller's first inputs
        self._start(parameters or {}, x0, (0.0, 0.0, 0.0), time[0], time[-1])
        failure = None
        last = 0
        try:
            self._read(out[0])
            meas = dict(zip(names, out[0].tolist()))
            controller.reset(float(time[0]), meas)
            u = controller(float(time[0]), meas)
            inputs[0] = u
            self._set_inputs(*u)
            self._read(out[0])
            d = self._der_buf
            for k in range(len(time) - 1):
                rates = getattr(controller, "rates", None)
                if rates is not None and self.can_interpolate:
                    d[0], d[1], d[2] = rates
                    status = self._set_der(self._c, self._in_vr, 3, self._order, d)
                    if status > 1:
                        raise FMICallException("fmi2SetRealInputDerivatives", status)
                self._step(time[k], time[k + 1] - time[k])
                row = out[k + 1]
                self._read(row)  # states at t_{k+1}; feedthrough outputs still with u_k
                meas = dict(zip(names, row.tolist()))
                u = controller(float(time[k + 1]), meas)
                inputs[k + 1] = u
                self._set_inputs(*u)
                self._read(row)  # feedthrough outputs with u_{k+1}
                last = k + 1
                if progress is not None and (k & 63) == 63:
                    progress(64)
        except FMICallException:
            failure = self._stopped_at(time[last])
        extra = {k: np.asarray(v[:last + 1], dtype=float) for k, v in getattr(controller, "log", {}).items()}
        return self._trace(time, out, inputs, last, "closed_loop", failure, progress, extra)


def simulate_cosimulation(fmu: LoadedFmu | str | os.PathLike | None, time: np.ndarray, inputs: np.ndarray,
                          x0: Sequence[float], parameters: Mapping[str, float | int | str] | None = None,
                          outputs: Sequence[str] = STATE_NAMES) -> np.ndarray:
    """One open-loop Co-Simulation run with inputs held over each step.

    time: communication points t_0 < t_1 < ... (variable steps allowed); inputs: array (len(time), 3)
    of (delta, kappa_front, kappa_rear), held over [t_k, t_{k+1}); returns array (len(time),
    len(outputs)) sampled at the communication points, each row with the inputs of that point set.
    Raises FmuError if the FMU refuses a step.
    """
    recorded = tuple(dict.fromkeys(tuple(STATE_NAMES) + tuple(outputs)))  # the master always records the states
    with CoSimulator(fmu, outputs=recorded, instance_name="cosim") as sim:
        trace = sim.open_loop(time, inputs, x0, parameters, interpolate=False)
        path = sim.fmu.path
    if trace.failure:
        raise FmuError(f"{path}: {trace.failure}")
    return np.column_stack([trace.signals[name] for name in outputs])


def resample_inputs(table, time: np.ndarray) -> np.ndarray:
    """The case's inputs (a crosscheck.Table) linearly interpolated onto the communication points."""
    t = table.time
    return np.column_stack([np.interp(time, t, table[n]) for n in INPUT_NAMES])


@dataclass
class SlipMapping:
    """Longitudinal acceleration demand -> longitudinal slips of the LT-CAR tires.

    The LT-CAR model takes the slips kappa_front, kappa_rear as inputs; a driver asks for an
    acceleration a_dem. The mapping inverts the tire's longitudinal characteristic linearised at zero
    slip, as a traction/brake controller would:

        F_x,total = m a_dem                      (demanded longitudinal force)
        traction (a_dem >= 0): all of it on the driven axle
        braking  (a_dem <  0): shared in proportion to the axle loads (ideal brake balance:
                                both axles then ask the same friction), or by brake_front_share
        kappa_i = F_x,i / (F_z,i  C_i),  C_i = d_x,i c_x,i b_x,i

    C_i is the slope d mu_x / d kappa at kappa = 0 of the paper's Magic Formula (D C B), a constant of
    the tire parameters; F_z,i is the axle load the FMU reported at this communication point (its
    `load_front`/`load_rear` outputs, so no model equation is evaluated here). Each slip is then
    clipped to +-kappa_limit, as ABS (braking) and traction control (driving) keep the wheel below the
    slip of peak friction; 0.1 by default. The linearisation under-predicts the slip needed near the
    friction limit; the driver's speed loop closes the remaining error.
    """

    m: float
    slope_front: float
    slope_rear: float
    driven_axle: str = "rear"
    kappa_limit: float = 0.1
    brake_front_share: float | None = None

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, float], driven_axle: str = "rear",
                        kappa_limit: float = 0.1, brake_front_share: float | None = None) -> "SlipMapping":
        p = parameters

        def slope(axle):
            return float(p[f"d_x_{axle}"]) * float(p[f"c_x_{axle}"]) * float(p[f"b_x_{axle}"])
        if driven_axle not in ("front", "rear", "all"):
            raise ValueError(f"driven_axle must be front, rear or all, got {driven_axle!r}")
        return cls(m=float(p["m"]), slope_front=slope("front"), slope_rear=slope("rear"),
                   driven_axle=driven_axle, kappa_limit=kappa_limit, brake_front_share=brake_front_share)

    def __call__(self, a_dem: float, load_front: float, load_rear: float) -> tuple[float, float]:
        force = self.m * a_dem
        lf = max(load_front, 1.0)
        lr = max(load_rear, 1.0)
        if force >= 0.0:
            if self.driven_axle == "front":
                ff, fr = force, 0.0
            elif self.driven_axle == "rear":
                ff, fr = 0.0, force
            else:
                ff, fr = force * lf / (lf + lr), force * lr / (lf + lr)
        else:
            share = self.brake_front_share if self.brake_front_share is not None else lf / (lf + lr)
            ff, fr = force * share, force * (1.0 - share)
        lim = self.kappa_limit
        kf = min(lim, max(-lim, ff / (lf * self.slope_front)))
        kr = min(lim, max(-lim, fr / (lr * self.slope_rear)))
        return kf, kr


# -- running a reference case

def case_grid(case, step: float = DEFAULT_STEP) -> np.ndarray:
    return communication_grid(case.start_time, case.stop_time, step)


def run_open_loop(sim: CoSimulator, case, parameters: Mapping[str, float | int | str], step: float = DEFAULT_STEP,
                  progress: Callable[[int], None] | None = None, interpolate: bool = True,
                  use_c: bool = True) -> Trace:
    """(a) Replays the case's _in.csv from the reference's state at StartTime (use_c: CoSimulator.open_loop)."""
    grid = case_grid(case, step)
    return sim.open_loop(grid, resample_inputs(case.inputs, grid), case.initial_state(), parameters,
                         interpolate=interpolate, progress=progress, use_c=use_c)


def run_closed_loop(sim: CoSimulator, case, parameters: Mapping[str, float | int | str], controller: Controller,
                    step: float = DEFAULT_STEP, progress: Callable[[int], None] | None = None) -> Trace:
    """(b) The controller (the driver with the slip mapping) drives the FMU from the reference's
    state at StartTime over the same time window as the reference."""
    return sim.closed_loop(case_grid(case, step), case.initial_state(), controller, parameters, progress=progress)


# -- closed loop: the reference's driver with the FMU in the loop

class DriverController:
    """The reference's driver (harness/driver.py) driving the FMU.

    At each communication point t_k the driver measures the FMU's rear contact point (x, y, psi,
    v = |(v_x, v_y)|, beta = atan2(v_y, v_x)) and returns its steering and acceleration demands:

    - steering: the demand goes to `delta` through the same rate-limited steering servo the
      reference car has (Driver.steering_rate: first order at gains.steer_servo, within
      +-gains.max_steer_rate): over [t_k, t_{k+1}] delta ramps at that rate (fmi2SetRealInputDerivatives),
      exactly as the reference integrates its steering-rate input between driver updates;
      with servo=False the demand is applied directly and held.
    - acceleration: mapped to kappa_front, kappa_rear by `SlipMapping` (slope of the tire at zero
      slip, loads measured by the FMU, slips clipped to +-gains.abs_slip like ABS/traction control).
    """

    def __init__(self, driver, mapping: SlipMapping, s_start: float, servo: bool = True) -> None:
        self.driver = driver
        self.mapping = mapping
        self.s_start = float(s_start)
        self.servo = servo
        self.delta = 0.0
        self._t_prev: float | None = None
        self.rates: tuple[float, float, float] | None = None
        names = ("delta_demand", "accel_demand", "station", "lateral_offset")
        self.log: dict[str, list[float]] = {n: [] for n in names}

    def reset(self, t0: float, outputs: Mapping[str, float]) -> None:
        self.driver.reset(self.s_start)
        self.delta = 0.0  # the starts are on straights, wheel straight
        self._t_prev = None
        for v in self.log.values():
            v.clear()

    def __call__(self, t: float, outputs: Mapping[str, float]) -> tuple[float, float, float]:
        d = self.driver
        vx, vy = outputs["v_x"], outputs["v_y"]
        v = math.hypot(vx, vy)
        beta = math.atan2(vy, max(vx, 0.1))
        dd = d.steering_demand(t, outputs["x"], outputs["y"], outputs["psi"], v, beta)
        s = d.station
        ad = d.acceleration_demand(t, s, v)
        if self.servo:
            if self._t_prev is not None:
                self.delta += self._rate * (t - self._t_prev)
            self._rate = d.steering_rate(dd, self.delta)
            self.rates = (self._rate, 0.0, 0.0)
        else:
            self.delta = dd
            self.rates = None
        self._t_prev = t
        kf, kr = self.mapping(ad, outputs["load_front"], outputs["load_rear"])
        log = self.log
        log["delta_demand"].append(dd)
        log["accel_demand"].append(ad)
        log["station"].append(s)
        log["lateral_offset"].append(d.lateral_offset)
        return self.delta, kf, kr


def path_from_reference(case, ds: float = 0.05):
    """A manoeuvres.RoadPath along the reference car's own trajectory (for cases that are not one of the
    documented manoeuvres: a user's imported trace, the synthetic test fixture), smoothed by the centreline
    spline at the trajectory's own noise level (the curvature of the raw samples is too rough to follow),
    with the speed it drove as the profile. Returns (path, speed profile, station at StartTime)."""
    from harness.centerline import smooth_open_path
    from harness.manoeuvres import SpeedProfile
    ref = case.reference
    pts = np.column_stack([ref["x"], ref["y"]])
    moved = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-3])   # standstill samples once
    try:
        path, s_pts = smooth_open_path(pts[moved], ds, description=f"the reference trajectory of {case.name}")
    except ValueError as exc:   # too few or no distinct points: the closed loop has no path to follow
        raise ValueError(f"case {case.name}: its reference trajectory ({int(moved.sum())} distinct positions) gives "
                         f"the closed-loop driver no path: {exc}") from None
    s_ref = np.interp(np.arange(len(pts)), np.flatnonzero(moved), s_pts)
    v = np.hypot(ref["v_x"], ref["v_y"])
    speed = SpeedProfile(path.s, np.interp(path.s, s_ref, v), f"the reference speed of {case.name}")
    return path, speed, float(np.interp(case.start_time, ref.time, s_ref))


def _stored_driver_gains(case, wheelbase: float):
    """The driver gains a case's provenance.json records (a generated case driven along its own trajectory),
    else the defaults; the wheelbase is the LT-CAR car's."""
    import json

    from harness import driver as driver_mod
    fields = driver_mod.DriverGains.__dataclass_fields__
    gains: dict = {}
    prov = case.directory / "provenance.json"
    if prov.is_file():
        try:
            stored = json.loads(prov.read_text()).get("driver_gains") or {}
        except (json.JSONDecodeError, AttributeError):
            stored = {}
        gains = {k: v for k, v in stored.items() if k in fields} if isinstance(stored, dict) else {}
    return driver_mod.DriverGains(**{**gains, "wheelbase": wheelbase})


def controller_for_case(case, car, step: float = DEFAULT_STEP, servo: bool = True) -> DriverController:
    """The closed-loop controller of a case: the reference's driver for its manoeuvre (harness/driver.py
    `driver_for`: the same gains, path, speed profile and traction limit), the car's slip mapping.
    A case that is not one of the documented manoeuvres (an imported trace, the synthetic test fixture) is
    driven along the reference's own smoothed trajectory and speed, with the driver gains its provenance
    records (else the defaults)."""
    from harness import driver as driver_mod
    from harness.case_manoeuvre import rebuild_manoeuvre
    man = rebuild_manoeuvre(case)   # the manoeuvre for the case's own car, checked against its provenance
    if man is not None:
        driver = driver_mod.driver_for(man)
        # the station of the reference's state at StartTime
        s0 = float(np.interp(case.start_time, case.reference.time, case.reference["station"]))
    else:
        path, speed, s0 = path_from_reference(case)
        driver = driver_mod.Driver(path, speed, _stored_driver_gains(case, car.parameters["a"] + car.parameters["b"]))
    _check_manoeuvre_matches(case, driver, s0)
    mapping = SlipMapping.from_parameters(car.parameters, car.driven_axle, kappa_limit=driver.gains.abs_slip)
    return DriverController(driver, mapping, s0, servo=servo)


def _check_manoeuvre_matches(case, driver, s0: float) -> None:
    """Refuses a closed loop whose path or speed profile is not the one the reference was driven on
    (a manoeuvre definition changed after the case was generated): the reference starts on the path,
    aligned with it, at the profile's speed."""
    from harness.crosscheck import CrossCheckError
    ref = case.reference
    x0, y0, psi0, vx0, vy0 = (float(np.interp(case.start_time, ref.time, ref[n])) for n in ("x", "y", "psi", "v_x", "v_y"))
    px, py = driver.path.position_at(s0)
    v_ref, v_prof = math.hypot(vx0, vy0), float(driver.speed.speed_at(s0))
    gap = math.hypot(float(px) - x0, float(py) - y0)
    if gap > 0.5 or abs(v_prof - v_ref) > 0.02 * v_ref + 0.05:
        raise CrossCheckError(ref.path, f"the reference starts at ({x0:.3f}, {y0:.3f}) m with {v_ref:.3f} m/s, but the "
                                        f"manoeuvre's path at station {s0:.2f} m is {gap:.3f} m away and its speed profile "
                                        f"asks {v_prof:.3f} m/s: harness/manoeuvres.py changed since the case was "
                                        f"generated (regenerate it with `python -m harness reference --case {case.name}`)",
                              column="v_x" if gap <= 0.5 else "x", row=2)
