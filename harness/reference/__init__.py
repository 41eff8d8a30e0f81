"""Reference traces: the commonroad MB model driven through the documented manoeuvres, converted to the
LT-CAR FMU's frames and written in the FMI cross-check layout under reference_data/<case>/.

    generate_case("dlc_080")            -> simulates and writes reference_data/dlc_080/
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
from harness.manoeuvres import CASE_NAMES, Manoeuvre, get_manoeuvre, validate_case_name

IN_COLUMNS = ("time", "delta", "kappa_front", "kappa_rear")
REF_COLUMNS = ("time", "x", "y", "psi", "v_x", "v_y", "psi_dot", "load_front", "load_rear", "station",
               "lateral_offset")
CSV_FORMAT = "%.9g"
COMMUNICATION_STEP = 0.01
REL_TOL = 1e-6


def case_directory(name: str, root: str | Path = REFERENCE_DIR) -> Path:
    return Path(root) / validate_case_name(name)


# ----------------------------------------------------------------------------------- thresholds


def thresholds_for(m: Manoeuvre) -> dict:
    """Pass/fail bounds of the LT-CAR FMU (preset bmw320i) against this reference.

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
    return {"car": "bmw320i",
            "notes": ("Bounds for the LT-CAR FMU (preset bmw320i) against this reference; rationale in "
                      "reference_data/README.md. Each number bounds the RMS and the maximum error unless given "
                      "as rms/max; *_correlation is a lower bound on the Pearson correlation with the reference."),
            "closed_loop": closed, "open_loop": opened}


# --------------------------------------------------------------------------------------- writing


def _measured(run) -> dict:
    """Figures of the run (quirks and tracking), all measured on the stored samples."""
    from harness.reference.mb import vehicle_parameters
    p = vehicle_parameters()
    fm = run.fmu
    v = np.hypot(fm["v_x"], fm["v_y"])
    v_ref = run.manoeuvre.speed.speed_at(run.station)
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


def provenance(run) -> dict:
    from harness.reference.mb import VEHICLE_ID, VEHICLE_NAME, package_version, vehicle_parameters
    p = vehicle_parameters()
    m = run.manoeuvre
    keys = ("m", "m_s", "m_uf", "m_ur", "a", "b", "h_cg", "h_s", "I_z", "I_Phi_s", "I_y_s", "I_xz_s", "T_f", "T_r",
            "R_w", "I_y_w", "K_zt", "K_sf", "K_sr", "K_sdf", "K_sdr", "T_sb", "T_se")
    return {
        "case": m.name,
        "title": m.title,
        "generator": {"package": "commonroad-vehicle-models", "version": package_version(),
                      "model": "vehicle_dynamics_mb (multi-body, 29 states)", "vehicle_id": VEHICLE_ID,
                      "vehicle": VEHICLE_NAME, "python": platform.python_version(), "numpy": np.__version__},
        "vehicle_parameters": {k: float(getattr(p, k)) for k in keys},
        "integrator": {"method": "classical RK4, fixed step", "step_s": run.dt,
                       "driver_rate_Hz": run.extra.get("driver_rate", 100.0), "sample_rate_Hz": m.sample_rate},
        "driver_gains": run.gains.as_dict(),
        "path": m.path.description,
        "speed_profile": m.speed.description,
        "notes": m.notes,
        "manoeuvre_parameters": m.parameters,
        "stations_m": {"start": m.s_start, "stop": m.s_stop},
        "command": f".venv/bin/python -m harness reference --case {m.name}",
        "measured": _measured(run),
    }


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

Reference trace of the commonroad **MB** multi-body model ({g['package']} {g['version']}, BSD-3; vehicle
{g['vehicle_id']}: {g['vehicle']}), driven by the harness's closed-loop driver (`harness/driver.py`) and
converted to the LT-CAR FMU's frames. Regenerate with

    {prov['command']}

## Manoeuvre
- Path: {m.path.description}
- Speed profile: {m.speed.description}. {m.notes}
- Driven from station {m.s_start:g} m to {m.s_stop:.1f} m ({me['duration_s']:.2f} s, {me['samples']} samples at {m.sample_rate:g} Hz).
- Geometry and profiles: `harness/manoeuvres.py` (`get_manoeuvre("{m.name}")`).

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
  R_w {vp['R_w']:g} m, brake split front {vp['T_sb']:g}, drive split front {vp['T_se']:g} (rear-wheel drive).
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
`reference_data/README.md`). Each number bounds both the RMS and the maximum error unless split into
rms/max; `*_correlation` is a lower bound on the Pearson correlation of the axle load with the
reference's. Open loop has no position bound (a replay integrates any model difference into position).

| mode | signal | bound |
|---|---|---|
{chr(10).join(rows)}
"""


def write_case(run, directory: Path) -> list[Path]:
    """Writes the case files of an MBRun into `directory` (each file atomically)."""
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
    th = thresholds_for(m)
    prov = provenance(run)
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
                  dt: float = DEFAULT_STEP) -> tuple[object, list[Path]]:
    """Simulates case `name` and writes its files under root/name. Returns (run, files)."""
    from harness.reference import mb
    m = get_manoeuvre(name)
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
        run = mb.simulate(m, mb.gains_for(m), dt=dt, progress=cb)
    finally:
        if bar is not None:
            bar.close()
    files = write_case(run, Path(root) / m.name)
    return run, files


__all__ = ["CASE_NAMES", "generate_case", "write_case", "thresholds_for", "provenance", "case_directory"]
