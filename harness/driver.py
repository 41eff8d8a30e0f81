"""The closed-loop test driver: path tracking through the steering angle, speed tracking through the
longitudinal acceleration. Actuator-agnostic: it returns a *desired* front road-wheel steering angle
and a *desired* longitudinal acceleration; each plant maps them to its own inputs (the commonroad MB
reference to a steering rate and its acceleration input, harness/reference/mb.py; the FMU in the
loop to delta and a longitudinal slip).

Frames are the FMU's (docs/model.md): pose of the rear contact point in north-east-down, psi and
delta positive for a right turn, lateral offsets positive to the right of the path.

Steering law (a single-point preview driver in path coordinates, with curvature feedforward):
    s, e      station and lateral offset of the rear contact point (e positive right of the path)
    e_chi     course error: direction of the rear contact point's velocity, psi + beta, minus the path
              heading at s (on the path, that velocity is tangent to it)
    L_p       preview distance max(preview_min, preview_time * v)
    e_p       = e + L_p sin(e_chi), the offset predicted L_p ahead
    c         = kappa_path(s + v * feedforward_time) - 2 e_p / L_p^2    (curvature asked of the rear point)
    delta_des = atan(wheelbase * c) + understeer_gradient * v^2 * c - k_yaw (psi_dot - v kappa_path(s)),
clipped to +-max_steer (the yaw-rate term damps the car's own yaw motion, e.g. when braking makes it
oversteer).
psi_dot is the plant's yaw rate if it is passed, else the driver's own estimate from the headings of
successive calls (the references use the estimate, so a plant in the loop needs to give its pose and
speed only). For a kinematic car, without the yaw term, the law gives e'' + (2 / T_p) e' + (2 / T_p^2) e
= 0 (T_p = preview_time): a damping ratio of 0.71 and a natural frequency sqrt(2) / T_p whatever the
speed. Speed law:
    a_des = a_profile(s + v * speed_lead_time) + k_speed * (v_profile(s) - v)
clipped to [-max_brake, max_drive(v)] and rate-limited to max_jerk.
The limits play the part of a test driver in a car with ABS: he never asks more braking than the
tires give (max_brake), moves the pedals no faster than max_jerk and turns the wheel no faster than
max_steer_rate; a plant without ABS releases the brake demand by `abs_factor` of its largest wheel
brake slip (the MB reference does).

Each manoeuvre carries the gains it is driven with (`Manoeuvre.driver`, overrides of the defaults):
`driver_for(manoeuvre)` builds the driver of its reference trace, for any plant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from harness.manoeuvres import Manoeuvre, RoadPath, SpeedProfile


@dataclass(frozen=True)
class DriverGains:
    """Gains and limits of the driver (SI units; angles are road-wheel angles in rad)."""

    wheelbase: float = 2.5789            # m: a + b of the car driven (default commonroad vehicle 2; gains_for: the car's)
    preview_time: float = 0.9            # s: preview distance per unit speed (sets the tracking bandwidth)
    preview_min: float = 4.0             # m: shortest preview distance
    feedforward_time: float = 0.3        # s: the path curvature is read this far ahead (steering/yaw lag)
    understeer_gradient: float = 0.0     # rad s^2/m: steady-state steer per lateral acceleration (feedforward)
    k_yaw: float = 0.3                   # rad/(rad/s): steer against the yaw rate in excess of v kappa_path
    k_speed: float = 1.5                 # 1/s: speed-error gain
    speed_lead_time: float = 0.1         # s: the acceleration feedforward is read this far ahead (jerk-limited pedal)
    max_steer: float = 0.35              # rad: steering angle limit of the driver
    max_steer_rate: float = 0.4          # rad/s: steering rate limit (= commonroad vehicle 2's actuator limit)
    max_brake: float = 6.0               # m/s^2: largest deceleration asked (ABS-like limit)
    max_drive: float = 4.0               # m/s^2: largest acceleration asked (also capped by drive_limit(v))
    max_jerk: float = 30.0               # m/s^3: how fast the acceleration demand may change (pedal rate)
    steer_servo: float = 25.0            # 1/s: bandwidth of the steering servo that plants with a rate input use
    abs_slip: float = 0.08               # -: wheel slip at which an ABS-like plant mapping starts releasing the brake
    abs_gain: float = 8.0                # -: brake release per unit slip beyond abs_slip (plant mapping)

    def __post_init__(self) -> None:
        for name in ("wheelbase", "preview_time", "preview_min", "k_speed", "max_steer", "max_steer_rate",
                     "max_brake", "max_drive", "max_jerk", "steer_servo", "abs_slip"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"driver gain {name} must be a positive number, got {v!r}")
        for name in ("understeer_gradient", "k_yaw", "feedforward_time", "speed_lead_time", "abs_gain"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"driver gain {name} must be a finite number, got {v!r}")

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class Driver:
    """Tracks `path` at the speed `speed` (a profile over station).

    Keeps the last station as the seed of the next path projection, so call it along a trajectory
    (or call `reset`). `drive_limit(v)`, if given, further caps the acceleration asked at speed v.
    """

    path: RoadPath
    speed: SpeedProfile
    gains: DriverGains = field(default_factory=DriverGains)
    drive_limit: Callable[[float], float] | None = None
    station: float | None = None
    lateral_offset: float = 0.0
    _last: tuple[float, float] | None = None  # (t, psi) of the previous steering call
    _last_a: tuple[float, float] | None = None  # (t, demand) of the previous acceleration call
    # scalar look-ups on cached lists (bit for bit the numpy results, several times cheaper per step);
    # False: every query through numpy, as before (kept for benchmarks/bench_validation.py)
    fast: bool = True

    def reset(self, station: float | None = None) -> None:
        self.station = station
        self._last = None
        self._last_a = None

    def with_gains(self, **changes) -> "Driver":
        return Driver(self.path, self.speed, replace(self.gains, **changes), self.drive_limit, fast=self.fast)

    # -- measurements
    def locate(self, x: float, y: float) -> tuple[float, float]:
        """(station, lateral offset) of the rear contact point; updates the driver's memory."""
        if self.fast:
            s, e = self.path.project(x, y, self.station)
        else:
            s, e = self.path.project_numpy(x, y, self.station)
        self.station, self.lateral_offset = s, e
        return s, e

    # -- laws
    def steering_demand(self, t: float, x: float, y: float, psi: float, v: float, beta: float = 0.0,
                        psi_dot: float | None = None) -> float:
        """Desired front road-wheel steering angle [rad] (positive right) for the rear contact point at
        (x, y) with heading psi, speed v and side slip beta = atan(v_y / v_x).

        The yaw-rate term uses `psi_dot` if given, else the driver's own estimate from the headings of
        successive calls (psi difference over t difference; none at the first call after `reset`):
        the references are generated that way, so a plant in the loop needs to give the pose only."""
        if self.fast:
            return self._steering_demand_fast(t, x, y, psi, v, beta, psi_dot)
        g = self.gains
        if psi_dot is None:
            if self._last is not None and t > self._last[0]:
                psi_dot = math.remainder(psi - self._last[1], 2.0 * math.pi) / (t - self._last[0])
        self._last = (float(t), float(psi))
        s, e = self.locate(x, y)
        v = max(float(v), 0.1)
        L_p = max(g.preview_min, g.preview_time * v)
        e_chi = math.remainder(psi + beta - float(self.path.heading_at(s)), 2.0 * math.pi)
        e_p = e + L_p * math.sin(e_chi)
        c = float(self.path.curvature_at(s + v * g.feedforward_time)) - 2.0 * e_p / (L_p * L_p)
        delta = math.atan(g.wheelbase * c) + g.understeer_gradient * v * v * c
        if g.k_yaw and psi_dot is not None:
            delta -= g.k_yaw * (psi_dot - v * float(self.path.curvature_at(s)))
        return float(np.clip(delta, -g.max_steer, g.max_steer))

    def _steering_demand_fast(self, t: float, x: float, y: float, psi: float, v: float, beta: float,
                              psi_dot: float | None) -> float:
        # steering_demand's arithmetic, operation for operation, on floats instead of numpy scalars
        g = self.gains
        path = self.path
        if psi_dot is None:
            if self._last is not None and t > self._last[0]:
                psi_dot = math.remainder(psi - self._last[1], 2.0 * math.pi) / (t - self._last[0])
        self._last = (float(t), float(psi))
        s, e, psi_s, kappa_s = path.project_full(x, y, self.station)  # locate(), plus the path at s
        self.station, self.lateral_offset = s, e
        v = max(float(v), 0.1)
        L_p = max(g.preview_min, g.preview_time * v)
        e_chi = math.remainder(psi + beta - psi_s, 2.0 * math.pi)
        e_p = e + L_p * math.sin(e_chi)
        c = path.curvature_at1(s + v * g.feedforward_time) - 2.0 * e_p / (L_p * L_p)
        delta = math.atan(g.wheelbase * c) + g.understeer_gradient * v * v * c
        if g.k_yaw and psi_dot is not None:
            delta -= g.k_yaw * (psi_dot - v * kappa_s)
        return float(min(max(delta, -g.max_steer), g.max_steer))

    def acceleration_demand(self, t: float, station: float, v: float) -> float:
        """Desired longitudinal acceleration [m/s^2] at `station` and speed v.

        The demand changes at most max_jerk per second between successive calls (the first call after
        `reset` is not limited), like a driver's foot on the pedals."""
        g = self.gains
        if self.fast:
            return self._acceleration_demand_fast(t, station, v)
        a_ff = float(self.speed.acceleration_at(station + max(v, 0.0) * g.speed_lead_time))
        a = a_ff + g.k_speed * (float(self.speed.speed_at(station)) - v)
        hi = g.max_drive if self.drive_limit is None else min(g.max_drive, self.drive_limit(max(v, 0.1)))
        a = float(np.clip(a, -g.max_brake, hi))
        if self._last_a is not None and t > self._last_a[0]:
            step = g.max_jerk * (t - self._last_a[0])
            a = float(np.clip(a, self._last_a[1] - step, self._last_a[1] + step))
        self._last_a = (float(t), a)
        return a

    def _acceleration_demand_fast(self, t: float, station: float, v: float) -> float:
        g = self.gains
        sp = self.speed
        a_ff = sp.acceleration_at1(station + max(v, 0.0) * g.speed_lead_time)
        a = a_ff + g.k_speed * (sp.speed_at1(station) - v)
        hi = g.max_drive if self.drive_limit is None else min(g.max_drive, self.drive_limit(max(v, 0.1)))
        a = float(min(max(a, -g.max_brake), hi))
        if self._last_a is not None and t > self._last_a[0]:
            step = g.max_jerk * (t - self._last_a[0])
            a = float(min(max(a, self._last_a[1] - step), self._last_a[1] + step))
        self._last_a = (float(t), a)
        return a

    # -- helpers for plants with rate-limited steering
    def steering_rate(self, delta_desired: float, delta: float) -> float:
        """Steering rate [rad/s] of a first-order servo towards the demand, within +-max_steer_rate."""
        g = self.gains
        r = g.steer_servo * (delta_desired - delta)
        if self.fast:
            return float(min(max(r, -g.max_steer_rate), g.max_steer_rate))
        return float(np.clip(r, -g.max_steer_rate, g.max_steer_rate))

    def abs_factor(self, brake_slip: float) -> float:
        """Fraction of the brake demand an ABS-like plant mapping passes, given the largest wheel brake
        slip (positive, braking) of the car: 1 below abs_slip, falling by abs_gain per unit slip beyond."""
        g = self.gains
        return float(np.clip(1.0 - g.abs_gain * (brake_slip - g.abs_slip), 0.0, 1.0))


def car_gains(manoeuvre: Manoeuvre) -> dict:
    """The gains the car driven sets: the wheelbase of the steering feedforward, the steering-rate limit
    (the car's actuator clamp) and the largest braking asked (the driver's 6 m/s^2, or less if the car's
    brake clamp is lower)."""
    car = manoeuvre.car
    return {"wheelbase": car.wheelbase, "max_steer_rate": car.max_steer_rate,
            "max_brake": min(DriverGains.max_brake, car.brake_a_max)}


def gains_for(manoeuvre: Manoeuvre, **changes) -> DriverGains:
    """The driver gains a manoeuvre is driven with: the car's (car_gains), then the manoeuvre's `driver`
    overrides, then `changes`."""
    return DriverGains(**{**car_gains(manoeuvre), **manoeuvre.driver, **changes})


def driver_for(manoeuvre: Manoeuvre, **changes) -> Driver:
    """The driver of the reference traces for this manoeuvre: its gains, path, speed profile and the
    powertrain's traction limit (the manoeuvre's car). Use it (or the same gains) to put another plant in the loop."""
    d = Driver(manoeuvre.path, manoeuvre.speed, gains_for(manoeuvre, **changes), drive_limit=manoeuvre.car.drive_limit)
    d.reset(manoeuvre.s_start)
    return d
