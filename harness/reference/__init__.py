"""Reference traces: the commonroad MB model driven through the documented manoeuvres, converted to the
LT-CAR FMU's frames and written in the FMI cross-check layout under reference_data/<case>/.

    generate_case("dlc_080")            -> simulates and writes reference_data/dlc_080/ (vehicle 2, BMW 320i)
    generate_case("dlc_080", vehicle=load_vehicle("1"))
                                        -> reference_data/dlc_080_ford_escort/ (the Escort's case)
    write_case(run, directory)          -> the files of one run (atomically, file by file)

Files of a case (see harness/crosscheck.py for the reader):
    <case>_in.csv     time, delta, kappa_front, kappa_rear   (the FMU's inputs from the trace)
    <case>_ref.csv    time, x, y, psi, v_x, v_y, psi_dot, load_front, load_rear, station, lateral_offset
    <case>_ref.opt    StartTime, StopTime, StepSize, RelTol
    thresholds.json   pass/fail bounds per mode and signal
    provenance.json   generator, vehicle, integrator, driver gains, measured quirks (machine-readable)
    ReadMe.md         the same for people, with the command that regenerates the case
"""
from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Callable

import numpy as np

from harness.crosscheck import REFERENCE_DIR, atomic_write_text, format_csv
from harness.manoeuvres import CASE_NAMES, Manoeuvre, case_name, get_manoeuvre, split_case_name, validate_case_name

IN_COLUMNS = ("time", "delta", "kappa_front", "kappa_rear")
REF_COLUMNS = ("time", "x", "y", "psi", "v_x", "v_y", "psi_dot", "load_front", "load_rear", "station",
               "lateral_offset")
CSV_FORMAT = "%.9g"
COMMUNICATION_STEP = 0.01
REL_TOL = 1e-6


def case_directory(name: str, root: str | Path = REFERENCE_DIR) -> Path:
    return Path(root) / validate_case_name(name)


# ----------------------------------------------------------------------------------- thresholds


# the car the thresholds were first set for (commonroad vehicle 2): the scaled bounds equal theirs for it
BASE_WEIGHT_N = 1093.2952334674046 * 9.81   # m g of the BMW 320i
LOAD_SCALED = ("load_front", "load_rear")


def thresholds_for(m: Manoeuvre, weight: float = BASE_WEIGHT_N) -> dict:
    """Pass/fail bounds of the LT-CAR FMU (the car's fitted preset) against this reference.

    Set from what a rigid single-track car can be expected to share with a suspended four-wheel one,
    revised once after the first validation run (documented in reference_data/README.md):
    - closed loop (the same driver on the FMU): path, speeds and yaw rate; for the chicane about 1.5x
      the paper's Adams bar (path 0.2 m, v_x 0.36 m/s, v_y 0.22 m/s, reached there only after the
      optimisation of a later issue);
    - open loop (replay of the inputs): no position bound, since a replay integrates every model
      difference into a drifting position; speeds, yaw rate and loads only;
    - axle loads: LT-CAR's load transfer is instantaneous, the MB's follows its pitch dynamics (it
      rises over about 0.2 s and overshoots), so the maximum error allows that transient; the correlation is bounded
      only where the loads vary with the longitudinal acceleration (the chicane); at constant speed
      the MB's axle loads vary by a few hundred newtons through roll-pitch coupling that LT-CAR has
      not, and only their error is bounded.

    Which bounds depend on the car: the manoeuvre fixes the path, the speeds and the lateral
    accelerations (the same for every car, the DLC lanes scale with its width), so path, v_x, v_y and
    psi_dot bounds and the load correlations are car-independent; axle-load errors scale with the
    car's weight `weight` = m g [N] (bound = BMW bound x weight / BASE_WEIGHT_N, rounded to 1 N).
    """
    kind = m.name.split("_")[0]
    if kind == "chicane":
        closed = {"path_error": {"rms": 0.15, "max": 0.3}, "v_x": {"rms": 0.25, "max": 0.5},
                  "v_y": {"rms": 0.15, "max": 0.35}, "psi_dot": {"rms": 0.02, "max": 0.05},
                  "load_front": {"rms": 300.0, "max": 1200.0}, "load_rear": {"rms": 300.0, "max": 1200.0},
                  "load_front_correlation": {"min": 0.9}, "load_rear_correlation": {"min": 0.9}}
        opened = {"v_x": {"rms": 0.5, "max": 1.0}, "v_y": {"rms": 0.15, "max": 0.4},
                  "psi_dot": {"rms": 0.02, "max": 0.06},
                  "load_front": {"rms": 300.0, "max": 1200.0}, "load_rear": {"rms": 300.0, "max": 1200.0},
                  "load_front_correlation": {"min": 0.9}, "load_rear_correlation": {"min": 0.9}}
    else:
        closed = {"path_error": {"rms": 0.15, "max": 0.3}, "v_x": {"rms": 0.25, "max": 0.5},
                  "v_y": {"rms": 0.15, "max": 0.3}, "psi_dot": {"rms": 0.02, "max": 0.05},
                  "load_front": {"rms": 200.0, "max": 600.0}, "load_rear": {"rms": 200.0, "max": 600.0}}
        opened = {"v_x": {"rms": 1.5, "max": 2.5}, "v_y": {"rms": 0.2, "max": 0.5},
                  "psi_dot": {"rms": 0.02, "max": 0.05},
                  "load_front": {"rms": 200.0, "max": 600.0}, "load_rear": {"rms": 200.0, "max": 600.0}}
    if not (weight > 0 and np.isfinite(weight)):
        raise ValueError(f"weight must be a positive number of newtons, got {weight!r}")
    scale = weight / BASE_WEIGHT_N
    for bounds in (closed, opened):
        for sig in LOAD_SCALED:
            bounds[sig] = {k: float(round(v * scale)) for k, v in bounds[sig].items()}
    car = m.car.name
    return {"car": car,
            "notes": (f"Bounds for the LT-CAR FMU (preset {car}) against this reference; rationale in "
                      "reference_data/README.md. Each number bounds the RMS and the maximum error unless given "
                      "as rms/max; *_correlation is a lower bound on the Pearson correlation with the reference. "
                      "Path, v_x, v_y, psi_dot and the correlations are car-independent (the manoeuvre fixes path, "
                      "speeds and lateral accelerations); the axle-load errors scale with the car's weight "
                      f"(x {scale:.4f} of the bounds set for the BMW 320i, m g = {BASE_WEIGHT_N:.0f} N)."),
            "_scaling": {"car_independent": ["path_error", "v_x", "v_y", "psi_dot", "load_front_correlation",
                                             "load_rear_correlation"],
                         "scaled_with_weight": list(LOAD_SCALED), "weight_N": float(weight),
                         "base_weight_N": BASE_WEIGHT_N, "factor": float(scale)},
            "closed_loop": closed, "open_loop": opened}


# --------------------------------------------------------------------------------------- writing


def _measured(run, p) -> dict:
    """Figures of the run (quirks and tracking), all measured on the stored samples."""
    fm = run.fmu
    v = np.hypot(fm["v_x"], fm["v_y"])
    v_ref = run.manoeuvre.speed.speed_at(run.station)
    a_prof = run.manoeuvre.speed.acceleration_at(run.station)
    a_drive = np.array([run.manoeuvre.car.drive_limit(float(vv)) for vv in v])
    delta = fm["delta"]
    rate = np.diff(delta) / np.diff(run.t)
    brake = run.accel_demand < 0
    released = brake & (run.accel_input > run.accel_demand + 1e-9)
    loads = run.wheel_loads
    labels = ("LF", "RF", "LR", "RR")
    sl = run.wheel_slips
    i_min = np.unravel_index(int(np.argmin(loads)), loads.shape)
    i_slip = np.unravel_index(int(np.argmin(sl)), sl.shape)
    a_lat = v * fm["psi_dot"]
    # mirrored labels: the wheel labelled left is on the outside (right in ISO) of a left turn
    turning_left = fm["psi_dot"] < -0.05   # FMU: negative = left turn
    turning_right = fm["psi_dot"] > 0.05
    lf_minus_rf_left = float(np.mean(loads[turning_left, 0] - loads[turning_left, 1])) if turning_left.any() else None
    lf_minus_rf_right = float(np.mean(loads[turning_right, 0] - loads[turning_right, 1])) if turning_right.any() else None
    return {
        "duration_s": float(run.t[-1]),
        "samples": int(len(run.t)),
        "lateral_offset_m": {"rms": float(np.sqrt(np.mean(run.lateral_offset**2))),
                             "max_abs": float(np.max(np.abs(run.lateral_offset)))},
        "speed_error_mps": {"rms": float(np.sqrt(np.mean((v - v_ref) ** 2))), "max_abs": float(np.max(np.abs(v - v_ref)))},
        "speed_mps": {"min": float(v.min()), "max": float(v.max())},
        "profile_acceleration_above_drive_limit_samples": int(np.sum(a_prof > a_drive + 1e-12)),
        "profile_acceleration_to_drive_limit_max_ratio": float(np.max(a_prof / a_drive)),
        "lateral_acceleration_mps2_max_abs": float(np.max(np.abs(a_lat))),
        "steering_angle_rad": {"min": float(delta.min()), "max": float(delta.max())},
        "steering_rate_radps_max_abs": float(np.max(np.abs(rate))),
        "acceleration_demand_mps2": {"min": float(run.accel_demand.min()), "max": float(run.accel_demand.max())},
        "abs_release_fraction_of_braking": float(released.sum() / max(brake.sum(), 1)),
        "wheel_load_N_min": {"value": float(loads[i_min]), "wheel_label": labels[i_min[1]], "t": float(run.t[i_min[0]])},
        "negative_wheel_load_samples": int(np.sum(np.any(loads < 0, axis=1))),
        "wheel_slip": {"min": float(sl.min()), "max": float(sl.max()), "min_wheel_label": labels[i_slip[1]],
                       "min_t": float(run.t[i_slip[0]])},
        "axle_slip": {"front_min": float(run.kappa_front.min()), "front_max": float(run.kappa_front.max()),
                      "rear_min": float(run.kappa_rear.min()), "rear_max": float(run.kappa_rear.max())},
        "load_LF_minus_RF_N": {"in_left_turns": lf_minus_rf_left, "in_right_turns": lf_minus_rf_right},
        "axle_load_N": {"front_min": float(run.load_front.min()), "front_max": float(run.load_front.max()),
                        "rear_min": float(run.load_rear.min()), "rear_max": float(run.load_rear.max()),
                        "static_total": float(p.m * 9.81)},
    }


def path_check(m: Manoeuvre) -> dict:
    """Figures of the manoeuvre's path and speed profile that `validate` recomputes and compares (the
    descriptions alone would miss a changed constant that the text does not print)."""
    path, sp = m.path, m.speed
    return {"path": {"length_m": float(path.length), "x_end_m": float(path.x[-1]), "y_end_m": float(path.y[-1]),
                     "kappa_max_abs": float(np.max(np.abs(path.kappa))), "samples": int(len(path.s))},
            "speed_profile": {"v_min": float(sp.v.min()), "v_max": float(sp.v.max()),
                              "v_mean": float(np.mean(sp.v)),
                              "time_start_to_stop_s": float(sp.time_at(m.s_stop) - sp.time_at(m.s_start))}}


def provenance(run, vehicle=None) -> dict:
    from harness.reference.mb import package_version
    from harness.reference.vehicles import vehicle_of_car
    vehicle = vehicle if vehicle is not None else vehicle_of_car(run.manoeuvre.car.name)
    p = vehicle.p
    m = run.manoeuvre
    keys = ("l", "w", "m", "m_s", "m_uf", "m_ur", "a", "b", "h_cg", "h_s", "I_z", "I_Phi_s", "I_y_s", "I_xz_s", "T_f", "T_r",
            "R_w", "I_y_w", "K_zt", "K_sf", "K_sr", "K_sdf", "K_sdr", "T_sb", "T_se")
    return {
        "case": m.name,
        "title": m.title,
        "generator": {"package": "commonroad-vehicle-models", "version": package_version(),
                      "model": "vehicle_dynamics_mb (multi-body, 29 states)", "vehicle_id": vehicle.vehicle_id,
                      "vehicle": vehicle.title, "vehicle_source": vehicle.source,
                      "vehicle_source_sha256": vehicle.source_sha256,
                      "python": platform.python_version(), "numpy": np.__version__},
        "car": m.car.as_dict(),
        "vehicle_parameters": {**{k: float(getattr(p, k)) for k in keys},
                               "longitudinal": {k: float(getattr(p.longitudinal, k)) for k in
                                                ("a_max", "v_switch", "v_max", "v_min")},
                               "steering": {k: float(getattr(p.steering, k)) for k in ("min", "max", "v_min", "v_max")}},
        "integrator": {"method": "classical RK4, fixed step", "step_s": run.dt,
                       "driver_rate_Hz": run.extra.get("driver_rate", 100.0), "sample_rate_Hz": m.sample_rate},
        "driver_gains": run.gains.as_dict(),
        "path": m.path.description,
        "speed_profile": m.speed.description,
        "notes": m.notes,
        "manoeuvre_parameters": m.parameters,
        "stations_m": {"start": m.s_start, "stop": m.s_stop},
        "check": path_check(m),
        "command": command(m.name, vehicle, run.dt),
        "measured": _measured(run, p),
    }


def command(name: str, vehicle, dt: float | None = None) -> str:
    """The command that regenerates a case (the manoeuvre's name without the car suffix, --vehicle, and the
    RK4 step where it is not the default)."""
    base, _ = split_case_name(name)
    step = f" --step {dt:g}" if dt is not None and dt != DEFAULT_STEP else ""
    if vehicle.vehicle_id == 2:
        return f".venv/bin/python -m harness reference --case {base}{step}"
    return (f".venv/bin/python -m harness reference --case {base} --vehicle {vehicle.vehicle_id or vehicle.source}"
            f"{step}")


def _fmt(x, nd=3):
    if x is None:
        return "n/a"
    return f"{x:.{nd}g}" if abs(x) < 1e4 else f"{x:.0f}"


def readme(run, prov: dict, thresholds: dict) -> str:
    m = run.manoeuvre
    me = prov["measured"]
    g = prov["generator"]
    rows = []
    for mode in ("closed_loop", "open_loop"):
        for sig, b in thresholds[mode].items():
            if isinstance(b, dict):
                txt = ", ".join(f"{k} {v:g}" for k, v in b.items())
            else:
                txt = f"{b:g}"
            rows.append(f"| {mode} | {sig} | {txt} |")
    vp = prov["vehicle_parameters"]
    gains = "\n".join(f"| {k} | {v:g} |" for k, v in prov["driver_gains"].items())
    return f"""# {m.title} (`{m.name}`)

Reference trace of the commonroad **MB** multi-body model ({g['package']} {g['version']}, BSD-3;
{g['vehicle']}), driven by the harness's closed-loop driver (`harness/driver.py`) and
converted to the LT-CAR FMU's frames. Regenerate with

    {prov['command']}

## Manoeuvre
- Path: {m.path.description}
- Speed profile: {m.speed.description}. {m.notes}
- Driven from station {m.s_start:g} m to {m.s_stop:.1f} m ({me['duration_s']:.2f} s, {me['samples']} samples at {m.sample_rate:g} Hz).
- Geometry and profiles: `harness/manoeuvres.py` (`get_manoeuvre("{m.name}", car)`), laid out for this car:
  width {m.car.width:g} m (ISO 3888-1 cones), driver wheelbase {m.car.wheelbase:g} m, powertrain limit
  {m.car.drive_a_max:g} m/s^2 up to {m.car.drive_v_switch:g} m/s and {m.car.drive_a_max:g} x {m.car.drive_v_switch:g} / v above,
  braking clamp {m.car.brake_a_max:g} m/s^2, top speed {m.car.v_max:g} m/s, {m.car.driven_axle}-wheel drive
  (`provenance.json` "car"; `validate` rebuilds the manoeuvre from it and refuses a mismatch).

## Files
- `{m.name}_in.csv`: {', '.join(IN_COLUMNS)}. delta is the MB front road-wheel angle (both wheels), sign
  flipped to the FMU's (positive right); kappa_front/kappa_rear are per axle the load-weighted means of the
  two wheels' slips (R_w omega - u_w) / u_w (positive traction), weights = wheel loads clipped at 0.
- `{m.name}_ref.csv`: {', '.join(REF_COLUMNS)}. Pose and body velocities of the **rear contact point** in
  north-east-down (x = commonroad x, y = -commonroad y, psi = -commonroad psi), v_y = -(v_y,CG) - b psi_dot
  with b = {vp['b']:g} m, psi_dot positive right; loads are the sums of the model's wheel loads per axle
  (positive N); station and lateral_offset (positive right) of the rear contact point on the path.
- `{m.name}_ref.opt`: StartTime 0, StopTime {run.t[-1]:.2f}, StepSize {COMMUNICATION_STEP:g} (communication step), RelTol {REL_TOL:g}.
- `thresholds.json` (below) and `provenance.json` (everything on this page, machine-readable).

## Generator
- Model `vehicle_dynamics_mb`, inputs steering rate (from the driver's steering-angle demand through a
  servo of bandwidth {prov['driver_gains']['steer_servo']:g} 1/s, limited to {prov['driver_gains']['max_steer_rate']:g} rad/s) and
  longitudinal acceleration (the driver's demand, released ABS-like when a wheel's brake slip passes
  {prov['driver_gains']['abs_slip']:g}).
- Integrator: {prov['integrator']['method']}, step {run.dt*1e3:g} ms; driver at {prov['integrator']['driver_rate_Hz']:g} Hz (inputs held).
- Vehicle parameters (commonroad names): m {vp['m']:.2f} kg (sprung {vp['m_s']:.2f}), a {vp['a']:.4f} m, b {vp['b']:.4f} m,
  h_cg {vp['h_cg']:.4f} m, I_z {vp['I_z']:.1f} kg m^2, I_xz {vp['I_xz_s']:g}, track {vp['T_f']:.3f}/{vp['T_r']:.3f} m,
  R_w {vp['R_w']:g} m, brake split front {vp['T_sb']:g}, drive split front {vp['T_se']:g} ({m.car.driven_axle}-wheel drive).
  All of them: `provenance.json`.

### Driver gains
| gain | value |
|---|---|
{gains}

## Measured on this trace
| quantity | value |
|---|---|
| path tracking: lateral offset RMS / max | {_fmt(me['lateral_offset_m']['rms'])} / {_fmt(me['lateral_offset_m']['max_abs'])} m |
| speed tracking error RMS / max | {_fmt(me['speed_error_mps']['rms'])} / {_fmt(me['speed_error_mps']['max_abs'])} m/s |
| speed range | {me['speed_mps']['min']:.2f} .. {me['speed_mps']['max']:.2f} m/s |
| profile samples asking more than the car's drive limit | {me['profile_acceleration_above_drive_limit_samples']} (largest ratio {me['profile_acceleration_to_drive_limit_max_ratio']:.2f}) |
| max lateral acceleration (v psi_dot) | {_fmt(me['lateral_acceleration_mps2_max_abs'])} m/s^2 |
| steering angle range / max rate | {_fmt(me['steering_angle_rad']['min'])} .. {_fmt(me['steering_angle_rad']['max'])} rad / {_fmt(me['steering_rate_radps_max_abs'])} rad/s |
| acceleration demand range | {_fmt(me['acceleration_demand_mps2']['min'])} .. {_fmt(me['acceleration_demand_mps2']['max'])} m/s^2 |
| share of braking samples with ABS-like release | {me['abs_release_fraction_of_braking']*100:.1f} % |
| smallest wheel load | {me['wheel_load_N_min']['value']:.0f} N (wheel labelled {me['wheel_load_N_min']['wheel_label']}, t = {me['wheel_load_N_min']['t']:.2f} s) |
| samples with a negative wheel load | {me['negative_wheel_load_samples']} |
| wheel slip range | {me['wheel_slip']['min']:.4f} .. {me['wheel_slip']['max']:.4f} (min on {me['wheel_slip']['min_wheel_label']} at {me['wheel_slip']['min_t']:.2f} s) |
| axle slip front / rear | {me['axle_slip']['front_min']:.4f} .. {me['axle_slip']['front_max']:.4f} / {me['axle_slip']['rear_min']:.4f} .. {me['axle_slip']['rear_max']:.4f} |
| load LF - RF in left / right turns (label mirroring) | {_fmt(me['load_LF_minus_RF_N']['in_left_turns'])} / {_fmt(me['load_LF_minus_RF_N']['in_right_turns'])} N |
| axle loads front / rear | {me['axle_load_N']['front_min']:.0f} .. {me['axle_load_N']['front_max']:.0f} / {me['axle_load_N']['rear_min']:.0f} .. {me['axle_load_N']['rear_max']:.0f} N (m g = {me['axle_load_N']['static_total']:.0f} N) |

## Validation thresholds (`thresholds.json`)
Bounds for the LT-CAR FMU with preset `{thresholds['car']}` (requirements, not results; the rationale is in
`reference_data/README.md`). Path, speed and yaw-rate bounds and the load correlations are car-independent;
the axle-load bounds scale with the car's weight (x {thresholds['_scaling']['factor']:.4f} of the BMW 320i's). Each number bounds both the RMS and the maximum error unless split into
rms/max; `*_correlation` is a lower bound on the Pearson correlation of the axle load with the
reference's. Open loop has no position bound (a replay integrates any model difference into position).

| mode | signal | bound |
|---|---|---|
{chr(10).join(rows)}
"""


def write_case(run, directory: Path, vehicle=None) -> list[Path]:
    """Writes the case files of an MBRun into `directory` (each file atomically); `vehicle` is the
    ReferenceVehicle driven (default: the commonroad car of the manoeuvre's car name)."""
    from harness.reference.vehicles import vehicle_of_car
    vehicle = vehicle if vehicle is not None else vehicle_of_car(run.manoeuvre.car.name)
    m = run.manoeuvre
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    fm = run.fmu
    t = np.round(run.t, 9)
    files = []
    ins = [t, fm["delta"], run.kappa_front, run.kappa_rear]
    refs = [t, fm["x"], fm["y"], fm["psi"], fm["v_x"], fm["v_y"], fm["psi_dot"], run.load_front, run.load_rear,
            run.station, run.lateral_offset]
    for cols in (ins, refs):
        if not all(np.all(np.isfinite(c)) for c in cols):
            raise RuntimeError(f"{m.name}: non-finite values in the trace; nothing written")
    th = thresholds_for(m, float(vehicle.p.m) * 9.81)
    prov = provenance(run, vehicle)
    contents = {
        f"{m.name}_in.csv": format_csv(IN_COLUMNS, ins, CSV_FORMAT),
        f"{m.name}_ref.csv": format_csv(REF_COLUMNS, refs, CSV_FORMAT),
        f"{m.name}_ref.opt": (f"StartTime, 0\nStopTime, {t[-1]:.9g}\nStepSize, {COMMUNICATION_STEP:g}\n"
                              f"RelTol, {REL_TOL:g}\n"),
        "thresholds.json": json.dumps(th, indent=1) + "\n",
        "provenance.json": json.dumps(prov, indent=1, default=float) + "\n",
        "ReadMe.md": readme(run, prov, th),
    }
    for name, text in contents.items():
        atomic_write_text(directory / name, text)
        files.append(directory / name)
    return files


DEFAULT_STEP = 2e-3  # RK4 step [s]: see `python -m harness reference --case dlc_080 --check-integrator`


def generate_case(name: str, root: str | Path = REFERENCE_DIR, progress: bool = True,
                  dt: float = DEFAULT_STEP, vehicle=None) -> tuple[object, list[Path]]:
    """Simulates manoeuvre `name` (dlc_080, ...) with `vehicle` (a ReferenceVehicle; default commonroad
    vehicle 2) and writes the case under root/<case name> (the manoeuvre's name, with the car's name as
    suffix for cars other than the BMW). Returns (run, files)."""
    from harness.reference import mb
    from harness.reference.vehicles import load_vehicle
    vehicle = vehicle if vehicle is not None else load_vehicle()
    base, suffix = split_case_name(name)
    if suffix is not None and suffix != vehicle.name:
        raise ValueError(f"case {name!r} is for car {suffix!r}, not {vehicle.name!r}")
    m = get_manoeuvre(case_name(base, vehicle.car), vehicle.car)
    bar = None
    cb: Callable[[float], None] | None = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(m.s_stop - m.s_start), desc=name, unit="m", leave=True)

        last = [m.s_start]   # the station the bar last moved at

        def cb(s):
            step = int(s - last[0])
            if step > 0:
                bar.update(step)
                last[0] += step
    try:
        run = mb.simulate(m, mb.gains_for(m), dt=dt, progress=cb, p=vehicle.p)
    finally:
        if bar is not None:
            bar.close()
    files = write_case(run, Path(root) / m.name, vehicle)
    return run, files


__all__ = ["CASE_NAMES", "generate_case", "write_case", "thresholds_for", "provenance", "case_directory"]
