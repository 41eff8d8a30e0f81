"""The exploration strategy of Section IV-B (Algorithms 3 to 5) on top of PRONTO.

- `quasi_static_curve`: the desired curve from a path and a speed profile: at each time the
  equilibrium (15) for (v_d, v_d^2 sigma_d) from the equilibrium solver, x_qs = (x_d, y_d,
  chi_d - beta_qs, v_x, v_y, v_d sigma_d), u_qs the equilibrium inputs; beyond the fold, the
  LT2-CAR quasi-static point instead (it always exists).
- `reference_curve`: a reference trace (the chicane's "Adams" stand-in) as desired curve, inputs 0.
- `exploration_strategy`: Algorithm 3 (embedding and continuation over desired curves): each optimum,
  carried onto the next curve's grid by station, is the next initial trajectory; the first initial
  trajectory is the projection of the first desired curve.
- error figures: path error against a path or a reference, speed and side slip, axle loads.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from harness.fmi import STATE_NAMES
from harness.manoeuvres import RoadPath, Segment, SpeedProfile
from harness.pronto.cost import LeastSquaresCost
from harness.pronto.model import DiscreteModel, ModelEvaluationError
from harness.pronto.projection import ProjectionError, Trajectory
from harness.pronto.regulator import RegulatorWeights
from harness.pronto.solver import IterationRecord, ProntoOptions, ProntoResult, pronto
from harness.quasi_static import BeyondFoldError, QuasiStaticSolver

STATES = STATE_NAMES   # the LT-CAR FMU's states, as harness.fmi names them
INPUTS = ("delta", "kappa_front", "kappa_rear")   # the FMU's inputs; desired curves carry all three
INPUT_MODES = ("driven", "all")


def controlled_inputs(driven_axle: str, mode: str = "driven") -> tuple[str, ...]:
    """The inputs the optimizer controls. "driven" (the paper, Section II): u = (delta, kappa) with kappa
    the slip of the driven axle, the other axle's slip held at 0. "all": both slips free (braking on
    both axles); the front/rear split of the longitudinal force is then nearly redundant (it changes the
    states only through the tires' curvature and the combined-slip losses), so with light input weights
    the problem is badly conditioned (docs/pronto.md)."""
    if mode not in INPUT_MODES:
        raise ValueError(f"input mode must be one of {INPUT_MODES}, got {mode!r}")
    if mode == "all":
        return INPUTS
    if driven_axle not in ("front", "rear"):
        raise ValueError(f"driven axle must be 'front' or 'rear', got {driven_axle!r}")
    return ("delta", f"kappa_{driven_axle}")


def input_columns(names: Sequence[str]) -> list[int]:
    """Columns of INPUTS (a desired curve's ud) for a model's input names."""
    unknown = [n for n in names if n not in INPUTS]
    if unknown:
        raise ValueError(f"model inputs {unknown} are not among the exploration's {INPUTS}")
    return [INPUTS.index(n) for n in names]


def full_inputs(U: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """The model's inputs U (m, len(names)) widened to the FMU's three (held inputs 0)."""
    out = np.zeros((len(U), len(INPUTS)))
    out[:, input_columns(names)] = U
    return out


@dataclass
class DesiredCurve:
    name: str
    t: np.ndarray            # (N+1,) time grid from 0
    xd: np.ndarray           # (N+1, 6)
    ud: np.ndarray           # (N+1, 3)
    station: np.ndarray      # (N+1,) desired station on the path (continuous over laps)
    x0: np.ndarray           # initial state of the problem
    lt2_fallback: np.ndarray | None = None  # (N+1,) True where the LT2-CAR point replaced a missing equilibrium
    extra: dict = field(default_factory=dict)


# ------------------------------------------------------------------- the track study's circuit

STUDY_TRACK_LAST_RADIUS = 50.0


def study_track_path(last_radius: float = STUDY_TRACK_LAST_RADIUS, merge_last: bool = True) -> RoadPath:
    """The circuit of the constant-speed study (Algorithm 5): the handling track of harness.manoeuvres
    (handling_track_path: same straights, corners 1-10, 30 m clothoids), whose last two right-hand
    corners (R 90 m 45 deg, then R 70 m, into the main straight) are merged into one last corner of
    radius `last_radius` (default 50 m, about 100 deg) after the 500 m straight.

    Why a variant: the paper picks its Nardo lap speed, 25 m/s, so that the desired lateral acceleration
    in the last turn (a right bend after a straight, before the main straight) exceeds the tire limit.
    On the handling track the tightest corner (R 60 m) asks 10.4 m/s^2 at 25 m/s, below the sports
    car's fold (about 11.2 m/s^2), and its last corner is a short 55 deg bend, so nothing forces the
    car to slow down. Here the last corner asks 12.5 m/s^2 at 25 m/s (24 m/s: 11.5; 23 m/s: 10.6) over
    about 60 m of arc; every other corner stays below the limit at 25 m/s. The corner's angle closes the
    heading and the main and east straights are corrected to close the lap. With last_radius=70 and
    merge_last=False this is harness.manoeuvres.handling_track_path() exactly."""
    from harness import manoeuvres as mv

    corners = tuple(mv.TRACK_CORNERS)
    straights = (0.0,) + tuple(mv.TRACK_STRAIGHTS)     # before corners 2..11
    tail = 0.0
    if merge_last:
        corners, tail = corners[:-1], straights[-1]     # drop corner 11, keep the straight before it
        straights = straights[:-1]

    def segments(l_main: float, l_east: float) -> list[Segment]:
        return mv.track_segments(l_main, l_east, corners, straights, tail, last_radius)

    path, l_main, l_east = mv.closed_circuit(segments, "study track")
    last = 360.0 - math.degrees(sum((g.k0 + g.k1) / 2 * g.length for g in segments(l_main, l_east)[:-3]))
    desc = ("harness.manoeuvres handling track with " + ("its last two corners merged into one last corner"
            if merge_last else "the last corner") + f" of R {last_radius:g} m, {last:.0f} deg, before the main "
            f"straight: {path.length:.0f} m, main straight {l_main:.1f} m, east straight {l_east:.1f} m")
    return RoadPath(path.s, path.x, path.y, path.psi, path.kappa, True, desc)


def station_of_time(speed: SpeedProfile, s_start: float, s_stop: float, t: np.ndarray) -> np.ndarray:
    """Inverts the profile's time law t(s) on [s_start, s_stop]."""
    s_fine = np.linspace(s_start, s_stop, max(2000, int((s_stop - s_start) / 0.1)))
    v = speed.speed_at(s_fine)
    tt = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(s_fine) / (v[1:] + v[:-1]))])
    return np.interp(t, tt, s_fine)


def profile_duration(speed: SpeedProfile, s_start: float, s_stop: float) -> float:
    s_fine = np.linspace(s_start, s_stop, max(2000, int((s_stop - s_start) / 0.1)))
    v = speed.speed_at(s_fine)
    return float(np.sum(2.0 * np.diff(s_fine) / (v[1:] + v[:-1])))


def quasi_static_curve(name: str, path: RoadPath, speed: SpeedProfile, s_start: float, s_stop: float, dt: float,
                       solver: QuasiStaticSolver, fallback: QuasiStaticSolver | None = None) -> DesiredCurve:
    """The quasi-static desired curve (Section IV-B) sampled every ~dt seconds."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"time step dt must be a finite number > 0 s, got {dt}")
    T = profile_duration(speed, s_start, s_stop)
    n = max(2, int(round(T / dt)))
    t = np.linspace(0.0, T, n + 1)
    s = station_of_time(speed, s_start, s_stop, t)
    x, y = path.position_at(s)
    chi = np.unwrap(path.heading_at(s))   # continuous heading (a closed path wraps at its end station)
    sigma = path.curvature_at(s)
    v = speed.speed_at(s)
    xd = np.zeros((n + 1, 6))
    ud = np.zeros((n + 1, 3))
    fb = np.zeros(n + 1, bool)
    warm = warm2 = None
    for k in range(n + 1):
        a_lat = float(v[k] ** 2 * sigma[k])
        try:
            eq = solver.solve(float(v[k]), a_lat, warm=warm)
            warm = eq
        except BeyondFoldError:
            if fallback is None:
                raise
            eq = fallback.solve(float(v[k]), a_lat, warm=warm2)
            warm2 = eq
            fb[k] = True
        _, _, _, vx, vy, r = eq.state
        xd[k] = (x[k], y[k], chi[k] - eq.beta, vx, vy, r)      # psi = chi - beta: velocity heading minus side slip
        ud[k] = eq.input
    return DesiredCurve(name, t, xd, ud, s, xd[0].copy(), fb, {"v": v, "a_lat": v**2 * sigma})


def reference_curve(case, start: float | None = None, stop: float | None = None, every: int = 1) -> DesiredCurve:
    """A harness.crosscheck.Case's reference trace as desired curve, between StartTime and StopTime (or
    the given times, e.g. for a reduced problem), every `every`-th sample; desired inputs zero."""
    if every < 1:
        raise ValueError("every must be a positive integer")
    ref = case.reference
    t = ref.time
    lo = case.start_time if start is None else start
    hi = case.stop_time if stop is None else stop
    keep = np.flatnonzero((t >= lo - 1e-9) & (t <= hi + 1e-9))[::every]
    if len(keep) < 3:
        raise ValueError(f"{case.name}: fewer than 3 reference samples between {lo} and {hi} s")
    X = ref.matrix(list(STATES))[keep]
    tt = t[keep] - t[keep][0]
    return DesiredCurve(case.name, tt, X, np.zeros((len(tt), 3)), ref["station"][keep], X[0].copy(), None,
                        {"load_front": ref["load_front"][keep], "load_rear": ref["load_rear"][keep],
                         "lateral_offset": ref["lateral_offset"][keep]})


def remap_by_station(traj: Trajectory, old: DesiredCurve, new: DesiredCurve) -> Trajectory:
    """Carries an optimum of `old` onto the grid of `new`: at each new time, the state/input the old
    optimum had when its desired curve passed the station the new desired curve passes then, with the
    velocity states (v_x, v_y, psi_dot) scaled by the ratio of the desired speeds there, so that the
    curve is kinematically consistent with the new timing (same path and side slip, new speed)."""
    t_old = np.interp(new.station, old.station, old.t)
    X = np.column_stack([np.interp(t_old, old.t, traj.X[:, i]) for i in range(traj.X.shape[1])])
    Uo = np.vstack([traj.U, traj.U[-1:]])
    U = np.column_stack([np.interp(t_old, old.t, Uo[:, i]) for i in range(Uo.shape[1])])
    v_old = np.interp(t_old, old.t, np.hypot(old.xd[:, 3], old.xd[:, 4]))
    v_new = np.hypot(new.xd[:, 3], new.xd[:, 4])
    X[:, 3:6] *= (v_new / v_old)[:, None]
    X[0] = new.x0
    return Trajectory(X, U[:-1])


def constant_speed(curve: DesiredCurve) -> float | None:
    """The continuation parameter of a constant-speed desired curve (Algorithm 5): its speed, when the
    curve's `extra["v"]` is one constant value (to 1e-9 relative), else None (no secant predictor)."""
    v = curve.extra.get("v")
    if v is None:
        return None
    v = np.asarray(v, float)
    if v.size == 0 or not np.all(np.isfinite(v)) or np.ptp(v) > 1e-9 * max(1.0, float(np.abs(v).max())):
        return None
    return float(v[0])


def secant_ratio(p_older: float | None, p_last: float | None, p_new: float | None) -> float | None:
    """(p_new - p_last) / (p_last - p_older) for a continuation moving monotonically through the three
    parameters, else None (a parameter missing, repeated, or the direction reversed)."""
    if p_older is None or p_last is None or p_new is None:
        return None
    if not (p_last - p_older) * (p_new - p_last) > 0:
        return None
    return (p_new - p_last) / (p_last - p_older)


def secant_predictor(older: Trajectory, older_curve: DesiredCurve, last: Trajectory, last_curve: DesiredCurve,
                     new: DesiredCurve, ratio: float) -> Trajectory:
    """The secant predictor of a continuation over a parameter p (predictor-corrector continuation, as in
    Algorithm 1): from the optima at p_{k-1} (`older`) and p_k (`last`), the start at p_{k+1}
    xi_0 = xi*(p_k) + ratio (xi*(p_k) - xi*(p_{k-1})), ratio = (p_{k+1} - p_k) / (p_k - p_{k-1}), with both
    optima taken as functions of the desired station (each carried onto the new grid by remap_by_station,
    velocity states scaled to the new desired speed), so the extrapolation acts on the shape of the optimum
    along the path (e.g. how much it slows and runs wide in a corner), not on its timing. ratio = 0 is
    remap_by_station(last). The first state stays the new curve's x0."""
    if not np.isfinite(ratio) or ratio < 0:
        raise ValueError(f"secant ratio must be a finite number >= 0, got {ratio!r}")
    a = remap_by_station(older, older_curve, new)
    b = remap_by_station(last, last_curve, new)
    X = b.X + ratio * (b.X - a.X)
    U = b.U + ratio * (b.U - a.U)
    X[0] = new.x0
    return Trajectory(X, U)


@dataclass
class StepResult:
    curve: DesiredCurve
    result: ProntoResult
    seconds: float
    input_names: tuple[str, ...] = INPUTS   # the model's inputs: the columns of result.traj.U
    start: str = ""                         # the initial trajectory: desired curve, last optimum, secant predictor


PREDICTORS = ("secant", "none")


def exploration_strategy(model: DiscreteModel, curves: Sequence[DesiredCurve],
                 weights: Callable[[DesiredCurve], tuple[np.ndarray, np.ndarray, np.ndarray]],
                 regulator: RegulatorWeights, options: ProntoOptions | None = None,
                 on_iteration: Callable[[int, IterationRecord], None] | None = None,
                 on_step: Callable[[int, StepResult], None] | None = None,
                 predictor: str = "none",
                 parameter: Callable[[DesiredCurve], float | None] = constant_speed) -> list[StepResult]:
    """Algorithm 3: xi_opt^i = PO_Newt(xi_0^i, xi_d^i), xi_0^{i+1} = xi_opt^i (remapped by station);
    xi_0^1 = P(xi_d^1). The desired inputs are the curve's columns of the model's inputs; `weights`
    returns (Q, R, P1) for the model's states and inputs.

    predictor="none" (default): each start is the last optimum. "secant": from the third curve on, when
    `parameter` gives each of the last three curves a continuation parameter (default: the constant speed
    of a constant-speed curve; None for other curves, e.g. the chicane's references) that changes
    monotonically, the start is secant_predictor's extrapolation of the last two optima (measured at the
    tire limit in docs/pronto.md: fewer iterations on some steps, more on others; not the default)."""
    if predictor not in PREDICTORS:
        raise ValueError(f"predictor must be one of {PREDICTORS}, got {predictor!r}")
    steps: list[StepResult] = []
    cols = input_columns(model.input_names)
    for i, curve in enumerate(curves):
        Q, R, P1 = weights(curve)
        ud = curve.ud[:, cols]
        cost = LeastSquaresCost(curve.t, curve.xd, ud, Q, R, P1)
        ratio = None
        if predictor == "secant" and i >= 2:
            ratio = secant_ratio(*(parameter(c) for c in (curves[i - 2], curves[i - 1], curve)))
        if i == 0:
            initial, start = Trajectory(curve.xd, ud[:-1]), "desired curve"
        elif ratio is not None:
            initial = secant_predictor(steps[-2].result.traj, steps[-2].curve, steps[-1].result.traj,
                                       steps[-1].curve, curve, ratio)
            start = f"secant predictor (ratio {ratio:.3g})"
        else:
            initial, start = remap_by_station(steps[-1].result.traj, steps[-1].curve, curve), "last optimum"
        t0 = time.perf_counter()
        callback = (lambda rec, i=i: on_iteration(i, rec)) if on_iteration else None
        try:
            res = pronto(model, cost, curve.x0, initial, regulator, options, callback=callback)
        except (ModelEvaluationError, ProjectionError) as exc:
            if ratio is None:
                raise
            # the extrapolated curve left the model's domain before the first iteration (e.g. a slip
            # extrapolated beyond the FMU's range): start from the last optimum instead
            initial = remap_by_station(steps[-1].result.traj, steps[-1].curve, curve)
            start = f"last optimum (the secant predictor's curve was refused: {exc})"
            res = pronto(model, cost, curve.x0, initial, regulator, options, callback=callback)
        step = StepResult(curve, res, time.perf_counter() - t0, tuple(model.input_names), start)
        steps.append(step)
        if on_step:
            on_step(i, step)
        if not res.converged:
            break
    return steps


# ------------------------------------------------------------------------------ error figures

def polyline_distance(px: np.ndarray, py: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    """Distance of each point p to the polyline q (the nearest of all its segments, exact)."""
    ax, ay, bx, by = qx[:-1], qy[:-1], qx[1:], qy[1:]
    ex, ey = bx - ax, by - ay
    L2 = np.maximum(ex * ex + ey * ey, 1e-300)
    out = np.empty(len(px))
    for k0 in range(0, len(px), 256):
        x = px[k0:k0 + 256, None]
        y = py[k0:k0 + 256, None]
        tpar = np.clip(((x - ax) * ex + (y - ay) * ey) / L2, 0.0, 1.0)
        d2 = (x - ax - tpar * ex) ** 2 + (y - ay - tpar * ey) ** 2
        out[k0:k0 + 256] = np.sqrt(d2.min(axis=1))
    return out


def side_slip(X: np.ndarray) -> np.ndarray:
    return np.arctan2(X[:, 4], X[:, 3])


def speed(X: np.ndarray) -> np.ndarray:
    return np.hypot(X[:, 3], X[:, 4])


def reference_errors(X: np.ndarray, loads: np.ndarray, curve: DesiredCurve) -> dict[str, float]:
    """Against a reference trace on the same grid: path error (distance of the optimal path to the
    reference path), same-time position error, v_x, v_y, psi_dot and axle-load errors."""
    ref = curve.xd
    path_err = polyline_distance(X[:, 0], X[:, 1], ref[:, 0], ref[:, 1])
    pos_err = np.hypot(X[:, 0] - ref[:, 0], X[:, 1] - ref[:, 1])
    out = {
        "max_path_error_m": float(path_err.max()),
        "rms_path_error_m": float(np.sqrt(np.mean(path_err**2))),
        "max_same_time_position_error_m": float(pos_err.max()),
        "max_v_x_error_m_s": float(np.abs(X[:, 3] - ref[:, 3]).max()),
        "max_v_y_error_m_s": float(np.abs(X[:, 4] - ref[:, 4]).max()),
        "max_psi_dot_error_rad_s": float(np.abs(X[:, 5] - ref[:, 5]).max()),
    }
    for j, name in enumerate(("load_front", "load_rear")):
        if name in curve.extra:
            r = curve.extra[name]
            e = loads[:, j] - r
            out[f"max_{name}_error_N"] = float(np.abs(e).max())
            out[f"rms_{name}_error_N"] = float(np.sqrt(np.mean(e**2)))
            out[f"{name}_correlation"] = float(np.corrcoef(loads[:, j], r)[0, 1])
            out[f"{name}_range_reference_N"] = [float(r.min()), float(r.max())]
            out[f"{name}_range_optimal_N"] = [float(loads[:, j].min()), float(loads[:, j].max())]
    return out


def path_figures(X: np.ndarray, path: RoadPath, s0: float, v_desired: float | None = None) -> dict:
    """Cross-track offset from the desired path, speed and side slip along the run."""
    st, off = path.project_many(X[:, 0], X[:, 1], s0=s0)
    v = speed(X)
    beta = side_slip(X)
    k = int(np.argmin(v))
    out = {"max_path_error_m": float(np.abs(off).max()), "rms_path_error_m": float(np.sqrt(np.mean(off**2))),
           "min_speed_m_s": float(v.min()), "min_speed_station_m": float(st[k] % path.length if path.closed else st[k]),
           "min_speed_xy_m": [float(X[k, 0]), float(X[k, 1])], "max_speed_m_s": float(v.max()),
           "max_abs_side_slip_deg": float(np.degrees(np.abs(beta).max())),
           "station_of_max_path_error_m": float(st[int(np.argmax(np.abs(off)))] % path.length if path.closed
                                               else st[int(np.argmax(np.abs(off)))])}
    if v_desired is not None:
        out["max_speed_deficit_m_s"] = float(v_desired - v.min())
    return out, st, off


def last_corner_window(path: RoadPath) -> tuple[float, float]:
    """Stations [start, end] of the circuit's last corner: the curved stretch that ends the lap (where
    the curvature is nonzero up to the end, clothoids included)."""
    curved = np.abs(path.kappa) > 1e-9
    if not curved[-2]:
        raise ValueError("the path does not end in a corner")
    k = len(curved) - 2
    while k > 0 and curved[k - 1]:
        k -= 1
    return float(path.s[k]), float(path.s[-1])


def last_corner_figures(X: np.ndarray, station: np.ndarray, offset: np.ndarray, path: RoadPath,
                        v_desired: float, margin: float = 100.0) -> dict:
    """Speed, side slip and path error in the last corner of a circuit lap and `margin` metres either
    side (the lap ends at the corner's exit, so the margin after it is on the next lap's main straight);
    `station`, `offset`: the trajectory's station (continuous over laps) and cross-track offset."""
    return corner_figures(X, station, offset, path, v_desired, last_corner_window(path), margin, "last_corner")


def corner_figures(X: np.ndarray, station: np.ndarray, offset: np.ndarray, path: RoadPath, v_desired: float,
                   window: tuple[float, float], margin: float = 100.0, prefix: str = "corner") -> dict:
    """Speed, side slip and path error within the corner `window` (stations [lo, hi] on the path, lo > hi
    when it wraps past station 0 of a closed path) and `margin` metres either side; keys start with
    `prefix`. `station`, `offset`: the trajectory's station (continuous over laps) and cross-track offset."""
    lo, hi = window
    L = path.length
    if path.closed:
        s = np.mod(station, L)
        a, b = lo - margin, hi + margin + (L if hi < lo else 0.0)     # b > a, may pass L
        near = ((s >= a) & (s <= b)) | ((s + L >= a) & (s + L <= b)) | ((s - L >= a) & (s - L <= b))
    else:
        s = station
        near = (s >= lo - margin) & (s <= hi + margin)
    k = np.flatnonzero(near)
    if k.size == 0:
        raise ValueError(f"the trajectory never comes within {margin:g} m of the corner at stations "
                         f"{lo:.1f}-{hi:.1f} m")
    v = speed(X)
    j = k[int(np.argmin(v[k]))]
    return {f"{prefix}_stations_m": [lo, hi], f"{prefix}_min_speed_m_s": float(v[j]),
            f"{prefix}_min_speed_station_m": float(s[j]),
            f"{prefix}_speed_deficit_m_s": float(v_desired - v[j]),
            f"{prefix}_max_abs_side_slip_deg": float(np.degrees(np.abs(side_slip(X[k])).max())),
            f"{prefix}_max_path_error_m": float(np.abs(offset[k]).max())}


CORNER_FRACTION = 0.25   # a corner: where |kappa| >= this x its peak curvature


def corner_window(path: RoadPath, s_peak: float | None = None, fraction: float = CORNER_FRACTION) -> tuple[float, float]:
    """Stations [lo, hi] of the corner around station s_peak (default: the path's largest |curvature|,
    the tightest corner): the connected stretch around it, in the sense of the bend at s_peak, where
    |kappa| >= fraction x |kappa(s_peak)| (a user's centreline has no exactly straight stretches, so a
    corner ends where its curvature has fallen to that fraction). On a closed path lo > hi when the
    corner wraps past station 0."""
    k = path.kappa
    n = len(k)
    i0 = int(np.argmax(np.abs(k))) if s_peak is None else int(np.clip(
        np.searchsorted(path.s, float(path._wrap(s_peak)), side="left"), 0, n - 1))
    peak = float(k[i0])
    if peak == 0.0:
        raise ValueError(f"no corner at station {float(path.s[i0]):.1f} m: the path is straight there")
    inside = np.sign(k) * np.sign(peak) * np.abs(k) >= fraction * abs(peak)
    if path.closed and inside.all():
        return 0.0, float(path.length)
    lo = hi = i0
    for step in (-1, 1):
        j = i0
        for _ in range(n - 1):
            nxt = j + step
            if path.closed:
                nxt %= n
            elif not 0 <= nxt < n:
                break
            if not inside[nxt]:
                break
            j = nxt
        if step < 0:
            lo = j
        else:
            hi = j
    return float(path.s[lo]), float(path.s[hi])


def station_range_text(start: float, end: float) -> str:
    """'170-180 m', or '177 m' for a range that rounds to one station (reports and terminal summaries)."""
    a, b = f"{start:.0f}", f"{end:.0f}"
    return f"{a} m" if a == b else f"{a}-{b} m"


def speed_deficit(station_a: np.ndarray, v_a: np.ndarray, station_b: np.ndarray, v_b: np.ndarray,
                  threshold: float = 0.1, length: float | None = None, gap: float = 5.0) -> dict:
    """Where run a is slower than run b by more than `threshold` [m/s], compared at the same station:
    b's speed interpolated on a's stations (both continuous over the lap). Returns the largest deficit
    v_b - v_a and its station, and the station ranges where it exceeds the threshold (each with its
    largest deficit; ranges less than `gap` metres apart are one range, so that a deficit oscillating
    about the threshold is not reported in pieces); with `length` (a closed path) the reported stations
    are wrapped into [0, length)."""
    sb = np.maximum.accumulate(np.asarray(station_b, float))   # projection jitter: keep it monotone
    d = np.interp(station_a, sb, v_b) - v_a
    wrap = (lambda s: float(s % length)) if length else float
    k = int(np.argmax(d))
    ranges = []
    station_a = np.asarray(station_a, float)
    idx = np.flatnonzero(d > threshold)
    if idx.size:
        breaks = np.flatnonzero((np.diff(idx) > 1) & (np.diff(station_a[idx]) >= gap))
        for a, b in zip(np.concatenate([[idx[0]], idx[breaks + 1]]), np.concatenate([idx[breaks], [idx[-1]]])):
            j = int(a) + int(np.argmax(d[a:b + 1]))
            ranges.append({"station_start_m": wrap(station_a[a]), "station_end_m": wrap(station_a[b]),
                           "max_deficit_m_s": float(d[j]), "station_of_max_m": wrap(station_a[j])})
    return {"threshold_m_s": threshold, "max_deficit_m_s": float(d[k]), "station_of_max_deficit_m": wrap(station_a[k]),
            "ranges": ranges}


STRAIGHT_RADIUS = 500.0   # m: a straight stretch for `straightest_station` is where the radius exceeds this


def straightest_station(path: RoadPath, radius: float = STRAIGHT_RADIUS) -> float:
    """A default start (and finish) station for a lap of a user's circuit: the middle of its longest
    stretch whose curvature stays below 1/radius (wrapped around station 0 on a closed path), so that
    the lap starts and ends at steady speed on a straight; with no such stretch, the station of the
    smallest |curvature|."""
    straight = np.abs(path.kappa) < 1.0 / radius
    n = len(straight)
    if not straight.any():
        return float(path.s[int(np.argmin(np.abs(path.kappa)))])
    if straight.all():
        return float(path.s[n // 2])
    # runs of straight samples; on a closed path start the scan at a curved sample so no run is split
    first = int(np.argmin(straight)) if path.closed else 0
    order = (np.arange(n) + first) % n if path.closed else np.arange(n)
    best_len, best_mid, run_start = 0, 0, None
    for pos, i in enumerate(np.append(order, -1)):
        on = i >= 0 and straight[i]
        if on and run_start is None:
            run_start = pos
        elif not on and run_start is not None:
            if pos - run_start > best_len:
                best_len, best_mid = pos - run_start, order[(run_start + pos - 1) // 2]
            run_start = None
    return float(path.s[int(best_mid)])


# ------------------------------------------------------------------- a circuit with a hairpin

HAIRPIN_RADIUS = 10.0
# (signed radius [m], turning angle [deg], clothoid length [m]) after the first corner and the east
# straight, each after its straight of HAIRPIN_STRAIGHTS; + = right. The hairpin (R 10 m, 180 deg) and a
# tight R 12 m right-hander are the corners beyond the tire limit at the study's speeds (the hairpin asks
# v^2/10: 11.5 m/s^2 at 10.7 m/s, the R 12 m corner 10.4 m/s^2 at 11.2 m/s); the rest stays below it.
HAIRPIN_CORNERS = ((HAIRPIN_RADIUS, 180.0, 8.0), (-25.0, -90.0, 10.0), (12.0, 90.0, 8.0), (-30.0, -40.0, 10.0))
HAIRPIN_STRAIGHTS = (80.0, 40.0, 40.0)   # before corners 2..4 of HAIRPIN_CORNERS


def _hairpin_corner(R: float, ang_deg: float, lc: float) -> list[Segment]:
    from harness import manoeuvres as mv
    k = 1.0 / R
    arc_len = abs(math.radians(ang_deg) * R) - lc      # a clothoid pair turns as much as an arc of length lc
    if arc_len <= 1.0:
        raise ValueError(f"corner R={R} of {ang_deg} deg is too short for {lc} m clothoids")
    return [mv.clothoid(lc, 0.0, k), Segment(arc_len, k, k), mv.clothoid(lc, k, 0.0)]


def hairpin_circuit_path() -> RoadPath:
    """A short clockwise circuit with a 10 m-radius hairpin: main straight (north), corner 1 (R 40 m,
    90 deg right), east straight, the hairpin (R 10 m, 180 deg right), a left R 25 m (90 deg), a right R 12 m
    (90 deg), a left R 30 m (40 deg), and a last right-hand corner of R 30 m whose angle closes the heading; the
    main and east straights are sized by manoeuvres.closed_circuit to close the lap."""
    from harness import manoeuvres as mv

    def segments(l_main: float, l_east: float) -> list[Segment]:
        segs = [mv.straight(l_main)] + _hairpin_corner(40.0, 90.0, 15.0) + [mv.straight(l_east)]
        for (R, ang, lc), ls in zip(HAIRPIN_CORNERS, (0.0,) + HAIRPIN_STRAIGHTS):
            if ls > 0:
                segs.append(mv.straight(ls))
            segs += _hairpin_corner(R, ang, lc)
        total = math.degrees(sum((g.k0 + g.k1) / 2 * g.length for g in segs))
        segs += [mv.straight(40.0)] + _hairpin_corner(30.0, 360.0 - total, 10.0)
        return segs

    path, l_main, l_east = mv.closed_circuit(segments, "hairpin circuit")
    desc = (f"hairpin circuit: {path.length:.0f} m clockwise, main straight {l_main:.1f} m, east straight "
            f"{l_east:.1f} m; corners R+40 90 deg, R+{HAIRPIN_RADIUS:g} 180 deg (hairpin), R-25 90 deg, R+12 90 deg, "
            f"R-30 40 deg, R+30 (closing)")
    return RoadPath(path.s, path.x, path.y, path.psi, path.kappa, True, desc)
