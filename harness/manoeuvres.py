"""Documented test manoeuvres: path geometries and the speed profiles they are driven at.

Everything here is in the FMU's frame conventions (see docs/model.md):

* spatial frame north-east-down: x north, y east; the heading psi is measured from north and is
  positive turning right (clockwise seen from above);
* path curvature kappa = d psi / d s is positive for a right-hand bend;
* the lateral offset of a point from the path is positive to the right of the path (the body
  y axis direction (-sin psi, cos psi)).

A `RoadPath` is a densely sampled planar curve (station s, x, y, psi, kappa); a `SpeedProfile` gives the
desired speed as a function of station; a `Manoeuvre` bundles both with the start state and the
length to drive. `get_manoeuvre(NAME)` builds the cases that `python -m harness reference` writes
under reference_data/ (see `CASE_NAMES`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Callable, Sequence

import numpy as np

from harness.scalar_lookup import NearestVertex, Table1D

KMH = 1.0 / 3.6

# ----------------------------------------------------------------------------------------- paths


@dataclass(frozen=True)
class Segment:
    """A piece of path with curvature varying linearly from `k0` to `k1` over `length` metres.

    k0 == k1 == 0 is a straight, k0 == k1 != 0 an arc, k0 != k1 a clothoid. Curvature is positive
    for a right-hand bend (1/m).
    """

    length: float
    k0: float = 0.0
    k1: float | None = None

    def __post_init__(self) -> None:
        if not (self.length > 0 and math.isfinite(self.length)):
            raise ValueError(f"segment length must be positive and finite, got {self.length}")
        if self.k1 is None:
            object.__setattr__(self, "k1", self.k0)


def straight(length: float) -> Segment:
    return Segment(length, 0.0, 0.0)


def arc(radius: float, angle_deg: float | None = None, length: float | None = None) -> Segment:
    """An arc of signed radius (positive = right-hand bend), given its turning angle or its length."""
    if radius == 0:
        raise ValueError("arc radius must be non-zero")
    if (angle_deg is None) == (length is None):
        raise ValueError("give exactly one of angle_deg and length")
    if length is None:
        length = abs(math.radians(angle_deg) * radius)
    return Segment(length, 1.0 / radius, 1.0 / radius)


def clothoid(length: float, k0: float, k1: float) -> Segment:
    return Segment(length, k0, k1)


@dataclass(frozen=True)
class RoadPath:
    """A planar path sampled at a fine, uniform station step."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray
    closed: bool = False
    description: str = ""

    # -- construction
    @classmethod
    def from_segments(cls, segments: Sequence[Segment], ds: float = 0.05, x0: float = 0.0, y0: float = 0.0,
                      psi0: float = 0.0, closed: bool = False, description: str = "") -> "RoadPath":
        """Integrates the curvature of the segments (exact heading, trapezoidal position)."""
        if not segments:
            raise ValueError("a path needs at least one segment")
        s_parts, k_parts = [np.zeros(1)], [np.array([segments[0].k0])]
        s_end = 0.0
        for seg in segments:
            n = max(2, int(math.ceil(seg.length / ds)))
            u = np.linspace(0.0, 1.0, n + 1)[1:]
            s_parts.append(s_end + u * seg.length)
            k_parts.append(seg.k0 + (seg.k1 - seg.k0) * u)
            s_end += seg.length
        s = np.concatenate(s_parts)
        kappa = np.concatenate(k_parts)
        # exact integral of a piecewise-linear curvature, then positions by the trapezoidal rule on
        # the heading's cos/sin at the midpoints (second-order accurate; ds = 5 cm keeps it < 1 mm)
        dpsi = 0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s)
        psi = psi0 + np.concatenate([[0.0], np.cumsum(dpsi)])
        psi_mid = 0.5 * (psi[1:] + psi[:-1])
        x = x0 + np.concatenate([[0.0], np.cumsum(np.cos(psi_mid) * np.diff(s))])
        y = y0 + np.concatenate([[0.0], np.cumsum(np.sin(psi_mid) * np.diff(s))])
        return cls(s, x, y, psi, kappa, closed, description)

    @classmethod
    def from_lateral_profile(cls, xs: np.ndarray, ys: np.ndarray, description: str = "") -> "RoadPath":
        """A path y(x) (x increasing, the path heading roughly north); heading and curvature are exact
        derivatives of the sampled, twice-differentiable profile, the station its arc length."""
        xs = np.asarray(xs, float)
        ys = np.asarray(ys, float)
        dy = np.gradient(ys, xs)
        d2y = np.gradient(dy, xs)
        ds = np.sqrt(1.0 + dy**2)
        s = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(xs))])
        psi = np.arctan(dy)
        kappa = d2y / ds**3
        return cls(s, xs, ys, psi, kappa, False, description)

    # -- queries
    @property
    def length(self) -> float:
        return float(self.s[-1])

    def _wrap(self, s: np.ndarray | float) -> np.ndarray:
        s = np.asarray(s, float)
        if self.closed:
            return np.mod(s, self.length)
        return np.clip(s, 0.0, self.length)

    def curvature_at(self, s):
        return np.interp(self._wrap(s), self.s, self.kappa)

    @cached_property
    def _psi_continuous(self) -> np.ndarray:
        return np.unwrap(self.psi)

    def heading_at(self, s):
        return np.interp(self._wrap(s), self.s, self._psi_continuous)

    def position_at(self, s):
        """(x, y) at station s; past the end of an open path it extends the end tangent."""
        s = np.asarray(s, float)
        sw = self._wrap(s)
        x = np.interp(sw, self.s, self.x)
        y = np.interp(sw, self.s, self.y)
        if not self.closed:
            beyond = s - sw  # > 0 past the end, < 0 before the start
            psi = np.where(beyond > 0, self.psi[-1], self.psi[0])
            x = x + beyond * np.cos(psi)
            y = y + beyond * np.sin(psi)
        return x, y

    @cached_property
    def lookup(self) -> Table1D | None:
        """The columns x, y, continuous psi, kappa over s as Python lists, for scalar queries bit for bit
        equal to the numpy ones (`heading_at1`, `curvature_at1`, `project`); None if s is not strictly
        increasing (the numpy path is then used)."""
        ok = Table1D.usable(self.s) and bool(np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.y)))
        return Table1D(self.s, self.x, self.y, self._psi_continuous, self.kappa) if ok else None

    @cached_property
    def _nearest(self) -> NearestVertex:
        return NearestVertex(self.x, self.y)

    def _wrap1(self, s: float) -> float:
        # np.mod / np.clip of one float (Python's float % rounds and signs exactly like np.mod)
        length = self.lookup.xp[-1]
        if self.closed:
            return s % length
        return 0.0 if s < 0.0 else (length if s > length else s)

    def heading_at1(self, s: float) -> float:
        """heading_at for one station, as a float (same value)."""
        lk = self.lookup
        return float(self.heading_at(s)) if lk is None else lk(self._wrap1(s), 2)

    def curvature_at1(self, s: float) -> float:
        """curvature_at for one station, as a float (same value)."""
        lk = self.lookup
        return float(self.curvature_at(s)) if lk is None else lk(self._wrap1(s), 3)

    def project(self, x: float, y: float, s_hint: float | None = None, window: float = 25.0) -> tuple[float, float]:
        """(station, lateral offset) of the point: offset positive to the right of the path.

        With `s_hint` only stations within +-window of it are searched (needed on closed tracks and
        self-approaching paths); without it the whole path. Beyond the ends of an open path the
        station extends along the end tangents (negative before the start).

        With a hint the search runs in C (harness/path_kernel.c) and the refinement on cached Python
        lists (`lookup`); the result is bit for bit that of `project_numpy`, the plain implementation.
        """
        s, e, _, _ = self.project_full(x, y, s_hint, window)
        return s, e

    def project_full(self, x: float, y: float, s_hint: float | None = None,
                     window: float = 25.0) -> tuple[float, float, float, float]:
        """`project` plus the path's heading and curvature at the station found (what heading_at and
        curvature_at give there), from the same table look-up."""
        lk = self.lookup
        if s_hint is None or lk is None or not (math.isfinite(s_hint) and math.isfinite(x) and math.isfinite(y)):
            s, e = self.project_numpy(x, y, s_hint, window)
            return s, e, float(self.heading_at(s)), float(self.curvature_at(s))
        x, y = float(x), float(y)
        n = lk.n
        sl, xl, yl = lk.xp, lk.cols[0], lk.cols[1]
        step = sl[1] - sl[0]
        length = sl[-1]
        i0 = int(round(self._wrap1(float(s_hint)) / length * (n - 1))) if length > 0 else 0
        w = int(math.ceil(window / max(step, 1e-9)))
        lo, hi = i0 - w, i0 + w
        if self.closed and (lo < 0 or hi > n - 2):
            # the window wraps past the start: the index list runs lo mod (n - 1) .. n - 2, then 0 .. ; the
            # first minimum over it is the first part's unless the second part has a strictly smaller one
            m = n - 1
            if hi - lo + 1 > m:
                return self._project_numpy_full(x, y, s_hint, window)
            a0, a1, b1 = lo % m, m, hi % m + 1  # [a0, a1) then [0, b1)
            ia = a0 + self._nearest(a0, a1, x, y)
            ib = self._nearest(0, b1, x, y)
            da = (xl[ia] - x) ** 2 + (yl[ia] - y) ** 2
            db = (xl[ib] - x) ** 2 + (yl[ib] - y) ** 2
            i = ib if db < da else ia
        else:
            if not self.closed:
                lo, hi = max(lo, 0), min(hi, n - 1)
            i = lo + self._nearest.first(lo, hi + 1, x, y)  # the first minimum, as over the clipped index list
        j0, t_c, t_raw = self._nearest.refine(self.closed, i, x, y)  # on the chords beside i, in C
        j1 = j0 + 1
        s = sl[j0] + t_c * (sl[j1] - sl[j0])
        if not self.closed and ((j0 == 0 and t_raw < 0) or (j1 == n - 1 and t_raw > 1)):
            s = sl[j0] + t_raw * (sl[j1] - sl[j0])
        sw = self._wrap1(s)
        if sw != s and not self.closed:  # beyond an end: the tangent extension of position_at
            return self._project_numpy_full(x, y, s_hint, window)
        px, py, psi, kappa = lk.at(sw, (0, 1, 2, 3))
        e = float((x - px) * -math.sin(psi) + (y - py) * math.cos(psi))
        return float(s), e, psi, kappa

    def _project_numpy_full(self, x, y, s_hint, window):
        s, e = self.project_numpy(x, y, s_hint, window)
        return s, e, float(self.heading_at(s)), float(self.curvature_at(s))

    def project_numpy(self, x: float, y: float, s_hint: float | None = None,
                      window: float = 25.0) -> tuple[float, float]:
        """`project` written with numpy throughout (the reference implementation; slower per call)."""
        n = len(self.s)
        step = self.s[1] - self.s[0] if n > 1 else 1.0
        if s_hint is None:
            idx = np.arange(n)
        else:
            i0 = int(round(self._wrap(s_hint) / self.length * (n - 1))) if self.length > 0 else 0
            w = int(math.ceil(window / max(step, 1e-9)))
            idx = np.arange(i0 - w, i0 + w + 1)
            idx = np.mod(idx, n - 1) if self.closed else np.clip(idx, 0, n - 1)
        d2 = (self.x[idx] - x) ** 2 + (self.y[idx] - y) ** 2
        i = int(idx[int(np.argmin(d2))])
        # refine on the neighbouring chords
        best = None
        for j in (i - 1, i):
            if self.closed:
                j0, j1 = j % (n - 1), (j % (n - 1)) + 1
            else:
                if j < 0 or j + 1 > n - 1:
                    continue
                j0, j1 = j, j + 1
            ax, ay = self.x[j0], self.y[j0]
            bx, by = self.x[j1], self.y[j1]
            ex, ey = bx - ax, by - ay
            L2 = ex * ex + ey * ey
            t = ((x - ax) * ex + (y - ay) * ey) / L2 if L2 > 0 else 0.0
            t_c = min(max(t, 0.0), 1.0)
            px, py = ax + t_c * ex, ay + t_c * ey
            d = (x - px) ** 2 + (y - py) ** 2
            if best is None or d < best[0]:
                best = (d, j0, t_c, t)
        _, j0, t_c, t_raw = best
        j1 = j0 + 1
        s = self.s[j0] + t_c * (self.s[j1] - self.s[j0])
        if not self.closed and ((j0 == 0 and t_raw < 0) or (j1 == n - 1 and t_raw > 1)):
            s = self.s[j0] + t_raw * (self.s[j1] - self.s[j0])
        px, py = self.position_at(s)
        psi = self.heading_at(s)
        e = float((x - px) * -math.sin(psi) + (y - py) * math.cos(psi))
        return float(s), e

    def project_many(self, xs: np.ndarray, ys: np.ndarray, s0: float | None = None,
                     window: float = 25.0) -> tuple[np.ndarray, np.ndarray]:
        """Projects a trajectory sample by sample, each search seeded by the previous station.

        On a closed path the stations returned are continuous (they keep counting past one lap).
        """
        st = np.empty(len(xs))
        off = np.empty(len(xs))
        hint = s0
        laps = 0.0
        prev = None
        for k, (px, py) in enumerate(zip(xs, ys)):
            s, e = self.project(float(px), float(py), hint, window)
            if self.closed and prev is not None:
                if s - prev < -0.5 * self.length:
                    laps += self.length
                elif s - prev > 0.5 * self.length:
                    laps -= self.length
            prev = s
            st[k] = s + laps
            off[k] = e
            hint = s
        return st, off

    def lateral_acceleration(self, v) -> np.ndarray:
        return np.asarray(v) ** 2 * self.kappa


# ---------------------------------------------------------------------------------- speed profiles


@dataclass(frozen=True)
class SpeedProfile:
    """Desired speed v(s) on the stations of a path (linear interpolation)."""

    s: np.ndarray
    v: np.ndarray
    description: str = ""
    closed_length: float | None = None  # if set, stations wrap modulo this length

    def __post_init__(self) -> None:
        if np.any(~np.isfinite(self.v)) or np.any(self.v <= 0):
            raise ValueError("a speed profile needs finite, positive speeds")

    def _s(self, s):
        s = np.asarray(s, float)
        if self.closed_length:
            return np.mod(s, self.closed_length)
        return s

    def speed_at(self, s):
        return np.interp(self._s(s), self.s, self.v)

    @cached_property
    def _accel(self) -> np.ndarray:
        return np.gradient(0.5 * self.v**2, self.s)

    @cached_property
    def _time(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(2.0 * np.diff(self.s) / (self.v[1:] + self.v[:-1]))])

    def acceleration_at(self, s):
        """Longitudinal acceleration the profile implies, v dv/ds, at station s."""
        return np.interp(self._s(s), self.s, self._accel)

    @cached_property
    def lookup(self) -> Table1D | None:
        """v and v dv/ds over s as Python lists for scalar queries (None: s not strictly increasing)."""
        return Table1D(self.s, self.v, self._accel) if Table1D.usable(self.s) else None

    def _s1(self, s: float) -> float:
        return s % self.closed_length if self.closed_length else s

    def speed_at1(self, s: float) -> float:
        """speed_at for one station, as a float (same value)."""
        lk = self.lookup
        return float(self.speed_at(s)) if lk is None else lk(self._s1(s), 0)

    def acceleration_at1(self, s: float) -> float:
        """acceleration_at for one station, as a float (same value)."""
        lk = self.lookup
        return float(self.acceleration_at(s)) if lk is None else lk(self._s1(s), 1)

    def time_at(self, s):
        """Time to reach station s from the profile's first station."""
        return np.interp(s, self.s, self._time)


def constant_speed(path: RoadPath, v: float) -> SpeedProfile:
    if not v > 0:
        raise ValueError(f"speed must be positive, got {v}")
    return SpeedProfile(path.s.copy(), np.full(len(path.s), float(v)), f"constant {v:.3g} m/s",
                        path.length if path.closed else None)


def ramp_speed(path: RoadPath, v0: float, accel: float, v_end: float) -> SpeedProfile:
    """Speed rising at a constant rate `accel` [m/s^2] from v0, held at v_end once reached."""
    v = np.sqrt(v0**2 + 2.0 * accel * path.s)
    v = np.minimum(v, v_end)
    return SpeedProfile(path.s.copy(), v, f"ramp {v0:.3g} m/s + {accel:.3g} m/s^2 up to {v_end:.3g} m/s")


def max_speed_profile(path: RoadPath, a_max: float, v_entry: float, a_brake_max: float | None = None,
                      drive_limit: Callable[[float], float] | None = None, v_max: float = math.inf,
                      v_exit: float | None = None) -> SpeedProfile:
    """The fastest speed profile along `path` under a combined acceleration limit.

    a_x^2 + a_y^2 <= a_max^2 with a_y = v^2 kappa; in addition braking is limited to a_brake_max
    and traction to drive_limit(v) (the powertrain). Classic forward/backward pass: the forward
    pass accelerates from v_entry with the longitudinal acceleration left over by the lateral one,
    the backward pass brakes into every corner, the minimum of both (and of the pointwise
    limit sqrt(a_max/|kappa|)) is the profile.
    """
    if not (a_max > 0 and v_entry > 0):
        raise ValueError("a_max and v_entry must be positive")
    a_brake_max = a_max if a_brake_max is None else min(a_brake_max, a_max)
    s = path.s
    k = np.abs(path.kappa)
    with np.errstate(divide="ignore"):
        v_lim = np.where(k > 1e-9, np.sqrt(a_max / np.maximum(k, 1e-12)), math.inf)
    v_lim = np.minimum(v_lim, v_max)
    ds = np.diff(s)

    # the passes run on Python floats (the same IEEE arithmetic as numpy's scalars, without their overhead)
    v = v_lim.tolist()
    k, ds = k.tolist(), ds.tolist()
    v[0] = min(v_entry, v[0])
    a2, sqrt = a_max * a_max, math.sqrt
    for i in range(len(v) - 1):  # forward: traction (long_avail inlined)
        vi = v[i]
        ay = vi * vi * k[i]
        a = sqrt(max(a2 - ay * ay, 0.0))
        if drive_limit is not None:
            a = min(a, drive_limit(vi))
        v[i + 1] = min(v[i + 1], sqrt(vi ** 2 + 2.0 * a * ds[i]))
    if v_exit is not None:
        v[-1] = min(v[-1], v_exit)
    for i in range(len(v) - 2, -1, -1):  # backward: braking
        vn = v[i + 1]
        ay = vn * vn * k[i + 1]
        a = min(sqrt(max(a2 - ay * ay, 0.0)), a_brake_max)
        v[i] = min(v[i], sqrt(vn ** 2 + 2.0 * a * ds[i]))
    return SpeedProfile(s.copy(), np.array(v), f"max speed, combined a_max = {a_max:.3g} m/s^2, entry {v_entry:.4g} m/s")


# ------------------------------------------------------------------------------------ manoeuvres


@dataclass(frozen=True)
class Manoeuvre:
    """A path, the speed profile to drive on it and how far to drive.

    The car starts on the path at station `s_start` (its rear contact point), aligned with it, at the
    profile's speed there; the run ends when the rear contact point reaches `s_stop`.
    `sample_rate` is the rate of the stored reference files [Hz]; `driver` the driver gains of this
    manoeuvre that differ from harness.driver.DriverGains' defaults (`harness.driver.gains_for`).
    """

    name: str
    title: str
    path: RoadPath
    speed: SpeedProfile
    s_stop: float
    s_start: float = 0.0
    sample_rate: float = 50.0
    notes: str = ""
    parameters: dict = field(default_factory=dict)
    driver: dict = field(default_factory=dict)  # DriverGains fields that differ from the defaults
    car: "ManoeuvreCar" = field(default_factory=lambda: DEFAULT_CAR)  # the car it is laid out for and driven by

    def initial_pose(self) -> tuple[float, float, float, float]:
        """(x, y, psi, v) of the rear contact point at the start."""
        x, y = self.path.position_at(self.s_start)
        return float(x), float(y), float(self.path.heading_at(self.s_start)), float(self.speed.speed_at(self.s_start))


# ------------------------------------------------------------------------------- the car driven


@dataclass(frozen=True)
class ManoeuvreCar:
    """What a manoeuvre and its driver take from the reference car (harness/reference/vehicles.py builds it
    from a commonroad parameter set; the defaults are commonroad vehicle 2, the BMW 320i).

    name            the matching LT-CAR preset's name; cases of cars other than DEFAULT_CAR carry it as suffix
    width           body width w [m]: the ISO 3888-1 cone widths (1.1 w + 0.25, ...)
    wheelbase       a + b [m] rounded to 0.1 mm: the driver's kinematic steering feedforward
    drive_a_max, drive_v_switch   the MB powertrain limit a <= a_max (v <= v_switch), a_max v_switch / v above
    brake_a_max     the MB model's braking clamp a >= -a_max [m/s^2]
    v_max           the MB model's top speed [m/s] (no acceleration at or above it)
    max_steer_rate  the steering-rate clamp [rad/s]
    driven_axle     "front" or "rear" (commonroad T_se = 1 or 0)
    """

    name: str = "bmw320i"
    width: float = 1.61
    wheelbase: float = 2.5789
    drive_a_max: float = 11.5
    drive_v_switch: float = 7.319
    brake_a_max: float = 11.5
    v_max: float = 50.8
    max_steer_rate: float = 0.4
    driven_axle: str = "rear"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _CAR_RE.match(self.name):
            raise ValueError(f"car name {self.name!r}: lower-case letters, digits and '_' only, starting with a letter")
        for key in ("width", "wheelbase", "drive_a_max", "drive_v_switch", "brake_a_max", "v_max", "max_steer_rate"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"car {self.name}: {key} must be a positive number, got {v!r}")
        if self.driven_axle not in ("front", "rear"):
            raise ValueError(f"car {self.name}: driven_axle must be 'front' or 'rear', got {self.driven_axle!r}")

    def drive_limit(self, v: float, margin: float = 1.0) -> float:
        """Traction limit of the car's powertrain (commonroad's acceleration constraint) at speed v; the speed
        profiles use margin 0.8 so that the speed controller keeps authority."""
        return margin * (self.drive_a_max * self.drive_v_switch / v if v > self.drive_v_switch else self.drive_a_max)

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, data: dict, source: str = "car") -> "ManoeuvreCar":
        """From `as_dict()` output (a case's provenance.json "car"); missing or unknown fields are errors."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: must be an object with the fields {', '.join(cls.__dataclass_fields__)}")
        missing = [k for k in cls.__dataclass_fields__ if k not in data]
        if missing:
            raise ValueError(f"{source}: missing field(s) {', '.join(missing)}")
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})


_CAR_RE = re.compile(r"^[a-z][a-z0-9_]{0,39}$")
DEFAULT_CAR = ManoeuvreCar()   # commonroad vehicle 2, BMW 320i: its cases keep the bare names (dlc_080, ...)
# the BMW's values under their former names
VEHICLE_WIDTH = DEFAULT_CAR.width
DRIVE_A_MAX = DEFAULT_CAR.drive_a_max
DRIVE_V_SWITCH = DEFAULT_CAR.drive_v_switch


def drive_limit(v: float, margin: float = 1.0, car: ManoeuvreCar = DEFAULT_CAR) -> float:
    """Traction limit of a reference car's powertrain (default: the BMW's); see ManoeuvreCar.drive_limit."""
    return car.drive_limit(v, margin)


# -- 1. chicane (Section IV-C)
CHICANE_V_ENTRY = 150.0 * KMH
CHICANE_A_MAX = 6.0          # m/s^2, 100 % of the family (combined acceleration limit; see reference_data/README.md)
CHICANE_BRAKE_MAX = 5.0      # m/s^2, braking limit of the profile (the driver may ask up to its max_brake, 6)
CHICANE_FRACTIONS = (50, 60, 70, 80, 90, 100)


def chicane_path() -> RoadPath:
    R1, R2 = 110.0, 110.0
    segs = [
        straight(320.0),
        clothoid(50.0, 0.0, 1.0 / R1), arc(R1, angle_deg=25.0), clothoid(50.0, 1.0 / R1, 0.0),
        straight(60.0),
        clothoid(50.0, 0.0, -1.0 / R2), arc(-R2, angle_deg=25.0), clothoid(50.0, -1.0 / R2, 0.0),
        straight(200.0),
    ]
    return RoadPath.from_segments(segs, description=(
        "chicane: 320 m straight; right bend (50 m clothoid, R 110 m arc of 25 deg, 50 m clothoid); 60 m straight; "
        "left bend (mirror image); 200 m straight. Total heading change of each bend: 51 deg."))


def chicane(percent: int, a_max_100: float = CHICANE_A_MAX, brake_max: float = CHICANE_BRAKE_MAX,
            car: ManoeuvreCar = DEFAULT_CAR) -> Manoeuvre:
    """The chicane at `percent` of a_max_100, its profile under the car's own drive and brake limits."""
    if percent not in CHICANE_FRACTIONS:
        raise ValueError(f"chicane fraction must be one of {CHICANE_FRACTIONS}, got {percent}")
    path = chicane_path()
    a = a_max_100 * percent / 100.0
    brake_max = min(brake_max, car.brake_a_max)
    v_top = min(CHICANE_V_ENTRY, car.v_max)
    prof = max_speed_profile(path, a, v_top, a_brake_max=brake_max,
                             drive_limit=lambda v: car.drive_limit(v, 0.8), v_max=v_top)
    return Manoeuvre(
        name=case_name(f"chicane_{percent:03d}", car), title=f"Chicane at maximum speed, {percent} % of a_max",
        path=path, speed=prof, s_start=20.0, s_stop=float(path.s[np.nonzero(path.kappa)[0][-1]]) + 80.0,
        sample_rate=50.0,
        notes=(f"Fastest under a combined acceleration limit a_max = {a:.3g} m/s^2 "
               f"({percent} % of {a_max_100} m/s^2), entry {CHICANE_V_ENTRY*3.6:.0f} km/h, braking limited to "
               f"{min(brake_max, a):.3g} m/s^2, traction to 0.8 x the MB powertrain limit "
               f"({car.drive_a_max:g} x {car.drive_v_switch:g} / v m/s^2). "
               f"100 % = {CHICANE_A_MAX} m/s^2 is the highest of 6, 7 and 8 m/s^2 the MB car drives sanely: "
               f"at 7 it leaves the path "
               f"by about 1 m, at 8 it lifts a wheel (reference_data/README.md, quirks.json)."),
        parameters={"a_max": a, "percent": percent, "v_entry": v_top, "a_brake_max": min(brake_max, a)},
        driver={"preview_time": 0.7, "feedforward_time": 0.2, "k_yaw": 0.3}, car=car)


# -- 2. ISO 3888-1 double lane change


def lateral_step(x: np.ndarray, x0: float, length: float, shift: float, ramp: float = 0.06) -> np.ndarray:
    """A lateral shift of `shift` metres between x0 and x0 + length whose second derivative (about the
    path curvature) is a trapezoidal S: ramp up over ramp*length, hold, ramp down through zero to the
    mirrored negative lobe (clothoid-arc-clothoid-clothoid-arc-clothoid). With ramp = 0.06 its peak
    curvature is about 4.5 shift / length^2 (a bang-bang profile has 4, a quintic smooth step 5.77)."""
    u = np.linspace(0.0, 1.0, 4001)
    half = np.interp(np.minimum(u, 1.0 - u), [0.0, ramp, 0.5 - ramp, 0.5], [0.0, 1.0, 1.0, 0.0])
    d2 = np.where(u <= 0.5, half, -half)
    d1 = np.concatenate([[0.0], np.cumsum(0.5 * (d2[1:] + d2[:-1]) * np.diff(u))])
    d0 = np.concatenate([[0.0], np.cumsum(0.5 * (d1[1:] + d1[:-1]) * np.diff(u))])
    shape = d0 / d0[-1]
    return shift * np.interp((np.asarray(x, float) - x0) / length, u, shape, left=0.0, right=1.0)


def dlc_layout(width: float = VEHICLE_WIDTH) -> dict:
    """ISO 3888-1 cone layout in the ISO (left-positive) lateral coordinate, x from the start of section 1.

    Sections: 1 (15 m, width 1.1 w + 0.25), 2 (30 m, free), 3 (25 m, 1.2 w + 0.25, shifted left),
    4 (25 m, free), 5 (15 m, 1.3 w + 0.25), 6 (15 m exit). Section 3's centre lies w3/2 + 3.5 m to the
    left of section 1's centre line; sections 1 and 5 share their right-hand boundary (our reading of the
    standard's figure; Project Chrono's ISO 3888-1 demo lays the cones out the same way).
    """
    w1, w3, w5 = 1.1 * width + 0.25, 1.2 * width + 0.25, 1.3 * width + 0.25
    return {
        "sections": [(0.0, 15.0), (15.0, 45.0), (45.0, 70.0), (70.0, 95.0), (95.0, 110.0), (110.0, 125.0)],
        "lane1": (-w1 / 2, w1 / 2), "lane3": (3.5, 3.5 + w3), "lane5": (-w1 / 2, -w1 / 2 + w5),
        "widths": (w1, w3, w5),
    }


def dlc_path(width: float = VEHICLE_WIDTH, lead_in: float = 60.0, run_out: float = 60.0) -> RoadPath:
    """Centre line of the driven path through the ISO 3888-1 lanes (a left lane change in the ISO sense,
    i.e. towards negative y in the FMU's NED frame).

    The car's centre line keeps to the side of each lane nearest the next lane (car half width plus
    5 cm from the cones); the two lateral transitions (`lateral_step`, trapezoidal curvature) stretch
    over the free section and reach into the two gates around it as far as the 5 cm clearance allows
    (the way a driver uses the lane width).
    """
    lay = dlc_layout(width)
    clearance = 0.05
    half = width / 2 + clearance  # car half width plus 5 cm cone clearance
    y1 = lay["lane1"][1] - half          # as far left in lane 1 as allowed
    y3 = lay["lane3"][0] + half          # as far right in lane 3 as allowed
    y5 = lay["lane5"][1] - half          # as far left in lane 5 as allowed
    from scipy.optimize import brentq

    def extension(gap: float, shift: float) -> float:
        """How far into the gates a transition may reach: its shift at the gate end equals the clearance."""
        return brentq(lambda e: float(lateral_step(np.array([e]), 0.0, gap + 2 * e, abs(shift))[0]) - clearance,
                      1e-3, gap)
    e1 = extension(30.0, y3 - y1)
    e2 = extension(25.0, y5 - y3)
    x = np.arange(-lead_in, 125.0 + run_out + 1e-9, 0.05)
    y_iso = (y1 + lateral_step(x, 15.0 - e1, 30.0 + 2 * e1, y3 - y1)
             + lateral_step(x, 70.0 - e2, 25.0 + 2 * e2, y5 - y3))
    path = RoadPath.from_lateral_profile(x + lead_in, -y_iso)
    path_kappa = path.kappa
    return replace(path, description=(
        f"ISO 3888-1 double lane change for a car {width} m wide (left lane change). Lane widths "
        f"{lay['widths'][0]:.3f}/{lay['widths'][1]:.3f}/{lay['widths'][2]:.3f} m; driven centre line: "
        f"{y1:+.3f} m in lane 1, {y3:+.3f} m in lane 3, {y5:+.3f} m in lane 5 (ISO lateral coordinate, left positive), "
        f"trapezoidal-curvature transitions reaching {e1:.2f} m / {e2:.2f} m into the gates (the 5 cm clearance); "
        f"peak curvature {np.abs(path_kappa).max():.4f} 1/m; {lead_in} m lead-in, "
        f"{run_out} m run-out. Station 0 is {lead_in} m before section 1."))


def double_lane_change(speed_kmh: float = 80.0, car: ManoeuvreCar = DEFAULT_CAR) -> Manoeuvre:
    """ISO 3888-1 at constant speed, its cones laid out for the car's width."""
    path = dlc_path(car.width)
    v = speed_kmh * KMH
    return Manoeuvre(
        name=case_name(f"dlc_{int(round(speed_kmh)):03d}", car), title=f"ISO 3888-1 double lane change at {speed_kmh:g} km/h",
        path=path, speed=constant_speed(path, v), s_start=5.0, s_stop=path.length - 10.0, sample_rate=100.0,
        notes=(f"Constant target speed {speed_kmh:g} km/h held by the speed controller. At 80 km/h the driven centre "
               f"line asks up to 8.8 m/s^2 and the steering rate saturates at commonroad's 0.4 rad/s: the trace "
               f"is at the edge of what the MB car does without lifting a wheel (reference_data/README.md)."),
        parameters={"speed": v, "width": car.width}, driver={"preview_time": 0.9, "feedforward_time": 0.3, "k_yaw": 0.0},
        car=car)


# -- 3. steady-state circular test (ISO 4138, constant radius)
CIRCLE_RADIUS = 60.0
CIRCLE_V0 = 10.0
CIRCLE_ACCEL = 0.12
CIRCLE_V_END = 21.5   # a_lat 7.7 m/s^2: the MB car lifts its inner front wheel at about 8.9 m/s^2


def circle_path(radius: float = CIRCLE_RADIUS, laps: float = 6.0) -> RoadPath:
    """A right-hand circle (clockwise seen from above) entered from a straight through a clothoid."""
    return RoadPath.from_segments([straight(30.0), clothoid(30.0, 0.0, 1.0 / radius),
                               Segment(laps * 2 * math.pi * radius, 1.0 / radius, 1.0 / radius)],
                              description=f"30 m straight, 30 m clothoid, then a right-hand circle of radius {radius} m")


def steady_state_circle(car: ManoeuvreCar = DEFAULT_CAR) -> Manoeuvre:
    path = circle_path()
    prof = ramp_speed(path, CIRCLE_V0, CIRCLE_ACCEL, CIRCLE_V_END)
    # drive until the speed ramp has reached its end
    s_stop = (CIRCLE_V_END**2 - CIRCLE_V0**2) / (2 * CIRCLE_ACCEL)
    return Manoeuvre(
        name=case_name(f"circle_r{int(CIRCLE_RADIUS)}", car),
        title=f"Steady-state circular test, R = {CIRCLE_RADIUS:g} m (ISO 4138 style)",
        path=path, speed=prof, s_start=0.0, s_stop=min(s_stop, path.length - 1.0), sample_rate=20.0,
        notes=(f"Constant radius {CIRCLE_RADIUS:g} m, right-hand; speed rising slowly from {CIRCLE_V0:g} m/s at "
               f"{CIRCLE_ACCEL:g} m/s^2 (quasi steady state) up to {CIRCLE_V_END:g} m/s."),
        parameters={"radius": CIRCLE_RADIUS, "v0": CIRCLE_V0, "accel": CIRCLE_ACCEL, "v_end": CIRCLE_V_END}, car=car)


# -- 4. closed handling track (Section IV-D; Nardo-handling-like)
TRACK_SPEED = 20.0
TRACK_PAPER_SPEED = 25.0


TRACK_CORNERS = (  # (radius [m], turning angle [deg]) of corners 2..11; + = right
    (-80.0, -40.0), (70.0, 100.0), (200.0, 30.0), (-90.0, -60.0), (60.0, 90.0),
    (150.0, 40.0), (-65.0, -50.0), (75.0, 95.0), (-110.0, -35.0), (90.0, 45.0))
TRACK_STRAIGHTS = (150.0, 0.0, 0.0, 120.0, 0.0, 0.0, 100.0, 0.0, 500.0)  # before corners 3..11 (0 = none)
TRACK_CLOTHOID = 30.0
TRACK_LAST_RADIUS = 70.0


def _corner(R: float, ang_deg: float, lc: float = TRACK_CLOTHOID) -> list[Segment]:
    if not (math.isfinite(R) and R != 0.0):
        raise ValueError(f"corner radius must be a finite, nonzero radius [m] (its sign the bend), got {R}")
    if R * ang_deg < 0:
        raise ValueError(f"corner of {ang_deg:g} deg with radius {R:g} m: the radius's sign (+ right) must be "
                         f"the turn's")
    k = 1.0 / R
    arc_len = abs(math.radians(ang_deg)) * abs(R) - lc
    if arc_len <= 1.0:
        raise ValueError(f"corner R={R:g} m of {ang_deg:g} deg is too short for its {lc:g} m clothoids: its radius "
                         f"must be more than {(lc + 1.0) / abs(math.radians(ang_deg)):.1f} m")
    return [clothoid(lc, 0.0, k), Segment(arc_len, k, k), clothoid(lc, k, 0.0)]


def track_segments(l_main: float, l_east: float, corners=TRACK_CORNERS, straights=(0.0,) + TRACK_STRAIGHTS,
                   tail: float = 0.0, last_radius: float = TRACK_LAST_RADIUS) -> list[Segment]:
    """A clockwise circuit: main straight north (l_main), corner 1 (R 120 m, 90 deg right) onto a straight
    heading east (l_east), then `corners` (default corners 2-11 of TRACK_CORNERS) each after its straight
    of `straights` (0 = none), an optional straight `tail`, and a last right-hand corner of `last_radius`
    (default corner 12, R 70 m) whose angle closes the heading."""
    segs: list[Segment] = [straight(l_main)] + _corner(120.0, 90.0) + [straight(l_east)]
    for (R, ang), ls in zip(corners, straights):
        if ls > 0:
            segs.append(straight(ls))
        segs += _corner(R, ang)
    if tail > 0:
        segs.append(straight(tail))
    total = math.degrees(sum((g.k0 + g.k1) / 2 * g.length for g in segs))
    segs += _corner(last_radius, 360.0 - total)
    return segs


def closed_circuit(segments_of, name: str) -> tuple[RoadPath, float, float]:
    """Closes a circuit exactly: segments_of(l_main, l_east) gives its segments, and its end position is
    linear in the lengths of the north and east straights, so one correction step closes it. Returns the
    path and the two straights' lengths."""
    l_main, l_east = 600.0, 300.0
    for _ in range(2):
        P = RoadPath.from_segments(segments_of(l_main, l_east), ds=0.1)
        l_main -= P.x[-1] - P.x[0]
        l_east -= P.y[-1] - P.y[0]
    if min(l_main, l_east) <= 20.0:
        raise RuntimeError(f"{name} does not close with positive straights ({l_main:.1f}, {l_east:.1f})")
    path = RoadPath.from_segments(segments_of(l_main, l_east), ds=0.1, closed=True)
    gap = math.hypot(path.x[-1] - path.x[0], path.y[-1] - path.y[0])
    if gap > 1e-3:
        raise RuntimeError(f"{name} closure error {gap:.3g} m")
    return path, l_main, l_east


def handling_track_path() -> RoadPath:
    """The handling circuit (track_segments with its defaults), closed exactly."""
    path, l_main, l_east = closed_circuit(track_segments, "handling track")
    radii = [120.0] + [abs(r) for r, _ in TRACK_CORNERS] + [TRACK_LAST_RADIUS]
    desc = (f"Closed clockwise handling circuit, {path.length:.0f} m, 12 corners (radii {min(radii):.0f}-"
            f"{max(radii):.0f} m, {TRACK_CLOTHOID:.0f} m clothoids at both ends of every arc), main straight "
            f"{l_main:.1f} m heading north, back straight {l_east:.1f} m heading east; corners 1..12: "
            + ", ".join(f"R{r:+.0f}" for r in [120.0] + [r for r, _ in TRACK_CORNERS] + [TRACK_LAST_RADIUS]))
    return RoadPath(path.s, path.x, path.y, path.psi, path.kappa, True, desc)


def handling_track(speed: float = TRACK_SPEED, car: ManoeuvreCar = DEFAULT_CAR) -> Manoeuvre:
    path = handling_track_path()
    return Manoeuvre(
        name=case_name("handling_track", car), title=f"Closed handling track at constant speed {speed:g} m/s",
        path=path, speed=constant_speed(path, speed), s_start=0.0, s_stop=path.length, sample_rate=20.0,
        notes=(f"One lap at constant {speed:g} m/s (the paper drives its Nardo lap at {TRACK_PAPER_SPEED:g} m/s, "
               f"beyond the tire limit in the last corner; at {TRACK_PAPER_SPEED:g} m/s the MB car lifts a wheel in the "
               f"R 70 m corner 3, so the reference stays below it: reference_data/README.md)."),
        parameters={"speed": speed, "paper_speed": TRACK_PAPER_SPEED}, car=car)


# ----------------------------------------------------------------------------------------- cases

# the manoeuvres; a case is one of them driven by one car: the bare name for DEFAULT_CAR (the BMW's cases,
# chicane_050 ...), `<manoeuvre>_<car name>` for any other car (dlc_080_ford_escort)
CASE_NAMES: tuple[str, ...] = tuple(f"chicane_{p:03d}" for p in CHICANE_FRACTIONS) + (
    "dlc_080", f"circle_r{int(CIRCLE_RADIUS)}", "handling_track")
MANOEUVRE_NAMES = CASE_NAMES
_CASE_RE = re.compile(r"^[a-z][a-z0-9_]{0,63}$")


def case_name(manoeuvre: str, car: ManoeuvreCar = DEFAULT_CAR) -> str:
    """The case name of a manoeuvre driven by `car`."""
    return manoeuvre if car.name == DEFAULT_CAR.name else f"{manoeuvre}_{car.name}"


def split_case_name(name: str) -> tuple[str, str | None]:
    """(manoeuvre, car name or None for DEFAULT_CAR) of a case name; raises ValueError for a name that is
    not one of the manoeuvres, with or without a car suffix."""
    if not isinstance(name, str) or not _CASE_RE.match(name):
        raise ValueError(f"malformed case name {name!r}: lower-case letters, digits and '_' only, "
                         f"starting with a letter")
    if name in MANOEUVRE_NAMES:
        return name, None
    for base in sorted(MANOEUVRE_NAMES, key=len, reverse=True):
        if name.startswith(base + "_") and _CAR_RE.match(name[len(base) + 1:]):
            return base, name[len(base) + 1:]
    raise ValueError(f"unknown case {name!r}: choose one of {', '.join(MANOEUVRE_NAMES)}, "
                     f"optionally with a car suffix (dlc_080_ford_escort)")


def validate_case_name(name: str) -> str:
    split_case_name(name)
    return name


def get_manoeuvre(name: str, car: ManoeuvreCar | None = None) -> Manoeuvre:
    """The manoeuvre of case `name` driven by `car` (default: DEFAULT_CAR for a bare name). A name with a
    car suffix needs that car (its limits come from its parameter set or the case's provenance.json)."""
    base, suffix = split_case_name(name)
    if car is None:
        if suffix is not None:
            raise ValueError(f"case {name!r} is driven by car {suffix!r}: its manoeuvre needs that car's data "
                             f"(from its parameter set, or the case's provenance.json)")
        car = DEFAULT_CAR
    if (suffix or DEFAULT_CAR.name) != car.name:
        raise ValueError(f"case {name!r} names car {suffix or DEFAULT_CAR.name!r}, but the car given is {car.name!r}")
    if base.startswith("chicane_"):
        return chicane(int(base.split("_")[1]), car=car)
    if base == "dlc_080":
        return double_lane_change(80.0, car=car)
    if base.startswith("circle_"):
        return steady_state_circle(car=car)
    if base == "handling_track":
        return handling_track(car=car)
    raise AssertionError(base)  # pragma: no cover
