"""`explore chicane|track`: the trajectory exploration studies of Section IV-C/D with PRONTO
(harness.exploration_studies). Writes optimal trajectories (CSV), iteration logs, summary.json, a
Fig. 6 / Fig. 7-like PNG and report.html into --out."""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from harness.commands.common import FMU_HELP, output_dir

FALLBACK_CHOICES = ("first-order", "stagewise", "shift", "best", "lm", "lm-best", "tr", "tr-best")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("explore", help="PRONTO trajectory exploration: chicane (Alg. 4) or circuit (Alg. 5)")
    p.add_argument("study", choices=("chicane", "track"),
                   help="chicane: Algorithm 4 on the chicane reference traces; track: Algorithm 5, constant "
                        "speeds on a circuit")
    p.add_argument("--car", default=None, help="car preset or car file (chicane: the last reference's car from "
                                               "its thresholds.json, required if it names none; track: sports)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--fmu", default=None, help=FMU_HELP)
    p.add_argument("--speeds", default=SPEEDS_DEFAULT, help="track: first:last:step speeds [m/s] (default 20:25:1)")
    p.add_argument("--dt", type=float, default=DT_DEFAULT, help="track: time step of the grid [s], at most 0.5 (default 0.05)")
    p.add_argument("--track", choices=("study", "handling"), default="study",
                   help="track: the study circuit (last corner beyond the tire limit at 25 m/s) or the "
                        "handling track of the reference cases as it is (default study)")
    p.add_argument("--last-radius", type=float, default=None,
                   help="track: radius of the study circuit's last corner [m], about 18 to 300 (default 50)")
    p.add_argument("--start-station", type=float, default=None,
                   help="track: where the lap starts and ends [m] (default 200 on the built-in circuits' main "
                        "straight; on a --centerline the middle of its longest straight, where the radius stays "
                        "above 500 m, or 0 on an open track)")
    p.add_argument("--centerline", default=None, metavar="FILE.csv",
                   help="track: a circuit of your own instead of --track: a centreline CSV with columns x_m, y_m "
                        "and optionally w_tr_right_m, w_tr_left_m (track widths) (default none)")
    p.add_argument("--axes", choices=("x_east_y_north", "x_north_y_east"), default="x_east_y_north",
                   help="track: what the centreline's x_m, y_m mean: a map with x east, y north, or the FMU's "
                        "x north, y east (default x_east_y_north)")
    p.add_argument("--smoothing", default="auto", metavar="auto|METRES",
                   help="track: RMS distance the centreline's smoothing spline may keep from the points [m], or "
                        "auto: the points' own noise estimate (default auto)")
    closure = p.add_mutually_exclusive_group()
    closure.add_argument("--closed", dest="closed", action="store_const", const=True, default=None,
                         help="track: the centreline is a closed circuit (default: decided from the gap between "
                              "its last and first points)")
    closure.add_argument("--open", dest="closed", action="store_const", const=False,
                         help="track: the centreline is an open stretch, driven once from end to end "
                              "(default: decided from the data)")
    p.add_argument("--half-width", type=float, default=HALF_WIDTH_DEFAULT, metavar="M",
                   help="track: the car's half width [m] for the track limits: the car is outside when its rear "
                        "contact point comes closer than this to an edge (default 0.9)")
    p.add_argument("--variants", default=VARIANTS_DEFAULT, help="track: model variants (default lt_car,bicycle)")
    p.add_argument("--percents", default=PERCENTS_DEFAULT,
                   help="chicane: continuation steps, %% of a_max (default 50,60,70,80,90,100)")
    p.add_argument("--references", default=None, help="chicane: folder of the reference cases (default the "
                                                      "reference folder)")
    p.add_argument("--cases", nargs="+", default=None, metavar="CASE",
                   help="chicane: your own reference cases instead of the chicane family (case folders, or names "
                        "under --references), mildest first: the continuation's desired curves (default none)")
    p.add_argument("--inputs", choices=("driven", "all"), default=None,
                   help="controlled inputs: steering and the driven axle's slip (the paper; track default), or "
                        "all three (chicane default: the reference brakes on both axles, and the sports cars' "
                        "rear tires alone brake at most about 4.1 m/s^2)")
    # (literals: the parser is built without importing numpy; tests hold them to the library's FALLBACKS and
    # STUDY_FALLBACK)
    p.add_argument("--fallback", choices=FALLBACK_CHOICES, default="lm-best",
                   help="where the second-order LQ problem is not positive definite: Levenberg-Marquardt steps or the "
                        "first-order direction, whichever is better (lm-best, default), LM steps alone (lm), "
                        "trust-region steps (tr, tr-best), the better of the stagewise and the first-order "
                        "direction (best), the first-order direction, or second-order with first-order or shifted "
                        "stages (docs/pronto.md)")
    p.add_argument("--constraints", action=argparse.BooleanOptionalAction, default=True,
                   help="keep every trajectory within the FMU's limits (|kappa| <= 1, the steering limit, the minimum "
                        "speeds) by PRONTO's barrier method (harness.pronto.barrier.vehicle_constraints; default on)")
    p.add_argument("--tol", type=float, default=1e-7, help="stop when -Dg.zeta < tol (default 1e-7)")
    p.add_argument("--max-iter", type=int, default=40,
                   help="PRONTO iterations at most per continuation step (default 40)")
    p.add_argument("--no-plot", action="store_true", help="no PNG figure and no report.html")
    p.set_defaults(func=run)


class IterationCounter:
    """One tqdm counter per continuation step: the number of PRONTO iterations is not known in advance,
    so the bar counts them (no total) and shows PRONTO's objective (the cost plus, with constraints, the log
    barrier terms, which may make it negative), -Dg.zeta, the step length and the direction."""

    def __init__(self, enabled: bool = True) -> None:
        self._bar = None
        self._key = None
        self.enabled = enabled

    def __call__(self, label: str, curve: str, rec) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm
        if (label, curve) != self._key:
            self.close()
            self._key = (label, curve)
            self._bar = tqdm(desc=f"{label} {curve}", unit="it", leave=True)
        self._bar.set_postfix(objective=f"{rec.cost:.4g}", dg=f"{rec.dg_zeta:.2e}", gamma=f"{rec.step:.2g}",
                              dir=rec.direction[:5])
        self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def human_summary(summary: dict) -> list[str]:
    """A few lines for the terminal from a study's summary (the whole summary is in summary.json)."""
    from harness.exploration import station_range_text
    variants = summary.get("variants") or [v for v in VARIANTS if v in summary]
    groups = [("", summary.get("steps"))] + [(f"{v}: ", summary.get(v)) for v in variants]
    failed = [f"{prefix}{e['name']}" for prefix, steps in groups for e in steps or [] if not e.get("converged")]
    failed += [f"{v}: {n} (not attempted)" for v, names in (summary.get("not_attempted") or {}).items() for n in names]
    verdict = ("all problems converged" if summary.get("all_converged") else
               "NOT all problems converged" + (f": {', '.join(failed)}" if failed else ""))
    lines = [f"{summary.get('study', 'study')}, car {summary.get('car')}: {verdict}"]
    for prefix, steps in groups:
        for e in steps or []:
            text = (f"  {prefix}{e['name']}: {e['iterations']} iterations, "
                    f"{'converged' if e['converged'] else 'not converged (' + str(e.get('status')) + ')'}, "
                    f"cost {e['final_cost']:.4g}, {e['seconds']:.1f} s")
            fig = e.get("figures") or {}
            if "max_path_error_m" in fig:
                text += f", max path error {fig['max_path_error_m']:.3g} m, min speed {fig['min_speed_m_s']:.3g} m/s"
            lim = e.get("track_limits")
            if lim is not None:
                text += ", within the track" if lim["within"] else (
                    f", LEAVES the track ({len(lim['excursions'])} place(s), furthest {lim['max_excursion_m']:.2f} m "
                    f"at station {lim['station_of_max_excursion_m']:.0f} m)")
            lines.append(text)
    for d in summary.get("lt_car_slower") or []:
        where = ", ".join(station_range_text(r["station_start_m"], r["station_end_m"]) for r in d["ranges"][:5])
        lines.append(f"  {d['name']}: LT-CAR slower than the bicycle model by up to {d['max_deficit_m_s']:.2f} m/s "
                     f"at station {d['station_of_max_deficit_m']:.0f} m"
                     + (f"; by more than {d['threshold_m_s']:g} m/s at {where}" if where else ""))
    if "centerline" in summary:
        c = summary["centerline"]
        kmax = (f"max |curvature| {c['max_abs_curvature_1_m']:.4f} 1/m at station {c['station_of_max_curvature_m']:.1f} m"
                if c['max_abs_curvature_1_m'] > 0 else "a straight")
        lines.append(f"  centreline: {kmax}; deviation from the points max {c['deviation_max_m']:.3f} m "
                     f"(row {c['deviation_max_row']}), RMS {c['deviation_rms_m']:.3f} m; "
                     + (f"lap from station {summary['start_station_m']:.1f} m" if c.get("closed", True) else
                        f"driven from station {summary['start_station_m']:.1f} m to its end"))
    err = summary.get("errors_vs_100")
    labels = {"max_path_error_m": ("path", "m"), "max_v_x_error_m_s": ("v_x", "m/s"),
              "max_v_y_error_m_s": ("v_y", "m/s"), "max_psi_dot_error_rad_s": ("psi_dot", "rad/s")}
    if isinstance(err, dict):
        shown = ", ".join(f"{label} {err[key]:.3g} {unit}" for key, (label, unit) in labels.items()
                          if isinstance(err.get(key), (int, float)))
        if shown:
            lines.append(f"  largest errors of the 100 % optimum against its reference: {shown}")
    return lines


def _plan(args: argparse.Namespace, out) -> str:
    """What the study will do, and its wall time in the previous run into the same folder if there was one."""
    if args.study == "chicane" and args.cases:
        what = (f"reference study: PRONTO on the references {', '.join(args.cases)}, one problem after the other "
                f"(continuation)")
    elif args.study == "chicane":
        what = (f"chicane study: PRONTO on the chicane references at {args.percents.replace(',', ', ')} % of the "
                f"lateral limit, one problem after the other (continuation)")
    else:
        where = f"the centreline {args.centerline}" if args.centerline else f"the {args.track} circuit"
        what = (f"circuit study: PRONTO at the speeds {args.speeds} (first:last:step, m/s) on {where}, "
                f"models {args.variants}")
    what += (f"; fallback {args.fallback}, " + ("the FMU's limits as barrier constraints" if args.constraints
                                                else "no constraints")
             + f"; at most {args.max_iter} iterations per problem, counted below (their number is not known in advance)")
    try:
        before = float(json.loads((out / "summary.json").read_text())["wall_seconds"])
    except (OSError, ValueError, KeyError, TypeError):
        return what
    from harness.estimates import describe_seconds
    return f"{what}; {describe_seconds(before)} (the previous run into {out})"


def _smoothing(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--smoothing {text!r}: expected auto or a distance in metres such as 0.05") from None
    if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"--smoothing {text!r}: must be auto or a finite distance >= 0 m")
    return value


LAST_RADIUS_MAX = 300.0   # m: the study circuit closes with positive straights up to this last radius (500: not)
VARIANTS = ("lt_car", "lt2_car", "bicycle")   # the FMU's model variants
PERCENTS_DEFAULT = "50,60,70,80,90,100"
SPEEDS_DEFAULT, DT_DEFAULT, HALF_WIDTH_DEFAULT, VARIANTS_DEFAULT = "20:25:1", 0.05, 0.9, "lt_car,bicycle"
# s: the grid step at most. The tires' and the yaw's time constants are a few tenths of a second: the step
# that still works depends on the track and the speed (0.2 s converges on the study circuit at 20 m/s; on the
# S-curve oval of tests/test_explore_options.py at 10 m/s the projection of the initial curve leaves the
# constraint set at 0.15 s, a clear error naming --dt), and at 2 s the LQ problem was not positive definite
DT_MAX = 0.5


def _percents(text: str) -> list[int]:
    try:
        percents = [int(p) for p in text.split(",")]
    except ValueError:
        raise ValueError(f"--percents {text!r}: expected whole numbers such as 50,60,70") from None
    bad = [p for p in percents if not 0 < p <= 100]
    if bad:
        raise ValueError(f"--percents {text!r}: {bad[0]} is not a percentage of the lateral limit in 1..100")
    if len(set(percents)) != len(percents):
        raise ValueError(f"--percents {text!r}: a percentage appears twice")
    return percents


def check_options(args: argparse.Namespace) -> dict:
    """The numeric and list options checked (and parsed) before any work starts: a ValueError naming the
    option and its valid range (the command's exit code 2). Returns the parsed values."""
    from harness.exploration_studies import parse_speeds
    if not (math.isfinite(args.tol) and args.tol > 0):
        raise ValueError(f"--tol {args.tol:g}: must be a finite number > 0 (default 1e-7)")
    if args.max_iter < 1:
        raise ValueError(f"--max-iter {args.max_iter}: must be a whole number >= 1 (default 40)")
    parsed: dict = {}
    if args.study != "chicane" and args.cases:
        raise ValueError("--cases applies to the chicane study (Algorithm 4) only")
    # options of the other study, given (not at their defaults), would be ignored: refused instead
    chicane_only = {"--percents": args.percents != PERCENTS_DEFAULT, "--references": args.references is not None}
    track_only = {"--speeds": args.speeds != SPEEDS_DEFAULT, "--dt": args.dt != DT_DEFAULT, "--track": args.track != "study",
                  "--last-radius": args.last_radius is not None, "--start-station": args.start_station is not None,
                  "--centerline": args.centerline is not None, "--axes": args.axes != "x_east_y_north",
                  "--smoothing": args.smoothing != "auto", "--closed/--open": args.closed is not None,
                  "--half-width": args.half_width != HALF_WIDTH_DEFAULT,
                  "--variants": args.variants != VARIANTS_DEFAULT}
    foreign = [o for o, given in (chicane_only if args.study == "track" else track_only).items() if given]
    if foreign:
        raise ValueError(f"{foreign[0]} applies to explore {'chicane' if args.study == 'track' else 'track'}, not "
                         f"to explore {args.study}")
    if args.study == "chicane":
        parsed["percents"] = _percents(args.percents)
        from harness.crosscheck import default_reference_dir
        root = default_reference_dir() if args.references is None else Path(args.references)
        if args.cases:
            if args.percents != PERCENTS_DEFAULT:
                raise ValueError("--cases and --percents: choose one (--percents picks the chicane family's traces)")
            missing = [c for c in args.cases if not (Path(c).is_dir() or (root / c).is_dir())]
            if missing:
                raise ValueError(f"--cases: {missing[0]!r} is neither a case folder nor a case under {root}")
            if len(set(args.cases)) != len(args.cases):
                raise ValueError("--cases: a case appears twice")
            return parsed
        from harness.exploration_studies import chicane_case_dir, missing_chicane_percents
        missing = missing_chicane_percents(root, parsed["percents"])
        if missing:
            raise ValueError(f"--percents {args.percents!r}: no chicane reference trace for {missing[0]} % "
                             f"({chicane_case_dir(root, missing[0])}); the reference cases hold chicane_050 ... "
                             f"chicane_100 (--references names another folder)")
        return parsed
    try:
        parsed["speeds"] = parse_speeds(args.speeds)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None
    if not (math.isfinite(args.dt) and 0 < args.dt <= DT_MAX):
        raise ValueError(f"--dt {args.dt:g}: the grid's time step must be > 0 and at most {DT_MAX:g} s (default 0.05; "
                         f"a coarser grid does not resolve the car's dynamics)")
    if not (math.isfinite(args.half_width) and args.half_width >= 0):
        raise ValueError(f"--half-width {args.half_width:g}: the car's half width must be a finite number >= 0 m")
    if args.start_station is not None and not math.isfinite(args.start_station):
        raise ValueError(f"--start-station {args.start_station:g}: must be a finite station in m")
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if not variants or unknown:
        raise ValueError(f"--variants {args.variants!r}: " + (f"unknown variant {unknown[0]!r}; " if unknown else "")
                         + f"choose from {', '.join(VARIANTS)} (comma separated)")
    if len(set(variants)) != len(variants):
        raise ValueError(f"--variants {args.variants!r}: a variant appears twice")
    parsed["variants"] = variants
    parsed["smoothing"] = _smoothing(args.smoothing)
    if args.last_radius is not None:
        if args.centerline is not None or args.track != "study":
            raise ValueError("--last-radius applies to the study circuit only (not to --track handling or a "
                             "--centerline)")
        if not (math.isfinite(args.last_radius) and 0 < args.last_radius <= LAST_RADIUS_MAX):
            raise ValueError(f"--last-radius {args.last_radius:g}: the study circuit's last corner needs a radius "
                             f"> 0 and at most {LAST_RADIUS_MAX:g} m (the lap closes with positive straights up to "
                             f"there; default 50)")
        from harness.exploration import study_track_path
        try:
            study_track_path(args.last_radius)
        except (ValueError, RuntimeError) as exc:
            raise ValueError(f"--last-radius {args.last_radius:g}: {exc}") from None
    if args.centerline is not None and args.track != "study":
        raise ValueError(f"--track {args.track} and --centerline: choose one circuit")
    return parsed


def run(args: argparse.Namespace) -> int:
    from harness.exploration_report import report_section
    parsed = check_options(args)   # before any work: a bad option ends here with exit code 2
    from harness.exploration_studies import (
        ChicaneStudy,
        TrackStudy,
        run_chicane_study,
        run_track_study,
        study_options,
    )
    from harness.pronto.lq import NotPositiveDefinite
    from harness.pronto.projection import ProjectionError
    from harness.report import Report
    options = study_options(args.tol, args.max_iter, args.fallback, args.constraints)
    out = output_dir(args.out)
    counter = IterationCounter()
    print(_plan(args, out), flush=True)
    t0 = time.perf_counter()
    try:
        if args.study == "chicane":
            study = ChicaneStudy(car=args.car, fmu=args.fmu, percents=parsed["percents"], references=args.references,
                                 cases=args.cases,
                                 inputs=args.inputs, options=options, plot=not args.no_plot)
            summary = run_chicane_study(study, out, counter)
        else:
            if args.centerline is not None:   # the loader's account first: the study takes minutes
                from harness.centerline import load_centerline
                track = load_centerline(args.centerline, axes=args.axes, closed=args.closed,
                                        smoothing=parsed["smoothing"])
                for line in track.report.lines():
                    print(f"  {line}", flush=True)
            study = TrackStudy(car=args.car, fmu=args.fmu, speeds=parsed["speeds"], dt=args.dt,
                               track=args.track, last_radius=args.last_radius, start_station=args.start_station,
                               centerline=args.centerline, axes=args.axes, smoothing=parsed["smoothing"],
                               closed=args.closed, half_width=args.half_width, variants=parsed["variants"],
                               inputs=args.inputs, options=options, plot=not args.no_plot)
            try:
                summary = run_track_study(study, out, counter)
            except (ProjectionError, NotPositiveDefinite) as exc:
                raise RuntimeError(f"{exc} (on the time grid --dt {args.dt:g} s: a finer grid, e.g. the default "
                                   f"0.05 s, resolves the car's dynamics better)") from exc
    finally:
        counter.close()
    summary["wall_seconds"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    if not args.no_plot:
        report = Report(f"PRONTO exploration: {args.study}")
        report.extend([report_section(out)])
        report.write(out / "report.html")
    for line in human_summary(summary):
        print(line)
    print(f"wrote {out / 'summary.json'}" + ("" if args.no_plot else f" and {out / 'report.html'}")
          + f" ({summary['wall_seconds']:.0f} s)")
    return 0 if summary.get("all_converged") else 1
