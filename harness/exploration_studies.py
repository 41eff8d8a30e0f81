"""The trajectory-exploration studies of Section IV-C/D with PRONTO: their configuration and drivers.

chicane (Algorithm 4): the reference traces chicane_050 ... chicane_100 as desired curves (inputs 0,
lightly weighted); errors against each step's reference. track (Algorithm 5): constant speed on a
circuit (default the study circuit, harness.exploration.study_track_path) over a range of speeds,
LT2-CAR quasi-static desired curves, for the LT-CAR and the bicycle model; or a user's circuit from a
centreline file (TrackStudy.centerline, harness.centerline). Each study writes optimal
trajectories (CSV), one iteration log per continuation step, and a Fig. 6 / Fig. 7-like PNG into its
output folder and returns a summary (the command writes it as summary.json).

The optimizer controls u = (delta, kappa), kappa the driven axle's slip, the other axle's slip 0
(Section II of the paper); inputs="all" frees both slips (harness.exploration.controlled_inputs).
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from harness.centerline import track_limits
from harness.crosscheck import default_reference_dir, read_case
from harness.exploration import (
    INPUTS,
    STUDY_TRACK_LAST_RADIUS,
    controlled_inputs,
    corner_figures,
    corner_window,
    exploration_strategy,
    full_inputs,
    last_corner_figures,
    last_corner_window,
    path_figures,
    quasi_static_curve,
    reference_curve,
    reference_errors,
    speed,
    speed_deficit,
    straightest_station,
    study_track_path,
)
from harness.exploration_report import plot_chicane, plot_track, plot_track_overview
from harness.fmi import STATE_NAMES
from harness.manoeuvres import TRACK_LAST_RADIUS, constant_speed, handling_track_path
from harness.presets import resolve_car
from harness.pronto.barrier import vehicle_constraints
from harness.pronto.fmi_model import FmiModel
from harness.pronto.regulator import RegulatorWeights
from harness.pronto.solver import IterationRecord, ProntoOptions
from harness.quasi_static import QuasiStaticSolver

IterationCallback = Callable[[str, str, IterationRecord], None]   # (model label, curve name, record)

# regulator of the projection (19): Q over the states, R per input
REG_Q = np.diag([1.0, 1.0, 10.0, 1.0, 1.0, 1.0])
REG_R = {"delta": 1.0, "kappa_driven": 10.0, "kappa_undriven": 10.0}
# cost weights. chicane: track the reference's states, desired inputs zero and lightly weighted; the
# slip of the axle that is not driven (its brakes; --inputs all) weighted 1, since with all three inputs
# light the front/rear split of the longitudinal force is nearly redundant and the problem badly
# conditioned (docs/pronto.md). track: positions and speed, light inputs; steering 1 (with 0.01 the
# optimum at the limit steers 80 deg spikes through the front tire to brake with it).
CHICANE_Q = np.diag([1.0, 1.0, 10.0, 1.0, 1.0, 10.0])
CHICANE_R = {"delta": 1e-3, "kappa_driven": 1e-2, "kappa_undriven": 1.0}
TRACK_Q = np.diag([1.0, 1.0, 0.01, 1.0, 0.01, 0.01])
TRACK_R = {"delta": 1.0, "kappa_driven": 0.01, "kappa_undriven": 1.0}
DEFAULT_INPUTS = {"chicane": "all", "track": "driven"}
# PRONTO in the studies: Levenberg-Marquardt steps where the second-order model is indefinite (the better
# of them and the first-order direction), the FMU's limits kept by the barrier method; at the tire limit
# the fallback "best" without constraints stalls at the iteration cap (docs/pronto.md)
STUDY_FALLBACK = "lm-best"


def study_options(tol: float = 1e-7, max_iter: int = 40, fallback: str = STUDY_FALLBACK,
                  constraints: bool = True) -> ProntoOptions:
    """PRONTO's options of the exploration studies (and of `explore`'s defaults)."""
    return ProntoOptions(tol=tol, max_iter=max_iter, fallback=fallback,
                         constraints=vehicle_constraints if constraints else None)
DEFAULT_START_STATION = 200.0   # m, on the built-in circuits' main straight
STRAIGHT_CURVATURE = 1e-6       # 1/m: an open centreline whose |curvature| stays below this is a straight


def input_weights(weights: dict[str, float], names, driven_axle: str) -> np.ndarray:
    """diag R over the model's inputs from a map delta / kappa_driven / kappa_undriven."""
    def key(n):
        if n == "delta":
            return n
        return "kappa_driven" if n == f"kappa_{driven_axle}" else "kappa_undriven"
    return np.diag([weights[key(n)] for n in names])




CHICANE_PERCENTS = (50, 60, 70, 80, 90, 100)   # the chicane family of the reference cases


@dataclass
class ChicaneStudy:
    """Options of the chicane study (Algorithm 4)."""

    car: str | None = None                      # default: the last reference's car (its thresholds.json)
    fmu: str | None = None
    percents: Sequence[int] = CHICANE_PERCENTS
    references: str | Path | None = None        # default: the reference folder
    cases: Sequence[str] | None = None          # a user's own references (folders or names under references),
                                                # mildest first, instead of the chicane family's percents
    inputs: str | None = None                   # "driven" or "all" (default DEFAULT_INPUTS["chicane"])
    options: ProntoOptions = field(default_factory=study_options)
    plot: bool = True


@dataclass
class TrackStudy:
    """Options of the constant-speed circuit study (Algorithm 5)."""

    car: str | None = None                      # default sports
    fmu: str | None = None
    speeds: Sequence[float] = (20.0, 21.0, 22.0, 23.0, 24.0, 25.0)
    dt: float = 0.05
    track: str = "study"                        # "study" or "handling"
    last_radius: float | None = None            # study circuit only (default STUDY_TRACK_LAST_RADIUS)
    start_station: float | None = None          # default 200 m on the built-in circuits, straightest_station
    #                                             on a centreline (the middle of its longest straight)
    centerline: str | Path | None = None        # a user's circuit (harness.centerline), instead of `track`
    axes: str = "x_east_y_north"                # the centreline file's axes (harness.centerline.AXES)
    smoothing: float | str = "auto"             # RMS distance [m] the spline may keep from the points, or "auto"
    closed: bool | None = None                  # None: decided from the data
    half_width: float = 0.9                     # m, the car's half width for the track limits
    variants: Sequence[str] = ("lt_car", "bicycle")
    inputs: str | None = None                   # default DEFAULT_INPUTS["track"]
    options: ProntoOptions = field(default_factory=study_options)
    plot: bool = True


def parse_speeds(spec: str) -> list[float]:
    """'first:last:step' -> the speeds [m/s]."""
    try:
        a, b, s = (float(v) for v in spec.split(":"))
    except ValueError:
        raise ValueError(f"speeds {spec!r}: expected first:last:step, e.g. 20:25:1") from None
    if not (a > 0 and b >= a and s > 0):
        raise ValueError(f"speeds {spec!r}: need first:last:step with 0 < first <= last, step > 0")
    return [float(v) for v in np.arange(a, b + 0.5 * s, s)]


def _run_continuation(model, curves, weights, options, label, driven_axle, on_iteration=None):
    """Algorithm 3; on_iteration(label, curve_name, record) after every PRONTO iteration."""
    reg = RegulatorWeights(REG_Q, input_weights(REG_R, model.input_names, driven_axle))
    callback = None if on_iteration is None else (lambda i, rec: on_iteration(label, curves[i].name, rec))
    return exploration_strategy(model, curves, weights, reg, options, on_iteration=callback)


def _loads(model, X, U):
    Uf = np.vstack([U, U[-1:]])
    return model.outputs(X, Uf, ["load_front", "load_rear"])


def _write_traj(path: Path, curve, X, U, input_names, loads, extra: dict[str, np.ndarray] | None = None) -> None:
    Uf = full_inputs(np.vstack([U, U[-1:]]), input_names)   # the last held input repeated at t_N
    cols = {"time": curve.t}
    for i, n in enumerate(STATE_NAMES):
        cols[n] = X[:, i]
    for i, n in enumerate(INPUTS):
        cols[n] = Uf[:, i]
    cols["load_front"], cols["load_rear"] = loads[:, 0], loads[:, 1]
    for i, n in enumerate(STATE_NAMES):
        cols[f"desired_{n}"] = curve.xd[:, i]
    for i, n in enumerate(INPUTS):
        cols[f"desired_{n}"] = curve.ud[:, i]
    cols["desired_station"] = curve.station
    for k, v in (extra or {}).items():
        cols[k] = v
    names = list(cols)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(cols[n] for n in names)):
            w.writerow([f"{v:.10g}" for v in row])


def _write_log(path: Path, result) -> None:
    rows = result.log_rows()
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _step_summary(step) -> dict:
    r = step.result
    taken = [rec for rec in r.log if rec.step > 0]
    return {"name": step.curve.name, "grid_points": len(step.curve.t), "iterations": r.iterations,
            "converged": r.converged, "status": r.status, "final_cost": r.cost,
            "initial_cost": r.log[0].cost if r.log else None,
            "minus_dg_zeta": [-rec.dg_zeta for rec in r.log],
            "step_lengths": [rec.step for rec in taken],
            "full_steps": sum(rec.step == 1.0 for rec in taken),
            "directions": [rec.direction for rec in r.log],
            "first_order_fallbacks": sum(rec.direction == "first-order" for rec in r.log),
            "shifted_directions": sum(rec.direction == "second-order-shifted" for rec in r.log),
            "optimality_residual": r.optimality, "dynamics_residual": r.residual, "seconds": step.seconds}


def weights_doc(Q, R, names, driven_axle):
    return {"states": list(STATE_NAMES), "Q_diag": np.diag(Q).tolist(), "inputs": list(names),
            "R_diag": np.diag(input_weights(R, names, driven_axle)).tolist(), "P1": "Q",
            "regulator_Q_diag": np.diag(REG_Q).tolist(),
            "regulator_R_diag": np.diag(input_weights(REG_R, names, driven_axle)).tolist()}



# ---------------------------------------------------------------------------------- chicane

def chicane_case_dir(root: Path, percent: int) -> Path:
    return Path(root) / f"chicane_{percent:03d}"


def missing_chicane_percents(root: Path, percents=CHICANE_PERCENTS) -> list[int]:
    """The percents whose chicane reference trace root does not hold."""
    return [p for p in percents if not (chicane_case_dir(root, p) / f"chicane_{p:03d}_ref.csv").is_file()]


def chicane_cases(root: Path, percents):
    cases = []
    for p in percents:
        d = chicane_case_dir(root, p)
        if missing_chicane_percents(root, [p]):
            raise FileNotFoundError(f"{d}: chicane reference trace missing (the chicane study needs "
                                    f"reference_data/chicane_050 ... chicane_100)")
        cases.append(read_case(d))
    return cases


def reference_cases(root: Path, names: Sequence[str]):
    """A user's reference cases for Algorithm 4: each a case folder, or a case name under root."""
    cases = []
    for name in names:
        d = Path(name) if Path(name).is_dir() else root / name
        if not d.is_dir():
            raise FileNotFoundError(f"{name}: no such case folder (neither a folder nor a case under {root})")
        cases.append(read_case(d))
    return cases


def run_chicane_study(opts: ChicaneStudy, out: Path, on_iteration: IterationCallback | None = None) -> dict:
    """Algorithm 4 on the chicane reference traces (or a user's own references, opts.cases, mildest first);
    writes its files into out, returns the summary."""
    root = default_reference_dir() if opts.references is None else Path(opts.references)
    cases = reference_cases(root, opts.cases) if opts.cases else chicane_cases(root, list(opts.percents))
    from harness.validation import car_for
    car = car_for(cases[-1], opts.car)   # --car, else the last reference's car; none named: refused
    names = controlled_inputs(car.driven_axle, opts.inputs or DEFAULT_INPUTS["chicane"])
    model = FmiModel(opts.fmu, parameters=car.parameters, inputs=names)
    curves = [reference_curve(c) for c in cases]
    R = input_weights(CHICANE_R, names, car.driven_axle)
    steps = _run_continuation(model, curves, lambda c: (CHICANE_Q, R, CHICANE_Q), opts.options, "chicane",
                              car.driven_axle, on_iteration)
    summary = {"study": "chicane (Algorithm 4)", "own_references": bool(opts.cases), "car": car.name,
               "driven_axle": car.driven_axle,
               "inputs": list(names), "fallback": opts.options.fallback,
               "weights": weights_doc(CHICANE_Q, CHICANE_R, names, car.driven_axle),
               "steps": [], "all_converged": all(s.result.converged for s in steps) and len(steps) == len(curves)}
    if len(steps) < len(curves):   # the continuation stopped early
        summary["not_attempted"] = {"chicane": [c.name for c in curves[len(steps):]]}
    for s in steps:
        X, U = s.result.traj.X, s.result.traj.U
        loads = _loads(model, X, U)
        _write_traj(out / f"optimal_{s.curve.name}.csv", s.curve, X, U, names, loads)
        _write_log(out / f"iterations_{s.curve.name}.csv", s.result)
        entry = _step_summary(s)
        entry["errors"] = reference_errors(X, loads, s.curve)
        summary["steps"].append(entry)
    last = steps[-1]
    summary["errors_vs_100"] = summary["steps"][-1]["errors"] if last.curve.name.endswith("100") else None
    summary["paper_figures_vs_adams"] = {"max_path_error_m": 0.2, "max_v_x_error_m_s": 0.36, "max_v_y_error_m_s": 0.22}
    summary["headline"] = {"all_converged": summary["all_converged"],
                           "iterations": {e["name"]: e["iterations"] for e in summary["steps"]},
                           "errors_vs_100": summary["errors_vs_100"]}
    if opts.plot:
        plot_chicane(out / "fig6_chicane.png", model, steps)
    model.close()
    return summary


# ------------------------------------------------------------------------------------ track

def track_curves(car, path, speeds, dt, s_start, s_stop=None):
    """The LT2-CAR quasi-static desired curves of one lap from s_start (to s_stop, default one lap on)
    at each speed (Algorithm 5)."""
    s_stop = s_start + path.length if s_stop is None else s_stop
    with QuasiStaticSolver(car, variant="lt2_car") as lt2:
        return [quasi_static_curve(f"track_{v:g}", path, constant_speed(path, v), s_start, s_stop, dt, lt2)
                for v in speeds]


def run_track_study(opts: TrackStudy, out: Path, on_iteration: IterationCallback | None = None) -> dict:
    """Algorithm 5 at constant speeds on a circuit, LT-CAR and the bicycle model; writes its files into out,
    returns the summary."""
    car = resolve_car(opts.car or "sports")
    if "variant" in car.parameters:   # the study runs each of opts.variants: the file's would be overridden
        raise ValueError(f"car {car.name}: its file sets variant = {car.parameters['variant']:g}, but the circuit "
                         "study runs the variants of --variants (default lt_car,bicycle): remove 'variant' from the "
                         "car file")
    track = None
    if opts.centerline is not None:
        from harness.centerline import load_centerline
        if opts.last_radius is not None:
            raise ValueError("--last-radius applies to the study circuit only, not to a --centerline")
        if opts.track != "study":
            raise ValueError(f"--track {opts.track} and --centerline: choose one circuit")
        if not (opts.half_width >= 0 and np.isfinite(opts.half_width)):
            raise ValueError(f"--half-width must be >= 0 m, got {opts.half_width}")
        track = load_centerline(opts.centerline, axes=opts.axes, closed=opts.closed, smoothing=opts.smoothing)
        path = track.path
        radius = track.report.min_radius_m
    elif opts.track == "handling":
        if opts.last_radius is not None:
            raise ValueError("--last-radius applies to the study circuit only")
        radius, path = TRACK_LAST_RADIUS, handling_track_path()
    else:
        radius = STUDY_TRACK_LAST_RADIUS if opts.last_radius is None else opts.last_radius
        path = study_track_path(radius)
    speeds = list(opts.speeds)
    variants = list(opts.variants)
    if opts.start_station is not None:
        s_start = float(opts.start_station)
    elif track is None:
        s_start = DEFAULT_START_STATION
    else:
        s_start = straightest_station(path) if path.closed else 0.0
    if not path.closed and not 0.0 <= s_start < path.length:
        raise ValueError(f"--start-station {s_start:g} m: outside the open track's stations 0-{path.length:.1f} m")
    s_start = float(s_start % path.length) if path.closed else s_start
    # the corner of the figures: the lap's last corner on the built-in circuits (they end in one), else
    # the tightest corner (largest |curvature|)
    if track is not None and not path.closed and float(np.abs(path.kappa).max()) < STRAIGHT_CURVATURE:
        corner, corner_label = (0.0, float(path.length)), "the whole straight"   # no corner to look at
    else:
        corner = None if track is None else corner_window(path)
        corner_label = "last corner" if corner is None else "tightest corner"
    # a closed circuit: one lap from s_start; an open track: from s_start to its end
    curves = track_curves(car, path, speeds, opts.dt, s_start, None if path.closed else path.length)
    names = controlled_inputs(car.driven_axle, opts.inputs or DEFAULT_INPUTS["track"])
    summary = {"study": "circuit at constant speed (Algorithm 5)", "car": car.name, "driven_axle": car.driven_axle,
               "inputs": list(names), "fallback": opts.options.fallback, "track": path.description,
               "track_length_m": path.length, "last_corner_radius_m": radius, "start_station_m": s_start,
               "speeds": speeds, "dt": opts.dt, "variants": variants,
               "weights": weights_doc(TRACK_Q, TRACK_R, names, car.driven_axle), "all_converged": True}
    summary["desired_max_a_lat_m_s2"] = {c.name: float(np.abs(c.extra["a_lat"]).max()) for c in curves}
    try:
        fold = {}
        for variant in variants:
            with QuasiStaticSolver(car, variant=variant) as qs:
                fold[variant] = {f"{v:g}": qs.fold_a_lat(v) for v in speeds}
        summary["fold_a_lat_m_s2"] = fold
        summary["desired_beyond_fold_fraction"] = {
            variant: {c.name: float(np.mean(np.abs(c.extra["a_lat"]) > fold[variant][f"{v:g}"]))
                      for c, v in zip(curves, speeds)} for variant in variants}
    except Exception as exc:  # the fold is context only
        summary["fold_a_lat_m_s2"] = str(exc)
    R = input_weights(TRACK_R, names, car.driven_axle)
    results = {}
    a_lat = {}
    for variant in variants:
        model = FmiModel(opts.fmu, parameters={**car.parameters, "variant": variant}, inputs=names)
        steps = _run_continuation(model, curves, lambda c: (TRACK_Q, R, TRACK_Q), opts.options, variant,
                                  car.driven_axle, on_iteration)
        entries = []
        for s in steps:
            X, U = s.result.traj.X, s.result.traj.U
            v_d = float(s.curve.extra["v"][0])
            fig, st, off = path_figures(X, path, s_start, v_d)
            if corner is None:
                fig.update(last_corner_figures(X, st, off, path, v_d))
            else:
                fig.update(corner_figures(X, st, off, path, v_d, corner, prefix="corner"))
            loads = _loads(model, X, U)
            ay = model.outputs(X, np.vstack([U, U[-1:]]), ["a_y"])[:, 0]
            a_lat[(variant, s.curve.name)] = (st, ay)
            extra = {"station": st, "path_error": off, "a_y": ay}
            e = _step_summary(s)
            if track is not None and track.has_widths:
                lim = track_limits(track, X, opts.half_width, s0=s_start)
                e["track_limits"] = lim.as_dict()
                extra["track_excursion"] = lim.excursion
            _write_traj(out / f"optimal_{variant}_{s.curve.name}.csv", s.curve, X, U, names, loads, extra)
            _write_log(out / f"iterations_{variant}_{s.curve.name}.csv", s.result)
            fig["max_abs_a_y_m_s2"] = float(np.abs(ay).max())
            e["figures"] = fig
            entries.append(e)
        summary[variant] = entries
        if len(steps) < len(curves):   # the continuation stopped early
            summary.setdefault("not_attempted", {})[variant] = [c.name for c in curves[len(steps):]]
        summary["all_converged"] &= all(s.result.converged for s in steps) and len(steps) == len(curves)
        results[variant] = steps
        model.close()
    summary["headline"] = {"all_converged": summary["all_converged"], **{
        variant: {e["name"]: {"iterations": e["iterations"], "converged": e["converged"],
                              "max_path_error_m": e["figures"]["max_path_error_m"],
                              "min_speed_m_s": e["figures"]["min_speed_m_s"],
                              "min_speed_station_m": e["figures"]["min_speed_station_m"],
                              **({"within_track": e["track_limits"]["within"]} if "track_limits" in e else {})}
                  for e in summary[variant]} for variant in variants}}
    if "lt_car" in results and "bicycle" in results:
        summary["lt_car_slower"] = _slowdown(results, path, s_start)
    if opts.plot and results:
        plot_track(out / "fig7_track.png", path, curves, results, radius, s_start,
                   INPUTS.index(f"kappa_{car.driven_axle}"), window=corner,
                   corner_label=corner_label)
        fold_all = summary["fold_a_lat_m_s2"] if isinstance(summary["fold_a_lat_m_s2"], dict) else {}
        fold_last = {variant: fold_all.get(variant, {}).get(f"{float(steps[-1].curve.extra['v'][0]):g}")
                     for variant, steps in results.items() if steps}   # at each model's last speed
        plot_track_overview(out / "track_overview.png", path, track, results, a_lat, s_start, fold_last,
                            summary.get("lt_car_slower"), opts.half_width,
                            last_corner_window(path) if corner is None else corner,
                            corner_label)
    if track is not None:
        from harness.centerline import plot_centerline
        ref = results.get("lt_car") or next(iter(results.values()), None)
        X_last = ref[-1].result.traj.X if ref else None
        lim = (track_limits(track, X_last, opts.half_width, s0=s_start)
               if X_last is not None and track.has_widths else None)
        summary["centerline"] = track.report.as_dict()
        summary["centerline_lines"] = track.report.lines()
        summary["corner_window_m"] = list(corner)
        summary["half_width_m"] = opts.half_width if track.has_widths else None
        if opts.plot:
            plot_centerline(track, out / "centerline.png", trajectory=X_last, limits=lim)
    return summary


SLOWER_THRESHOLD = 0.1   # m/s: the LT-CAR "slower" than the bicycle model by more than this


def _slowdown(results: dict, path, s_start: float, threshold: float = SLOWER_THRESHOLD) -> list[dict]:
    """Per speed both models reached: where the LT-CAR is slower than the bicycle model by more than
    threshold (speed_deficit on the stations of the lap)."""
    bic = {s.curve.name: s for s in results["bicycle"]}
    out = []
    for s in results["lt_car"]:
        b = bic.get(s.curve.name)
        if b is None:
            continue
        st_l, _ = path.project_many(s.result.traj.X[:, 0], s.result.traj.X[:, 1], s0=s_start)
        st_b, _ = path.project_many(b.result.traj.X[:, 0], b.result.traj.X[:, 1], s0=s_start)
        d = speed_deficit(st_l, speed(s.result.traj.X), st_b, speed(b.result.traj.X), threshold,
                          path.length if path.closed else None)
        out.append({"name": s.curve.name, **d})
    return out


