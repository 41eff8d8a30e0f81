"""`explore chicane|track`: the trajectory exploration studies of Section IV-C/D with PRONTO.

chicane: Algorithm 4, the reference traces chicane_050 ... chicane_100 as desired curves (inputs 0,
lightly weighted); errors against the 100 % reference. track: Algorithm 5, constant speed on the
study's circuit (harness.exploration.study_track_path: the handling track with a last corner beyond
the tire limit at 25 m/s) from 20 to 25 m/s, LT2-CAR quasi-static desired curves, for the LT-CAR and
the bicycle model. Writes optimal trajectories (CSV), one iteration log per continuation step,
summary.json and a Fig. 6 / Fig. 7-like PNG into --out.

The optimizer controls u = (delta, kappa), kappa the driven axle's slip, the other axle's slip 0
(Section II of the paper); `--inputs all` frees both slips (see harness.exploration.controlled_inputs).
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

STATE_NAMES = ("x", "y", "psi", "v_x", "v_y", "psi_dot")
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


def input_weights(weights: dict[str, float], names, driven_axle: str) -> np.ndarray:
    """diag R over the model's inputs from a map delta / kappa_driven / kappa_undriven."""
    def key(n):
        if n == "delta":
            return n
        return "kappa_driven" if n == f"kappa_{driven_axle}" else "kappa_undriven"
    return np.diag([weights[key(n)] for n in names])


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("explore", help="PRONTO trajectory exploration: chicane (Alg. 4) or handling track (Alg. 5)")
    p.add_argument("study", choices=("chicane", "track"))
    p.add_argument("--car", default=None, help="car preset or parameter file (chicane: the reference's car, "
                                               "else adams; track: sports)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--fmu", default=None, help="FMU path (default build/ltcar.fmu)")
    p.add_argument("--speeds", default="20:25:1", help="track: first:last:step speeds [m/s]")
    p.add_argument("--dt", type=float, default=0.05, help="track: time step of the grid [s]")
    p.add_argument("--track", choices=("study", "handling"), default="study",
                   help="track: the study circuit (harness.exploration.study_track_path: last corner beyond the "
                        "tire limit at 25 m/s) or harness.manoeuvres' handling track as it is")
    p.add_argument("--last-radius", type=float, default=None,
                   help="track: radius of the study circuit's last corner [m] (default 50)")
    p.add_argument("--start-station", type=float, default=200.0,
                   help="track: where on the main straight the lap starts and ends [m]")
    p.add_argument("--variants", default="lt_car,bicycle", help="track: model variants to run")
    p.add_argument("--percents", default="50,60,70,80,90,100", help="chicane: continuation steps (%% of a_max)")
    p.add_argument("--references", default=None, help="chicane: reference_data directory")
    p.add_argument("--inputs", choices=("driven", "all"), default=None,
                   help="controlled inputs: steering and the driven axle's slip (the paper; track default), or "
                        "all three (chicane default: the reference brakes on both axles, and the sports cars' "
                        "rear tires alone brake at most about 4.1 m/s^2)")
    p.add_argument("--fallback", choices=("best", "first-order", "stagewise", "shift", "lm", "lm-best"), default="best",
                   help="where the second-order LQ problem is not positive definite: the better of the stagewise "
                        "and the first-order direction (best), the first-order direction, second-order with "
                        "first-order stages where needed, or inertia-corrected Newton (harness/pronto/search_direction.py)")
    p.add_argument("--tol", type=float, default=1e-7, help="stop when -Dg.zeta < tol")
    p.add_argument("--max-iter", type=int, default=40)
    p.add_argument("--no-plot", action="store_true")
    p.set_defaults(func=run)


def _progress(desc: str, total: int):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="it", leave=True)


def _options(args):
    from harness.pronto.solver import ProntoOptions
    return ProntoOptions(tol=args.tol, max_iter=args.max_iter, fallback=args.fallback)


def _run_continuation(model, curves, weights, options, label, driven_axle):
    """Algorithm 3 with one tqdm bar per continuation step."""
    from harness.exploration import continuation
    from harness.pronto.regulator import RegulatorWeights
    bars: dict[int, object] = {}

    def on_iter(i, rec):
        if i not in bars:
            for b in bars.values():
                b.close()
            bars[i] = _progress(f"{label} {curves[i].name}", options.max_iter + 1)
        bars[i].set_postfix(cost=f"{rec.cost:.4g}", dg=f"{rec.dg_zeta:.2e}", gamma=f"{rec.step:.2g}",
                            dir=rec.direction[:5])
        bars[i].update(1)

    reg = RegulatorWeights(REG_Q, input_weights(REG_R, model.input_names, driven_axle))
    steps = continuation(model, curves, weights, reg, options, on_iteration=on_iter)
    for b in bars.values():
        b.close()
    return steps


def _loads(model, X, U):
    Uf = np.vstack([U, U[-1:]])
    return model.outputs(X, Uf, ["load_front", "load_rear"])


def _write_traj(path: Path, curve, X, U, input_names, loads, extra: dict[str, np.ndarray] | None = None) -> None:
    from harness.exploration import INPUTS, full_inputs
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


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = run_chicane(args, out) if args.study == "chicane" else run_track(args, out)
    summary["wall_seconds"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    if not args.no_plot:
        from harness.report import Report
        report = Report(f"PRONTO exploration: {args.study}")
        report.extend([report_section(out)])
        report.write(out / "report.html")
    print(json.dumps(summary.get("headline", {}), indent=1))
    return 0 if summary.get("all_converged") else 1


# ------------------------------------------------------------------------- report section

def _fmt(v, digits=3):
    return "-" if v is None else (f"{v:.{digits}g}" if isinstance(v, float) else str(v))


def report_section(out_dir):
    """A validation-report section (harness.report.Section) from an `explore` output folder: the
    iteration counts and error figures of summary.json and the Fig. 6 / Fig. 7 plot."""
    from harness.report import Section, esc, table_html
    out_dir = Path(out_dir)
    s = json.loads((out_dir / "summary.json").read_text())
    rows, parts = [], []
    if "steps" in s:   # chicane
        title = f"Trajectory exploration: chicane, PRONTO (Algorithm 4), car {s['car']}"
        for e in s["steps"]:
            er = e["errors"]
            rows.append([e["name"], e["iterations"], "yes" if e["converged"] else "NO", e["full_steps"],
                         e["first_order_fallbacks"], _fmt(e["final_cost"], 4), _fmt(er["max_path_error_m"]),
                         _fmt(er["max_v_x_error_m_s"]), _fmt(er["max_v_y_error_m_s"]),
                         _fmt(er.get("rms_load_front_error_N"), 3), _fmt(er.get("load_front_correlation"), 3)])
        parts.append(table_html(["step", "iterations", "converged", "full steps", "first-order", "cost",
                                 "max path error [m]", "max v_x error [m/s]", "max v_y error [m/s]",
                                 "RMS front load error [N]", "front load corr."], rows))
        parts.append(f'<p class="small">Errors against each step\'s reference (the last row: the 100 % one; the paper '
                     f'reports &lt; 0.2 m, 0.36 m/s, 0.22 m/s against Adams). Inputs {esc(", ".join(s["inputs"]))}, '
                     f'weights {esc(json.dumps(s["weights"]))}.</p>')
        png = out_dir / "fig6_chicane.png"
    else:              # track
        title = f"Trajectory exploration: circuit at constant speed, PRONTO (Algorithm 5), car {s['car']}"
        for variant in ("lt_car", "bicycle"):
            for e in s.get(variant, []):
                f = e["figures"]
                rows.append([variant, e["name"], e["iterations"], "yes" if e["converged"] else "NO", e["full_steps"],
                             e["first_order_fallbacks"], _fmt(e["final_cost"], 4), _fmt(f["max_path_error_m"]),
                             _fmt(f["min_speed_m_s"], 4), _fmt(f["min_speed_station_m"], 4),
                             _fmt(f["max_abs_side_slip_deg"])])
        parts.append(table_html(["model", "step", "iterations", "converged", "full steps", "first-order", "cost",
                                 "max path error [m]", "min speed [m/s]", "at station [m]", "max |side slip| [deg]"],
                                rows, left=2))
        parts.append(f'<p class="small">{esc(s["track"])}; lap from station {s["start_station_m"]:g} m, dt '
                     f'{s["dt"]:g} s; desired: LT2-CAR quasi-static curves; desired max a_lat '
                     f'{esc(json.dumps(s["desired_max_a_lat_m_s2"]))} m/s^2.</p>')
        png = out_dir / "fig7_track.png"
    images = [(png.name, png.read_bytes())] if png.is_file() else []
    return Section(title=title, html="".join(parts), images=images)


def _weights_doc(Q, R, names, driven_axle):
    return {"states": list(STATE_NAMES), "Q_diag": np.diag(Q).tolist(), "inputs": list(names),
            "R_diag": np.diag(input_weights(R, names, driven_axle)).tolist(), "P1": "Q",
            "regulator_Q_diag": np.diag(REG_Q).tolist(),
            "regulator_R_diag": np.diag(input_weights(REG_R, names, driven_axle)).tolist()}


# ---------------------------------------------------------------------------------- chicane

def chicane_cases(root: Path, percents):
    from harness.crosscheck import read_case
    cases = []
    for p in percents:
        d = root / f"chicane_{p:03d}"
        if not (d / f"chicane_{p:03d}_ref.csv").is_file():
            raise FileNotFoundError(f"{d}: chicane reference trace missing (the chicane study needs "
                                    f"reference_data/chicane_050 ... chicane_100)")
        cases.append(read_case(d))
    return cases


def run_chicane(args, out: Path) -> dict:
    from harness.crosscheck import REFERENCE_DIR
    from harness.exploration import controlled_inputs, reference_curve, reference_errors
    from harness.presets import resolve_car
    from harness.pronto.fmi_model import FmiModel
    root = Path(args.references) if args.references else REFERENCE_DIR
    percents = [int(p) for p in args.percents.split(",")]
    cases = chicane_cases(root, percents)
    car = resolve_car(args.car or getattr(cases[-1].thresholds, "car", None) or "adams")
    names = controlled_inputs(car.driven_axle, args.inputs or DEFAULT_INPUTS["chicane"])
    model = FmiModel(args.fmu, parameters=car.parameters, inputs=names)
    curves = [reference_curve(c) for c in cases]
    R = input_weights(CHICANE_R, names, car.driven_axle)
    steps = _run_continuation(model, curves, lambda c: (CHICANE_Q, R, CHICANE_Q), _options(args), "chicane",
                              car.driven_axle)
    summary = {"study": "chicane (Algorithm 4)", "car": car.name, "driven_axle": car.driven_axle,
               "inputs": list(names), "fallback": args.fallback, "weights": _weights_doc(CHICANE_Q, CHICANE_R, names, car.driven_axle),
               "steps": [], "all_converged": all(s.result.converged for s in steps) and len(steps) == len(curves)}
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
    if not args.no_plot:
        _plot_chicane(out / "fig6_chicane.png", model, steps)
    model.close()
    return summary


def _plot_chicane(path: Path, model, steps) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from harness.exploration import full_inputs, polyline_distance
    s = steps[-1]
    X, U, c = s.result.traj.X, s.result.traj.U, s.curve
    loads = _loads(model, X, U)
    Uf = full_inputs(np.vstack([U, U[-1:]]), model.input_names)
    fig, ax = plt.subplots(3, 2, figsize=(11, 10))
    ax[0, 0].plot(c.xd[:, 1], c.xd[:, 0], "b--", label="reference")
    ax[0, 0].plot(X[:, 1], X[:, 0], "g-", label="LT-CAR optimum")
    for o in steps[:-1]:
        ax[0, 0].plot(o.result.traj.X[:, 1], o.result.traj.X[:, 0], ":", color="0.6", lw=0.8)
    ax[0, 0].set_xlabel("y (east) [m]"); ax[0, 0].set_ylabel("x (north) [m]"); ax[0, 0].legend()
    ax[0, 0].set_title("(a) path")
    ax[0, 1].plot(c.t, polyline_distance(X[:, 0], X[:, 1], c.xd[:, 0], c.xd[:, 1]), "g-")
    ax[0, 1].set_title("(b) path error [m]")
    ax[1, 0].plot(c.t, c.xd[:, 3], "b--", label="reference"); ax[1, 0].plot(c.t, X[:, 3], "g-", label="LT-CAR")
    ax[1, 0].set_title("(c) v_x [m/s]"); ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(c.t, c.xd[:, 4], "b--", c.t, X[:, 4], "g-"); ax[1, 1].set_title("(d) v_y [m/s]")
    ax[2, 0].plot(c.t, np.degrees(Uf[:, 0]), "g-", label="delta [deg]")
    ax[2, 0].plot(c.t, 100 * Uf[:, 1], "m-", lw=0.8, label="kappa_front [%]")
    ax[2, 0].plot(c.t, 100 * Uf[:, 2], "c-", lw=0.8, label="kappa_rear [%]")
    ax[2, 0].set_title("(e) inputs"); ax[2, 0].legend(fontsize=7)
    if "load_front" in c.extra:
        ax[2, 1].plot(c.t, c.extra["load_front"], "b--", c.t, c.extra["load_rear"], "r--")
    ax[2, 1].plot(c.t, loads[:, 0], "b-", label="front"); ax[2, 1].plot(c.t, loads[:, 1], "r-", label="rear")
    ax[2, 1].set_title("(f) axle loads [N] (dashed: reference)"); ax[2, 1].legend(fontsize=7)
    for a in ax.flat[1:]:
        a.set_xlabel("t [s]")
    fig.suptitle(f"Chicane, {c.name}: LT-CAR optimum (PRONTO) vs reference (grey: earlier continuation steps)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------ track

def _speeds(spec: str) -> list[float]:
    a, b, s = (float(v) for v in spec.split(":"))
    if not (a > 0 and b >= a and s > 0):
        raise ValueError(f"--speeds {spec!r}: need first:last:step with 0 < first <= last, step > 0")
    return [float(v) for v in np.arange(a, b + 0.5 * s, s)]


def track_curves(car, path, speeds, dt, s_start):
    """The LT2-CAR quasi-static desired curves of one lap from s_start at each speed (Algorithm 5)."""
    from harness.exploration import quasi_static_curve
    from harness.manoeuvres import constant_speed
    from harness.quasi_static import QuasiStaticSolver
    with QuasiStaticSolver(car, variant="lt2_car") as lt2:
        return [quasi_static_curve(f"track_{v:g}", path, constant_speed(path, v), s_start, s_start + path.length,
                                   dt, lt2) for v in speeds]


def run_track(args, out: Path) -> dict:
    from harness.exploration import (STUDY_TRACK_LAST_RADIUS, controlled_inputs, path_figures, study_track_path,
                                     last_corner_figures)
    from harness.presets import resolve_car
    from harness.pronto.fmi_model import FmiModel
    from harness.quasi_static import QuasiStaticSolver
    car = resolve_car(args.car or "sports")
    if args.track == "handling":
        from harness.manoeuvres import TRACK_LAST_RADIUS, handling_track_path
        if args.last_radius is not None:
            raise ValueError("--last-radius applies to the study circuit only")
        radius, path = TRACK_LAST_RADIUS, handling_track_path()
    else:
        radius = STUDY_TRACK_LAST_RADIUS if args.last_radius is None else args.last_radius
        path = study_track_path(radius)
    speeds = _speeds(args.speeds)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    curves = track_curves(car, path, speeds, args.dt, args.start_station)
    names = controlled_inputs(car.driven_axle, args.inputs or DEFAULT_INPUTS["track"])
    summary = {"study": "circuit at constant speed (Algorithm 5)", "car": car.name, "driven_axle": car.driven_axle,
               "inputs": list(names), "fallback": args.fallback, "track": path.description,
               "track_length_m": path.length, "last_corner_radius_m": radius, "start_station_m": args.start_station,
               "speeds": speeds, "dt": args.dt, "weights": _weights_doc(TRACK_Q, TRACK_R, names, car.driven_axle), "all_converged": True}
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
    for variant in variants:
        model = FmiModel(args.fmu, parameters={**car.parameters, "variant": variant}, inputs=names)
        steps = _run_continuation(model, curves, lambda c: (TRACK_Q, R, TRACK_Q), _options(args), variant,
                                  car.driven_axle)
        entries = []
        for s in steps:
            X, U = s.result.traj.X, s.result.traj.U
            v_d = float(s.curve.extra["v"][0])
            fig, st, off = path_figures(X, path, args.start_station, v_d)
            fig.update(last_corner_figures(X, st, off, path, v_d))
            loads = _loads(model, X, U)
            _write_traj(out / f"optimal_{variant}_{s.curve.name}.csv", s.curve, X, U, names, loads,
                        {"station": st, "path_error": off})
            _write_log(out / f"iterations_{variant}_{s.curve.name}.csv", s.result)
            e = _step_summary(s)
            e["figures"] = fig
            entries.append(e)
        summary[variant] = entries
        summary["all_converged"] &= all(s.result.converged for s in steps) and len(steps) == len(curves)
        results[variant] = steps
        model.close()
    summary["headline"] = {"all_converged": summary["all_converged"], **{
        variant: {e["name"]: {"iterations": e["iterations"], "converged": e["converged"],
                              "max_path_error_m": e["figures"]["max_path_error_m"],
                              "min_speed_m_s": e["figures"]["min_speed_m_s"],
                              "min_speed_station_m": e["figures"]["min_speed_station_m"]}
                  for e in summary[variant]} for variant in variants}}
    if not args.no_plot and results:
        from harness.exploration import INPUTS
        _plot_track(out / "fig7_track.png", path, curves, results, radius, args.start_station,
                    INPUTS.index(f"kappa_{car.driven_axle}"))
    return summary


def _plot_track(path_png: Path, path, curves, results, radius, s0, kappa_col: int) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from harness.exploration import last_corner_window, side_slip, speed
    styles = {"lt_car": ("g-", "LT-CAR"), "bicycle": ("r-.", "bicycle")}
    c = curves[-1]
    lo, hi = last_corner_window(path)
    lo, hi = lo + path.length * (lo < s0), hi + path.length * (hi < s0)   # stations of this lap
    fig, ax = plt.subplots(3, 2, figsize=(12, 12))
    ax[0, 0].plot(path.y, path.x, "b--", lw=0.8, label="desired path")
    for variant, steps in results.items():
        st, lab = styles.get(variant, ("k-", variant))
        X = steps[-1].result.traj.X
        ax[0, 0].plot(X[:, 1], X[:, 0], st, lw=0.8, label=lab)
    ax[0, 0].set_aspect("equal"); ax[0, 0].legend(fontsize=7)
    ax[0, 0].set_title("(a) path (x north, y east)")
    # inset: 60 m of the last corner around the LT-CAR's slowest point, where the paths part most
    ref = results.get("lt_car", next(iter(results.values())))[-1]
    k_slow = int(np.argmin(np.where((ref.curve.station >= lo) & (ref.curve.station <= hi),
                                    speed(ref.result.traj.X), np.inf)))
    sel_in = np.abs(c.station - ref.curve.station[k_slow]) < 30.0
    ins = ax[0, 0].inset_axes([0.52, 0.06, 0.45, 0.45])
    ins.plot(c.xd[sel_in, 1], c.xd[sel_in, 0], "b--", lw=0.8)
    for variant, steps in results.items():
        X = steps[-1].result.traj.X
        ins.plot(X[sel_in, 1], X[sel_in, 0], styles.get(variant, ("k-",))[0], lw=0.8)
    ins.set_aspect("equal"); ins.set_xticks([]); ins.set_yticks([])
    ins.set_title("last corner, 60 m around the LT-CAR's slowest point", fontsize=6)
    sel = (c.station >= lo - 60) & (c.station <= hi + 60)
    for variant, steps in results.items():
        st, lab = styles.get(variant, ("k-", variant))
        s = steps[-1]
        X = s.result.traj.X
        _, off = path.project_many(X[:, 0], X[:, 1], s0=s0)
        from harness.exploration import full_inputs
        U = full_inputs(np.vstack([s.result.traj.U, s.result.traj.U[-1:]]), s.input_names)
        ax[0, 1].plot(s.curve.station, off, st, lw=0.8, label=lab)
        ax[1, 0].plot(s.curve.station, speed(X), st, lw=0.8, label=lab)
        ax[1, 1].plot(s.curve.station[sel], np.degrees(side_slip(X))[sel], st, lw=0.8, label=lab)
        ax[2, 0].plot(s.curve.station[sel], np.degrees(U[sel, 0]), st, lw=0.8, label=lab)
        ax[2, 1].plot(s.curve.station[sel], U[sel, kappa_col], st, lw=0.8, label=lab)
        if variant == "lt_car":   # temporary optima (the paper shows 21 and 23 m/s) in the path error
            for o in steps[:-1]:
                if o.curve.name in ("track_21", "track_23"):
                    _, o_off = path.project_many(o.result.traj.X[:, 0], o.result.traj.X[:, 1], s0=s0)
                    ax[0, 1].plot(o.curve.station, o_off, ":", color="0.55",
                                  lw=0.8, label=f"LT-CAR {o.curve.name[6:]} m/s")
    ax[1, 0].plot(c.station, np.hypot(c.xd[:, 3], c.xd[:, 4]), "b--", lw=0.8, label="desired")
    ax[1, 0].set_ylim(min(speed(st_.result.traj.X).min() for st_ in (v[-1] for v in results.values())) - 0.2,
                      max(speed(st_.result.traj.X).max() for st_ in (v[-1] for v in results.values())) + 0.2)
    ax[1, 1].plot(c.station[sel], np.degrees(np.arctan2(c.xd[sel, 4], c.xd[sel, 3])), "b--", lw=0.8, label="desired")
    ax[2, 0].plot(c.station[sel], np.degrees(c.ud[sel, 0]), "b--", lw=0.8, label="desired")
    ax[2, 1].plot(c.station[sel], c.ud[sel, kappa_col], "b--", lw=0.8, label="desired")
    for a in (ax[0, 1], ax[1, 0]):
        a.axvspan(lo, hi, color="0.9")
    for a, t in zip(ax.flat[1:], ("(b) path error [m] (shaded: last corner)", "(c) speed [m/s]",
                                  "(d) side slip [deg], last corner", "(e) steering [deg], last corner",
                                  "(f) driven-axle longitudinal slip, last corner")):
        a.set_title(t); a.set_xlabel("desired station [m]"); a.legend(fontsize=7)
    fig.suptitle(f"Circuit at {c.extra['v'][0]:g} m/s: desired (LT2-CAR quasi-static), LT-CAR and bicycle optima")
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    plt.close(fig)
