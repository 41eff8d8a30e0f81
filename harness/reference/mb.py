"""The commonroad `MB` multi-body model (any commonroad parameter set, harness/reference/vehicles.py;
default vehicle 2, BMW 320i) driven by the harness's driver.

commonroad-vehicle-models (BSD-3) implements the model in `vehiclemodels.vehicle_dynamics_mb`:
29 states, inputs u = (steering velocity of the front wheels [rad/s], longitudinal acceleration
[m/s^2]), reference point the centre of mass, ISO frames (x forward, y left, z up; left turns
positive). State layout (0-based):

    0 x, 1 y (position of the reference point)   2 delta (front road-wheel angle)   3 v_x   4 psi
    5 psi_dot   6 roll  7 roll rate  8 pitch  9 pitch rate  10 v_y  11 z  12 v_z (sprung mass)
    13-17 front unsprung: roll, roll rate, v_y, z, v_z   18-22 the same for the rear
    23-26 wheel spin (labelled LF, RF, LR, RR)   27, 28 compliant-joint lateral deflections

Quirks this module handles (each measured and reported by `detect_quirks`):

1. Left/right labels mirrored: the wheel labelled "LF" sits at y = -T/2 (the right side in ISO):
   its speed is (v_x + T_f/2 psi_dot) ..., so in a left turn "LF" is the outer wheel, with the higher
   load and wheel speed. The roll angles follow the same mirrored sign. Per-axle sums are unaffected;
   this module pairs every wheel's speed with its own load and never uses the labels' sides.
2. A lifted wheel gets a negative load (tire spring in tension, no clipping), and with it a force of
   the opposite sign. Axle loads are reported as the model's sums; negative wheel loads are counted.
3. No ABS: a large brake demand locks the unloaded inner front wheel (slip -> 1). The driver's
   brake limit and the ABS-like release of the brake demand (`DriverGains.abs_slip`, applied here to
   the single acceleration input) keep slips moderate; the largest slip of a run is reported.
4. The model mutates its state argument (negative wheel speeds are zeroed in place) and clamps the
   inputs (steering rate +-0.4 rad/s, acceleration to 11.5 m/s^2 and above v_switch = 7.319 m/s to
   11.5 v_switch / v); we pass copies and feed demands inside those limits.
5. The longitudinal Magic Formula adds its vertical shift S_vx inside the sine; with S_hx the force at
   zero slip is -0.28 % (front) / +0.22 % (rear) of the nominal load; the lateral force carries a
   kappa-induced part S_vykappa, up to 2.9 % of F_z at zero slip angle (quirks.tire_shifts).
6. init_mb's start is not a static equilibrium (the sprung mass at z = 0, 1.7 cm off); we settle
   pitch and heave first (`settle_vertical`).
7. Stiff: estimated from the parameters, the wheel-spin modes reach about -4500/v 1/s
   (R_w^2 F_z p_kx1 / (I_y_w v)) and the tire vertical and roll modes about 70 rad/s; a fixed-step
   RK4 of 2 ms is then stable above about 3.3 m/s and, measured against LSODA (`integrator_check`),
   accurate to fractions of a millimetre.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import metadata
from typing import Callable

import numpy as np

try:
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError("the reference traces need the PyPI package commonroad-vehicle-models "
                      "(pip install commonroad-vehicle-models)") from exc

from harness.driver import Driver, DriverGains
from harness.manoeuvres import Manoeuvre

G = 9.81  # the MB model's own gravity constant
N_STATES = 29
VEHICLE_ID = 2                                  # the default reference car
VEHICLE_NAME = "BMW 320i (commonroad vehicle 2)"
SETTLE_RESIDUAL = 1e-9  # largest vertical acceleration [m/s^2, rad/s^2] accepted as the static equilibrium


def package_version() -> str:
    try:
        return metadata.version("commonroad-vehicle-models")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "unknown"


def vehicle_parameters(vehicle: str | int | None = None):
    """The commonroad parameter set of vehicle 1, 2 (default) or 3, or of a parameter file."""
    from harness.reference.vehicles import load_vehicle
    return load_vehicle(vehicle).p


def parameters_for(manoeuvre: Manoeuvre):
    """The parameter set of the commonroad car a manoeuvre is laid out for (by its car's name)."""
    from harness.reference.vehicles import vehicle_of_car
    return vehicle_of_car(manoeuvre.car.name).p


# ------------------------------------------------------------------------------- per-wheel quantities


def wheel_loads(x: np.ndarray, p) -> np.ndarray:
    """Vertical tire forces (F_z) of the wheels labelled LF, RF, LR, RR [N], as the model computes them
    (negative = a lifted wheel pulled down by its tire spring). Works on one state or rows of states."""
    x = np.asarray(x, float)
    c = np.cos
    s = np.sin
    lf = (x[..., 16] + p.R_w * (c(x[..., 13]) - 1) - 0.5 * p.T_f * s(x[..., 13])) * p.K_zt
    rf = (x[..., 16] + p.R_w * (c(x[..., 13]) - 1) + 0.5 * p.T_f * s(x[..., 13])) * p.K_zt
    lr = (x[..., 21] + p.R_w * (c(x[..., 18]) - 1) - 0.5 * p.T_r * s(x[..., 18])) * p.K_zt
    rr = (x[..., 21] + p.R_w * (c(x[..., 18]) - 1) + 0.5 * p.T_r * s(x[..., 18])) * p.K_zt
    return np.stack([lf, rf, lr, rr], axis=-1)


def wheel_ground_speeds(x: np.ndarray, p) -> np.ndarray:
    """Speeds of the wheel centres along the wheel headings (the model's u_w), LF, RF, LR, RR [m/s]."""
    x = np.asarray(x, float)
    d = x[..., 2]
    lf = (x[..., 3] + 0.5 * p.T_f * x[..., 5]) * np.cos(d) + (x[..., 10] + p.a * x[..., 5]) * np.sin(d)
    rf = (x[..., 3] - 0.5 * p.T_f * x[..., 5]) * np.cos(d) + (x[..., 10] + p.a * x[..., 5]) * np.sin(d)
    lr = x[..., 3] + 0.5 * p.T_r * x[..., 5]
    rr = x[..., 3] - 0.5 * p.T_r * x[..., 5]
    return np.maximum(np.stack([lf, rf, lr, rr], axis=-1), 0.0)


def wheel_slips(x: np.ndarray, p) -> np.ndarray:
    """Longitudinal slip of each wheel in the FMU's convention, kappa = (R_w omega - u_w) / u_w
    (> 0 traction, < 0 braking; the MB model's own s = 1 - R_w omega / u_w is -kappa)."""
    x = np.asarray(x, float)
    u = wheel_ground_speeds(x, p)
    omega = x[..., 23:27]
    return (p.R_w * omega - u) / np.maximum(u, 1e-3)


def axle_slips(x: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    """(kappa_front, kappa_rear): per axle, the load-weighted mean of its two wheels' slips (weights are
    the wheel loads clipped at zero, so a lifted wheel does not count)."""
    k = wheel_slips(x, p)
    w = np.maximum(wheel_loads(x, p), 0.0)

    def avg(i, j):
        ws = w[..., i] + w[..., j]
        return np.where(ws > 0, (w[..., i] * k[..., i] + w[..., j] * k[..., j]) / np.maximum(ws, 1e-9),
                        0.5 * (k[..., i] + k[..., j]))
    return avg(0, 1), avg(2, 3)


# ------------------------------------------------------------------------------ frame conversion


def to_fmu_frame(x: np.ndarray, p) -> dict[str, np.ndarray]:
    """The LT-CAR FMU's states of the MB state(s) x (see harness/reference/convert.py)."""
    from harness.reference.convert import iso_cog_to_ned_rear
    x = np.asarray(x, float)
    return iso_cog_to_ned_rear(x[..., 0], x[..., 1], x[..., 4], x[..., 3], x[..., 10], x[..., 5], x[..., 2], p.b)


def initial_state(manoeuvre: Manoeuvre, p) -> np.ndarray:
    """MB state at the manoeuvre's start: rear contact point on the path, aligned with it, at the
    profile speed, straight running (the starts are on straights)."""
    from harness.reference.convert import ned_rear_to_iso_cog_pose
    xr, yr, psi, v = manoeuvre.initial_pose()
    Xc, Yc, psi_iso = ned_rear_to_iso_cog_pose(xr, yr, psi, p.b)
    return settle_vertical(np.array(init_mb([Xc, Yc, 0.0, v, psi_iso, 0.0, 0.0], p), float), p)


# states of the vertical equilibrium: pitch, sprung z, front and rear unsprung z; and their accelerations
_VERTICAL = (8, 11, 16, 21)
_VERTICAL_ACC = (9, 12, 17, 22)


def settle_vertical(x0: np.ndarray, p) -> np.ndarray:
    """Puts pitch and heave of the sprung and unsprung masses at their static equilibrium.

    Quirk: init_mb starts the sprung mass at z = 0, about 1.7 cm from its equilibrium, so an unsettled
    start shakes the wheel loads by about +-300 N for a second. Solves f = 0 for the vertical
    accelerations instead (straight running, zero inputs). Convergence is judged by the residual
    (largest vertical acceleration below SETTLE_RESIDUAL), not by fsolve's status: on vehicle 3 fsolve
    reports ier 5 ("not making good progress") at a residual of 3.6e-15 (dlc_080 start), i.e. at the solution."""
    from scipy.optimize import fsolve
    x0 = np.asarray(x0, float).copy()

    def res(z):
        x = x0.copy()
        x[list(_VERTICAL)] = z
        f = np.array(vehicle_dynamics_mb(list(x), [0.0, 0.0], p))
        return f[list(_VERTICAL_ACC)]
    z, info, ier, msg = fsolve(res, x0[list(_VERTICAL)], full_output=True, xtol=1e-13)
    residual = float(np.max(np.abs(res(z))))
    if not (np.all(np.isfinite(z)) and residual <= SETTLE_RESIDUAL):
        raise RuntimeError(f"MB static equilibrium not found: largest vertical acceleration {residual:.3g} after "
                           f"fsolve (status {ier}: {msg.strip()})")
    x0[list(_VERTICAL)] = z
    return x0


# ----------------------------------------------------------------------------------- simulation


@dataclass
class MBRun:
    """Samples of one reference run (FMU frame), with the MB states and the driver's demands."""

    manoeuvre: Manoeuvre
    gains: DriverGains
    dt: float
    t: np.ndarray
    states: np.ndarray               # (n, 29) MB states
    fmu: dict[str, np.ndarray]       # x, y, psi, v_x, v_y, psi_dot, delta in the FMU frame
    station: np.ndarray
    lateral_offset: np.ndarray
    delta_demand: np.ndarray
    accel_demand: np.ndarray
    accel_input: np.ndarray          # after the ABS-like release
    kappa_front: np.ndarray
    kappa_rear: np.ndarray
    wheel_loads: np.ndarray          # (n, 4) LF, RF, LR, RR as labelled
    wheel_slips: np.ndarray          # (n, 4)
    extra: dict = field(default_factory=dict)

    @property
    def load_front(self) -> np.ndarray:
        return self.wheel_loads[:, 0] + self.wheel_loads[:, 1]

    @property
    def load_rear(self) -> np.ndarray:
        return self.wheel_loads[:, 2] + self.wheel_loads[:, 3]


class ManoeuvreFailed(RuntimeError):
    """The driver lost the car (or the model failed) before the end of the manoeuvre.

    `t` and `states` hold the samples recorded up to the failure (for diagnosis)."""

    def __init__(self, message: str, t=None, states=None):
        super().__init__(message)
        self.t = np.asarray(t if t is not None else [])
        self.states = np.asarray(states if states is not None else [])


def _rk4_step(f: Callable, x: np.ndarray, u: list, dt: float) -> np.ndarray:
    k1 = f(x, u)
    k2 = f(x + 0.5 * dt * k1, u)
    k3 = f(x + 0.5 * dt * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def simulate(manoeuvre: Manoeuvre, gains: DriverGains | None = None, dt: float = 2e-3,
             driver_rate: float = 100.0, progress: Callable[[float], None] | None = None,
             max_offset: float = 4.0, t_max: float | None = None, min_wheel_load: float = 0.0,
             max_brake_slip: float = 0.5, method: str = "rk4", rtol: float = 1e-8, p=None) -> MBRun:
    """Drives the MB model through the manoeuvre with the driver, fixed-step RK4.

    The driver runs at `driver_rate` [Hz] (inputs held in between), samples are taken at the
    manoeuvre's sample_rate. `method` "rk4" steps RK4 at dt; any scipy solve_ivp method name (e.g.
    "LSODA", "Radau") integrates each driver period with it instead (rtol, atol = rtol; used to check
    the RK4 results). Raises ManoeuvreFailed if the car leaves the path by more than
    `max_offset` metres, stops, produces non-finite states, lifts a wheel (load below
    `min_wheel_load`: past lift-off the model's negative loads reverse the tire forces and its motion
    is no longer physical) or locks one (brake slip beyond `max_brake_slip`). `p` is the commonroad
    parameter set (default: that of the manoeuvre's car, by name); the traction limit is the manoeuvre's car's.
    """
    p = parameters_for(manoeuvre) if p is None else p
    gains = gains or gains_for(manoeuvre)
    driver = Driver(manoeuvre.path, manoeuvre.speed, gains, drive_limit=manoeuvre.car.drive_limit)
    x = initial_state(manoeuvre, p)
    n_sub = int(round(1.0 / (driver_rate * dt)))
    n_sample = int(round(1.0 / (manoeuvre.sample_rate * dt)))
    if n_sub < 1 or n_sample < 1 or n_sample % n_sub:
        raise ValueError(f"dt {dt} s must divide the driver period and the driver period the sample period")

    def f(xx, uu):
        return np.array(vehicle_dynamics_mb(list(xx), uu, p))

    driver.reset(manoeuvre.s_start)
    expected = manoeuvre.speed.time_at(manoeuvre.s_stop) - manoeuvre.speed.time_at(manoeuvre.s_start)
    t_max = t_max if t_max is not None else 1.5 * expected + 5.0
    rows = {k: [] for k in ("t", "x", "st", "off", "dd", "ad", "ai")}
    extra = {"driver_rate": driver_rate}
    k = 0
    t = 0.0
    u = [0.0, 0.0]
    dd = ad = ai = 0.0
    s_now = s_prev_raw = manoeuvre.s_start
    laps = 0.0

    def fail(msg: str):
        return ManoeuvreFailed(msg, rows["t"], rows["x"])

    while True:
        if k % n_sub == 0:
            fm = to_fmu_frame(x, p)
            beta = math.atan2(float(fm["v_y"]), max(float(fm["v_x"]), 0.1))
            v = math.hypot(float(fm["v_x"]), float(fm["v_y"]))
            # the pose only: the driver estimates the yaw rate itself, as with any plant in the loop
            dd = driver.steering_demand(t, float(fm["x"]), float(fm["y"]), float(fm["psi"]), v, beta)
            s_raw, e_now = driver.station, driver.lateral_offset
            if manoeuvre.path.closed:  # count laps: the driver's station wraps at the path length
                L = manoeuvre.path.length
                if s_raw - s_prev_raw < -0.5 * L:
                    laps += L
                elif s_raw - s_prev_raw > 0.5 * L:
                    laps -= L
            s_prev_raw = s_raw
            s_now = s_raw + laps
            ad = driver.acceleration_demand(t, s_now, v)
            ai = ad
            if ad < 0.0:  # ABS-like release: the largest brake slip of the four wheels
                slip = float(np.max(-wheel_slips(x, p)))
                ai = ad * driver.abs_factor(slip)
            # MB's steering angle is ISO (left positive): delta_iso = -delta_fmu
            u = [-driver.steering_rate(dd, float(fm["delta"])), ai]
            if not np.all(np.isfinite(x)):
                raise fail(f"{manoeuvre.name}: non-finite MB state at t = {t:.2f} s")
            if abs(e_now) > max_offset:
                raise fail(f"{manoeuvre.name}: the car left the path by {e_now:+.2f} m at t = {t:.2f} s, "
                                      f"station {s_now:.1f} m, v = {v:.2f} m/s")
            if v < 1.0:
                raise fail(f"{manoeuvre.name}: the car stopped at t = {t:.2f} s")
            fz = wheel_loads(x, p)
            if fz.min() < min_wheel_load:
                raise fail(f"{manoeuvre.name}: a wheel lifted at t = {t:.2f} s (load {fz.min():.0f} N on the wheel "
                           f"labelled {('LF', 'RF', 'LR', 'RR')[int(np.argmin(fz))]}), station {s_now:.1f} m, "
                           f"v = {v:.2f} m/s, a_lat = {v * float(fm['psi_dot']):.2f} m/s^2")
            slip_min = float(wheel_slips(x, p).min())
            if slip_min < -max_brake_slip:
                raise fail(f"{manoeuvre.name}: a wheel locked at t = {t:.2f} s (slip {slip_min:.3f}), "
                           f"station {s_now:.1f} m")
        if k % n_sample == 0:
            rows["t"].append(t)
            rows["x"].append(x.copy())
            rows["st"].append(s_now)
            rows["off"].append(driver.lateral_offset)
            rows["dd"].append(dd)
            rows["ad"].append(ad)
            rows["ai"].append(ai)
            if progress is not None:
                progress(s_now)
            if s_now >= manoeuvre.s_stop:
                break
            if t > t_max:
                raise fail(f"{manoeuvre.name}: not at the end after {t:.1f} s (station {s_now:.1f} m)")
        if method == "rk4":
            x = _rk4_step(f, x, u, dt)
            k += 1
        else:
            from scipy.integrate import solve_ivp
            sol = solve_ivp(lambda tt, xx, u=u: f(xx, u), (t, t + n_sub * dt), x, method=method, rtol=rtol, atol=rtol)
            if not sol.success:
                raise fail(f"{manoeuvre.name}: {method} failed at t = {t:.3f} s: {sol.message}")
            x = sol.y[:, -1]
            k += n_sub
        t = k * dt
    states = np.array(rows["x"])
    fm = to_fmu_frame(states, p)
    kf, kr = axle_slips(states, p)
    # station/offset of the stored samples from the full projection (the driver's are at its rate)
    st, off = manoeuvre.path.project_many(fm["x"], fm["y"], manoeuvre.s_start)
    return MBRun(manoeuvre=manoeuvre, gains=gains, dt=dt, t=np.array(rows["t"]), states=states, fmu=fm,
                 station=st, lateral_offset=off, delta_demand=np.array(rows["dd"]),
                 accel_demand=np.array(rows["ad"]), accel_input=np.array(rows["ai"]),
                 kappa_front=kf, kappa_rear=kr, wheel_loads=wheel_loads(states, p),
                 wheel_slips=wheel_slips(states, p), extra=extra)


def gains_for(manoeuvre: Manoeuvre) -> DriverGains:
    """The driver gains of the reference for this manoeuvre (harness.driver.gains_for)."""
    from harness.driver import gains_for as _gains_for
    return _gains_for(manoeuvre)


def integrator_check(manoeuvre: Manoeuvre, steps=(5e-4, 1e-3, 2e-3, 5e-3), reference_method: str = "LSODA",
                     rtol: float = 1e-8, p=None) -> list[dict]:
    """Drives the manoeuvre with RK4 at each step and with a scipy solver at rtol, and returns per RK4
    step the largest deviation from the scipy run (position, v_y, psi_dot, front load) and wall times."""
    import time
    t0 = time.perf_counter()
    ref = simulate(manoeuvre, dt=1e-3, method=reference_method, rtol=rtol, p=p)
    rows = [{"method": f"{reference_method} rtol {rtol:g}", "wall_s": time.perf_counter() - t0}]
    for dt in steps:
        t0 = time.perf_counter()
        try:
            run = simulate(manoeuvre, dt=dt, p=p)
        except (ManoeuvreFailed, ValueError) as exc:
            rows.append({"method": f"RK4 {dt * 1e3:g} ms", "error": str(exc)})
            continue
        n = min(len(run.t), len(ref.t))
        rows.append({
            "method": f"RK4 {dt * 1e3:g} ms", "wall_s": time.perf_counter() - t0,
            "position_m": float(np.max(np.hypot(run.fmu["x"][:n] - ref.fmu["x"][:n], run.fmu["y"][:n] - ref.fmu["y"][:n]))),
            "v_y_mps": float(np.max(np.abs(run.fmu["v_y"][:n] - ref.fmu["v_y"][:n]))),
            "psi_dot_radps": float(np.max(np.abs(run.fmu["psi_dot"][:n] - ref.fmu["psi_dot"][:n]))),
            "load_front_N": float(np.max(np.abs(run.load_front[:n] - ref.load_front[:n]))),
        })
    return rows
