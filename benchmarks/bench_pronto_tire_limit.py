"""PRONTO at the tire limit: the constant-speed circuit study (LT2-CAR quasi-static desired curves,
continuation over speeds, Algorithm 5) on the study circuit or the hairpin circuit, for the LT-CAR and
the bicycle model, plus one run without continuation. Prints one table row per continuation step:
speed, desired peak a_lat, iterations, converged, max path error, FMU refusals, direction kinds.

    .venv/bin/python benchmarks/bench_pronto_tire_limit.py --circuit hairpin --speeds 9.5,10.25,10.7,11.2,11.6
    .venv/bin/python benchmarks/bench_pronto_tire_limit.py --circuit study --speeds 22,23,24,25,26 --direct 1.12
    .venv/bin/python benchmarks/bench_pronto_tire_limit.py --circuit study --speeds 22,23,24,25,26 --variants lt_car
        --fallback lm-best --constraints --option regulator_from_initial=true     (one command)

--direct F: also start without continuation at the speed whose desired curve asks F times the
LT-CAR fold's a_lat (from the quasi-static curve of that speed).
"""
from __future__ import annotations

import argparse
import collections
import inspect
import json
import time
from pathlib import Path

import numpy as np

from harness.exploration import controlled_inputs, exploration_strategy, hairpin_circuit_path, path_figures, study_track_path
from harness.exploration_studies import REG_Q, REG_R, TRACK_Q, TRACK_R, input_weights, track_curves
from harness.presets import resolve_car
from harness.pronto.fmi_model import FmiModel
from harness.pronto.regulator import RegulatorWeights
from harness.pronto.solver import ProntoOptions
from harness.quasi_static import QuasiStaticSolver

CIRCUITS = {"study": (study_track_path, 200.0), "hairpin": (hairpin_circuit_path, 30.0)}


def refusals(model: FmiModel) -> collections.Counter:
    """The FMU's error messages (status >= fmi2Error) so far, by kind."""
    c = collections.Counter()
    for status, *_, msg in model._log.messages:   # (status, category, text)
        if status >= 3:
            kind = next((k for k in ("below minimum speed", "outside its range", "singular extended mass matrix",
                                     "non-finite") if k in msg), msg[:60])
            c[kind] += 1
    return c


def parse_option(text: str) -> tuple[str, object]:
    """--option NAME=VALUE: VALUE as JSON (a bare word as a string); NAME a ProntoOptions field, or lm.NAME /
    tr.NAME a field of its Levenberg-Marquardt / trust-region options."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"--option {text!r}: expected NAME=VALUE")
    try:
        return name.strip(), json.loads(value)
    except json.JSONDecodeError:
        return name.strip(), value


def options(args) -> ProntoOptions:
    kw = dict(tol=args.tol, max_iter=args.max_iter, fallback=args.fallback)
    if args.constraints and "constraints" in inspect.signature(ProntoOptions).parameters:
        from harness.pronto.barrier import vehicle_constraints
        kw["constraints"] = vehicle_constraints
    sub: dict[str, dict] = {"lm": {}, "tr": {}}
    fields = set(inspect.signature(ProntoOptions).parameters)
    for name, value in args.option:
        head, _, tail = name.partition(".")
        if tail and head in sub:
            sub[head][tail] = value
        elif not tail and name in fields and name not in sub:
            kw[name] = tuple(value) if isinstance(value, list) else value
        else:
            raise SystemExit(f"--option {name}: not a ProntoOptions field (nor lm.NAME / tr.NAME)")
    from harness.pronto.steihaug import TrOptions
    from harness.pronto.trust_region import LmOptions
    try:
        if sub["lm"]:
            kw["lm"] = LmOptions(**sub["lm"])
        if sub["tr"]:
            kw["tr"] = TrOptions(**sub["tr"])
        return ProntoOptions(**kw)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"--option: {exc}") from None


def run_steps(model, curves, path, s0, args, car):
    names = model.input_names
    R = input_weights(TRACK_R, names, car.driven_axle)
    reg = RegulatorWeights(args.regulator_scale * REG_Q, input_weights(REG_R, names, car.driven_axle))
    rows = []
    before = refusals(model)

    def on_step(i, step):
        nonlocal before
        res = step.result
        v = float(step.curve.extra["v"][0])
        fig, _, _ = path_figures(res.traj.X, path, s0, v)
        now = refusals(model)
        kinds = collections.Counter(r.direction for r in res.log if r.step > 0)
        row = {"v": v, "desired_peak_a_lat": float(np.abs(step.curve.extra["a_lat"]).max()),
               "iterations": res.iterations, "converged": res.converged, "status": res.status,
               "final_dg": float(res.log[-1].dg_zeta) if res.log else float("nan"),
               "max_path_error_m": fig["max_path_error_m"], "min_speed_m_s": fig["min_speed_m_s"],
               "seconds": round(step.seconds, 1), "fmu_refusals": dict(now - before), "directions": dict(kinds),
               "points": len(step.curve.t), "start": getattr(step, "start", "")}
        before = now
        rows.append(row)
        print(json.dumps(row), flush=True)

    kw = {"predictor": args.predictor} if "predictor" in inspect.signature(exploration_strategy).parameters else {}
    exploration_strategy(model, curves, lambda c: (TRACK_Q, R, TRACK_Q), reg, options(args), on_step=on_step, **kw)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--circuit", choices=tuple(CIRCUITS), required=True)
    ap.add_argument("--speeds", default="", help="comma-separated constant speeds [m/s] of the continuation")
    ap.add_argument("--variants", default="lt_car,bicycle")
    ap.add_argument("--direct", type=float, default=None, help="also start without continuation at F x fold")
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--tol", type=float, default=1e-7)
    ap.add_argument("--max-iter", type=int, default=40)
    ap.add_argument("--fallback", default="best")
    ap.add_argument("--constraints", action="store_true", help="the vehicle constraints (barrier), if available")
    ap.add_argument("--option", action="append", default=[], type=parse_option, metavar="NAME=VALUE",
                    help="set a ProntoOptions field (JSON value), e.g. regulator_from_initial=true, lm.scaling=indefinite, "
                         "tr.preconditioner=gauss-newton; repeatable")
    ap.add_argument("--regulator-scale", type=float, default=1.0,
                    help="the projection's regulator Q (and P1) times this factor (the study's weights: 1)")
    ap.add_argument("--predictor", default="none",
                    help="the continuation's start at the next speed: secant (extrapolating the last two optima "
                         "by station) or none (the last optimum)")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args()
    car = resolve_car("sports")
    make_path, s0 = CIRCUITS[args.circuit]
    path = make_path()
    names = controlled_inputs(car.driven_axle, "driven")
    out = {"circuit": path.description, "args": vars(args)}
    speeds = [float(v) for v in args.speeds.split(",") if v.strip()]
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    kmax = float(np.abs(path.kappa).max())
    if args.direct is not None:
        # the speed whose desired curve asks F x the LT-CAR fold's a_lat: v^2 kappa_max = F fold(v)
        with QuasiStaticSolver(car, variant="lt_car") as qs:
            v = float(np.sqrt(11.0 / kmax))
            for _ in range(8):
                v = float(np.sqrt(args.direct * qs.fold_a_lat(v) / kmax))
            out["direct"] = {"factor": args.direct, "v": v, "fold_a_lat": qs.fold_a_lat(v)}
        print(json.dumps(out["direct"]), flush=True)
    with QuasiStaticSolver(car, variant="lt_car") as qs:
        out["fold_a_lat"] = {f"{v:g}": qs.fold_a_lat(v) for v in speeds}
    print(json.dumps({"fold_a_lat": out["fold_a_lat"]}), flush=True)
    for variant in variants:
        model = FmiModel(None, parameters={**car.parameters, "variant": variant}, inputs=names)
        if speeds:
            print(f"# {args.circuit} {variant} continuation", flush=True)
            t0 = time.perf_counter()
            out[f"{variant}_continuation"] = run_steps(model, track_curves(car, path, speeds, args.dt, s0),
                                                       path, s0, args, car)
            print(f"# {time.perf_counter() - t0:.0f} s", flush=True)
        if args.direct is not None and variant == "lt_car":
            print(f"# {args.circuit} {variant} no continuation at {out['direct']['v']:.3f} m/s", flush=True)
            out[f"{variant}_direct"] = run_steps(model, track_curves(car, path, [out["direct"]["v"]], args.dt, s0),
                                                 path, s0, args, car)
        model.close()
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
