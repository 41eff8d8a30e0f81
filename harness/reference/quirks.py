"""Measurements of the commonroad MB model's quirks and limits (`python -m harness reference --quirks`).

Each function drives a small manoeuvre and returns the figures quoted in reference_data/README.md:

- lift_off: a constant-radius circle with slowly rising speed until a wheel lifts (its load < 0);
- past_lift_off: the same run continued after lift-off (negative loads allowed): how unphysical it gets;
- wheel_lock: a -3 m/s^2 brake while cornering at 150 km/h, without and with the ABS-like release;
- label_mirroring: which labelled wheel carries the load in a left and a right turn;
- tire_shifts: the tire's zero-slip forces that LT-CAR's formula cannot have;
- start_transient: the wheel-load swing after init_mb's unsettled start (no `settle_vertical`);
- feasibility: the chicane at a_max above the family's 100 %, the DLC with a tighter driver, the
  handling track at the paper's 25 m/s.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from harness import manoeuvres as M
from harness.driver import gains_for
from harness.reference import mb


def _circle(radius: float, v0: float, accel: float, v_end: float, laps: float, name: str) -> M.Manoeuvre:
    path = M.circle_path(radius, laps=laps)
    return M.Manoeuvre(name=name, title=name, path=path, speed=M.ramp_speed(path, v0, accel, v_end),
                       s_stop=path.length - 5.0, sample_rate=20.0)


def lift_off(radius: float = 50.0) -> dict:
    m = _circle(radius, 14.0, 0.2, 30.0, 8.0, "lift_off")
    try:
        mb.simulate(m)
    except mb.ManoeuvreFailed as exc:
        p = mb.vehicle_parameters()
        fm = mb.to_fmu_frame(exc.states, p)
        v = np.hypot(fm["v_x"], fm["v_y"])
        a = v * fm["psi_dot"]
        return {"radius_m": radius, "message": str(exc), "a_lat_at_end_mps2": float(a[-1]), "v_at_end_mps": float(v[-1]),
                "min_wheel_load_before_N": float(mb.wheel_loads(exc.states, p).min(axis=1)[-2])}
    return {"radius_m": radius, "message": "no lift-off up to 30 m/s"}


def past_lift_off(radius: float = 50.0) -> dict:
    m = _circle(radius, 14.0, 0.2, 30.0, 8.0, "past_lift_off")
    p = mb.vehicle_parameters()
    try:
        run = mb.simulate(m, min_wheel_load=-math.inf, max_offset=3.0)
        states, t = run.states, run.t
        end = "completed"
    except mb.ManoeuvreFailed as exc:
        states, t = exc.states, exc.t
        end = str(exc)
    fz = mb.wheel_loads(states, p)
    fm = mb.to_fmu_frame(states, p)
    v = np.hypot(fm["v_x"], fm["v_y"])
    a = v * fm["psi_dot"]
    lifted = np.nonzero(fz.min(axis=1) < 0)[0]
    return {"radius_m": radius, "end": end, "first_negative_load_t_s": float(t[lifted[0]]) if len(lifted) else None,
            "min_wheel_load_N": float(fz.min()), "max_abs_a_lat_mps2": float(np.max(np.abs(a))),
            "a_lat_at_first_negative_load_mps2": float(a[lifted[0]]) if len(lifted) else None}


def wheel_lock(brake: float = 3.0, radius: float = 250.0, speed: float = 150 / 3.6) -> dict:
    """Constant speed onto an arc, then a constant brake demand from 150 m into the arc."""
    path = M.RoadPath.from_segments([M.straight(100.0), M.clothoid(60.0, 0.0, 1.0 / radius),
                                 M.Segment(400.0, 1.0 / radius, 1.0 / radius)])
    s_brake = 160.0 + 150.0
    v = np.where(path.s < s_brake, speed, np.sqrt(np.maximum(speed**2 - 2 * brake * (path.s - s_brake), 1.0)))
    prof = M.SpeedProfile(path.s, v, f"{speed:.2f} m/s, then -{brake} m/s^2 from station {s_brake} m")
    m = M.Manoeuvre(name="wheel_lock", title="brake in a turn", path=path, speed=prof, s_start=0.0,
                    s_stop=s_brake + 80.0, sample_rate=50.0)
    out = {"speed_mps": speed, "radius_m": radius, "brake_mps2": brake, "a_lat_mps2": speed**2 / radius}
    p = mb.vehicle_parameters()
    for label, gains in (("no_abs", replace(gains_for(m), abs_gain=0.0)), ("abs_like_release", gains_for(m))):
        try:
            run = mb.simulate(m, gains, max_brake_slip=1.01)
            sl, loads, t = run.wheel_slips, run.wheel_loads, run.t
            end = "completed"
        except mb.ManoeuvreFailed as exc:
            sl, loads, t = mb.wheel_slips(exc.states, p), mb.wheel_loads(exc.states, p), exc.t
            end = str(exc)
        i = np.unravel_index(int(np.argmin(sl)), sl.shape)
        out[label] = {"min_wheel_slip": float(sl.min()), "wheel_label": ("LF", "RF", "LR", "RR")[i[1]],
                      "t_s": float(t[i[0]]), "load_of_that_wheel_N": float(loads[i]), "end": end}
    return out


def label_mirroring() -> dict:
    out = {}
    for name, R in (("right_turn", 60.0), ("left_turn", -60.0)):
        path = M.RoadPath.from_segments([M.straight(20.0), M.clothoid(30.0, 0.0, 1.0 / R), M.Segment(150.0, 1.0 / R, 1.0 / R)])
        m = M.Manoeuvre(name=name, title=name, path=path, speed=M.constant_speed(path, 15.0), s_stop=190.0,
                        sample_rate=20.0)
        run = mb.simulate(m)
        fz = run.wheel_loads[-1]
        u = mb.wheel_ground_speeds(run.states[-1], mb.vehicle_parameters())
        out[name] = {"psi_dot_fmu_radps": float(run.fmu["psi_dot"][-1]),
                     "loads_N": dict(zip(("LF", "RF", "LR", "RR"), map(float, fz))),
                     "wheel_speeds_mps": dict(zip(("LF", "RF", "LR", "RR"), map(float, u)))}
    return out


def start_transient(speed: float = 20.0, seconds: float = 1.5) -> dict:
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
    p = mb.vehicle_parameters()
    out = {}
    for label, settle in (("init_mb", False), ("settled", True)):
        x = np.array(init_mb([0, 0, 0, speed, 0, 0, 0], p), float)
        if settle:
            x = mb.settle_vertical(x, p)
        def f(xx, uu):
            return np.array(vehicle_dynamics_mb(list(xx), uu, p))
        loads = []
        for _ in range(int(seconds / 2e-3)):
            loads.append(mb.wheel_loads(x, p))
            x = mb._rk4_step(f, x, [0.0, 0.0], 2e-3)
        loads = np.array(loads)
        out[label] = {"front_wheel_load_swing_N": float(loads[:, 0].max() - loads[:, 0].min()),
                      "rear_wheel_load_swing_N": float(loads[:, 2].max() - loads[:, 2].min())}
    return out


def feasibility() -> dict:
    out = {}
    for a100 in (7.0, 8.0):
        m = M.chicane(100, a_max_100=a100)
        try:
            run = mb.simulate(m)
            v = np.hypot(run.fmu["v_x"], run.fmu["v_y"])
            out[f"chicane_a_max_{a100:g}"] = {
                "result": "completed", "lateral_offset_max_m": float(np.abs(run.lateral_offset).max()),
                "a_lat_max_mps2": float(np.max(np.abs(v * run.fmu["psi_dot"]))),
                "min_wheel_load_N": float(run.wheel_loads.min()), "min_wheel_slip": float(run.wheel_slips.min())}
        except mb.ManoeuvreFailed as exc:
            out[f"chicane_a_max_{a100:g}"] = {"result": str(exc)}
    m = M.get_manoeuvre("dlc_080")
    for T in (0.5, 0.7):
        try:
            run = mb.simulate(m, replace(gains_for(m), preview_time=T))
            v = np.hypot(run.fmu["v_x"], run.fmu["v_y"])
            out[f"dlc_080_preview_{T:g}s"] = {
                "result": "completed", "lateral_offset_max_m": float(np.abs(run.lateral_offset).max()),
                "a_lat_max_mps2": float(np.max(np.abs(v * run.fmu["psi_dot"]))),
                "min_wheel_load_N": float(run.wheel_loads.min())}
        except mb.ManoeuvreFailed as exc:
            out[f"dlc_080_preview_{T:g}s"] = {"result": str(exc)}
    m = M.handling_track(M.TRACK_PAPER_SPEED)
    try:
        mb.simulate(m)
        out["handling_track_25mps"] = {"result": "completed"}
    except mb.ManoeuvreFailed as exc:
        out["handling_track_25mps"] = {"result": str(exc)}
    return out


def tire_shifts() -> dict:
    """commonroad tire terms without an LT-CAR counterpart, per unit load at the nominal wheel loads:
    the longitudinal force at zero slip (S_hx, and S_vx added inside the sine) and the lateral force
    at zero slip angle caused by longitudinal slip (S_vykappa)."""
    import vehiclemodels.utils.tire_model as tm

    from harness.tire_fit import nominal_wheel_loads
    p = mb.vehicle_parameters()
    out = {}
    for axle, Fz in nominal_wheel_loads(p).items():
        F0y, mu_y = tm.formula_lateral(0.0, 0.0, Fz, p.tire)
        fy = [abs(tm.formula_lateral_comb(s, 0.0, 0.0, mu_y, Fz, F0y, p.tire)) / Fz for s in np.linspace(-0.5, 0.5, 2001)]
        out[axle] = {"F_z_N": Fz, "F_x_at_zero_slip_per_load": tm.formula_longitudinal(0.0, 0.0, Fz, p.tire) / Fz,
                     "max_F_y_at_zero_slip_angle_per_load": max(fy)}
    return out


ALL = {"lift_off": lift_off, "past_lift_off": past_lift_off, "wheel_lock": wheel_lock,
       "label_mirroring": label_mirroring, "start_transient": start_transient, "feasibility": feasibility,
       "tire_shifts": tire_shifts}
