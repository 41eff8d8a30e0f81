"""What `calibrate` writes: the calibrated car (a harness.presets parameter file), the parameter table
with 95 % intervals, the correlation matrix, residuals per case, and the report (fit and held-out
validation against the car the calibration started from)."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Sequence

from harness.calibration.problem import CalibrationResult
from harness.crosscheck import atomic_write_text
from harness.presets import CarPreset

COMPARED = ("v_x", "v_y", "psi_dot", "load_front", "load_rear", "path_error")


def calibrated_preset(result: CalibrationResult, car: CarPreset) -> dict[str, object]:
    lm = result.lm
    return {
        "description": f"{car.name} calibrated from traces ({', '.join(c.name for c in result.problem.cases)}) "
                       f"on {', '.join(result.problem.names)}",
        "driven_axle": car.driven_axle,
        "parameters": {**car.parameters, **result.parameters},
        "calibration": {
            "started_from": car.name, "cases": [c.name for c in result.problem.cases],
            "windows": {c.name: c.provenance.get("window") for c in result.problem.cases},
            "signals": list(result.problem.signals), "loop": result.problem.loop,
            "simulation": result.problem.simulation if result.problem.loop == "open" else "rk4",
            "cost": lm.cost, "iterations": lm.iterations,
            "trials": lm.evaluations, "rejected_trials": lm.rejected, "refused_trials": lm.refused,
            "message": lm.message, "seconds": result.elapsed,
            "intervals": {"method": result.conf.method, "bandwidths": list(result.conf.lags)},
            # an estimate at a bound has no interval (ParameterEstimate.interval): null
            "estimates": [{"name": e.name, "value": e.value, "ci95": list(e.interval) if e.interval else None,
                           "std": e.std, "undetermined": e.undetermined} for e in result.estimates],
        },
    }


def parameters_csv(result: CalibrationResult) -> str:
    """One row per parameter; ci95_low and ci95_high are empty for an estimate at a bound (no interval there:
    ParameterEstimate.interval)."""
    lines = ["name,start,value,lower_bound,upper_bound,ci95_low,ci95_high,std,at_bound,undetermined"]
    for e in result.estimates:
        ci = [f"{v:.17g}" for v in e.interval] if e.interval else ["", ""]
        lines.append(",".join([e.name] + [f"{v:.17g}" for v in (e.start, e.value, e.lower_bound, e.upper_bound)]
                              + ci + [f"{e.std:.17g}", str(e.at_bound).lower(), '"' + e.undetermined + '"']))
    return "\n".join(lines) + "\n"


def correlation_csv(result: CalibrationResult) -> str:
    names = result.problem.names
    lines = ["name," + ",".join(names)]
    for n, row in zip(names, result.correlation):
        lines.append(n + "," + ",".join(f"{v:.6f}" if math.isfinite(v) else "nan" for v in row))
    return "\n".join(lines) + "\n"


def residuals_csv(result: CalibrationResult) -> str:
    lines = ["case,signal,weight,rms,max,weighted_cost"]
    for r in result.per_case:
        lines.append(f"{r['case']},{r['signal']},{r['weight']:.9g},{r['rms']:.9g},{r['max']:.9g},{r['weighted_cost']:.9g}")
    return "\n".join(lines) + "\n"


def interval_method_text(conf) -> str:
    """How the 95 % intervals were computed, in a sentence for the terminal and the report."""
    if conf.method == "hac":
        lags = ", ".join(str(n) for n in conf.lags)
        return ("Intervals: sandwich covariance (J^T J)^-1 B (J^T J)^-1 with B the Bartlett-weighted "
                f"autocovariance of the scores (Newey-West; bandwidths {lags} samples per case, Andrews' rule), so "
                "residuals correlated in time and between the signals of a case widen them; under strong "
                "correlation they are still somewhat narrow (docs/calibration.md), and a wide interval or a high "
                "correlation is the reliable signal.")
    return ("Intervals: s^2 (J^T J)^-1 with the residual variance s^2, which treats the residuals as independent: "
            "model error makes them correlated in time, and these intervals are then far too narrow.")


def print_table(result: CalibrationResult, file=None) -> None:
    import sys
    file = file or sys.stdout
    lm = result.lm
    print(f"cost {lm.cost:.6g} after {lm.iterations} iterations ({lm.evaluations} trials, {lm.rejected} rejected, "
          f"{len(lm.refused)} refused by the FMU; {result.problem.simulations} case simulations, "
          f"{result.problem.sensitivity_runs} with sensitivities) in {result.elapsed:.2f} s: {lm.message}", file=file)
    print(f"{'parameter':<16}{'start':>13}{'value':>13}{'95 % interval':>30}  note", file=file)
    for e in result.estimates:
        note = e.undetermined or ("at a bound" if e.at_bound else "")
        ci = f"[{e.ci_low:>12.6g}, {e.ci_high:>12.6g}]" if e.interval else f"{'none (at a bound)':>28}"
        print(f"{e.name:<16}{e.start:>13.6g}{e.value:>13.6g}   {ci}  {note}", file=file)
    print(interval_method_text(result.conf), file=file)
    bound = at_bound_text(result)
    if bound:
        print(bound, file=file)


def at_bound_text(result: CalibrationResult) -> str:
    """Why an estimate at a bound gets no interval (empty when none is at a bound)."""
    ends = [f"{e.name} ended at its {'lower' if abs(e.value - e.lower_bound) <= abs(e.value - e.upper_bound) else 'upper'}"
            f" bound {e.value:.6g}" for e in result.estimates if e.at_bound]
    if not ends:
        return ""
    return (f"{'; '.join(ends)}: no 95 % interval, since the normal approximation the intervals rest on holds only "
            f"for an optimum inside the bounds. The data pushed the fit there: the traces do not determine it, "
            f"or the model (or, closed loop, the driver) cannot reproduce them; widen --bounds only if the bound "
            f"is not physical.")


def fit_section_html(result: CalibrationResult) -> str:
    from harness.report import esc, table_html
    lm, p = result.lm, result.problem
    rows = []
    classes = []
    for e in result.estimates:
        rows.append([esc(e.name), f"{e.start:.6g}", f"{e.value:.6g}", f"[{e.lower_bound:.4g}, {e.upper_bound:.4g}]",
                     f"[{e.ci_low:.6g}, {e.ci_high:.6g}]" if e.interval else "none (at a bound)",
                     f"{100 * (e.ci_high - e.value) / abs(e.value):.3g} %" if e.value and e.interval else "n/a",
                     esc(e.undetermined or ("at a bound" if e.at_bound else "determined"))])
        classes.append("fail" if e.undetermined else "")
    sens_steps = p.sensitivity_substeps or p.substeps
    if p.loop == "closed":
        how = (f"Closed loop: the FMU (RK4, {p.substeps} steps per communication interval) driven by the case's "
               f"driver along its path and speed profile in {len(p.cases)} case(s)")
        sens = f"forward sensitivity equations of the closed loop through the RK4 map, {sens_steps} steps per interval"
    elif p.simulation == "cosimulation":
        how = f"Open-loop Co-Simulation of the FMU replaying the measured inputs of {len(p.cases)} case(s)"
        n = p.sensitivity_substeps
        steps = (f"{n} step{'s' if n != 1 else ''} per communication interval" if n else "steps of at most 0.01 s")
        sens = f"forward sensitivity equations through the RK4 map, {steps}, restarted at each sample of the Co-Simulation"
    else:
        how = f"Open-loop replay of the measured inputs of {len(p.cases)} case(s) through the RK4 map"
        sens = f"forward sensitivity equations through the RK4 map, {p.substeps} steps per communication interval"
    html = [f"<p>{how} "
            f"({esc(', '.join(c.name for c in p.cases))}), signals {esc(', '.join(p.signals))} weighted by "
            f"1 / mean |data|; Levenberg-Marquardt within bounds, sensitivities from the FMU ({sens}). Final cost "
            f"{lm.cost:.6g} (mean squared weighted residual) after {lm.iterations} iterations, {lm.evaluations} "
            f"trials ({lm.rejected} rejected, {len(lm.refused)} refused by the FMU), {result.elapsed:.1f} s: "
            f"{esc(lm.message)}.</p>",
            table_html(["parameter", "start", "calibrated", "bounds", "95 % interval", "half width", "determined"],
                       rows, row_classes=classes)]
    if at_bound_text(result):
        html.append(f"<p>{esc(at_bound_text(result))}</p>")
    if lm.refused:
        html.append("<p>Trials the FMU refused (each cost its trial, not the calibration):</p><ul>"
                    + "".join(f"<li>{esc(r)}</li>" for r in lm.refused[:10]) + "</ul>")
    names = list(p.names)
    corr_rows = [[esc(n)] + [(f"<b>{v:.3f}</b>" if abs(v) > 0.95 and i != j else f"{v:.3f}") if math.isfinite(v) else "n/a"
                             for j, v in enumerate(row)] for i, (n, row) in enumerate(zip(names, result.correlation))]
    html.append("<p>Correlation of the estimates (bold: |r| &gt; 0.95, the traces do not separate the two):</p>"
                + table_html([""] + names, corr_rows))
    html.append(f"<p>{esc(interval_method_text(result.conf))}</p>")
    res_rows = [[esc(r["case"]), esc(r["signal"]), f"{r['rms']:.4g}", f"{r['max']:.4g}", f"{r['weighted_cost']:.4g}"]
                for r in result.per_case]
    html.append("<p>Residuals per case at the optimum (model minus data):</p>"
                + table_html(["case", "signal", "RMS", "max", "weighted cost"], res_rows, left=2))
    return "".join(html)


def holdout_table(before, after, label_before: str, label_after: str) -> tuple[list[str], list[list[str]]]:
    """RMS errors per held-out case, mode and signal: the starting car against the calibrated one."""
    header = ["case", "mode", "signal", f"RMS {label_before}", f"RMS {label_after}", "ratio"]
    rows = []
    idx = {(c.case, c.mode): c for c in before.comparisons}
    for c in after.comparisons:
        b = idx.get((c.case, c.mode))
        for s in COMPARED:
            try:
                ma = c.metric(s)
                mb = b.metric(s) if b is not None else None
            except KeyError:
                continue
            ra, rb = ma.rms_error, (mb.rms_error if mb is not None else float("nan"))
            rows.append([c.case, c.mode, s, f"{rb:.4g}", f"{ra:.4g}", f"{ra / rb:.3f}" if rb else "n/a"])
    return header, rows


def write_outputs(result: CalibrationResult, car: CarPreset, out: str | Path, holdout: Sequence[str] = (),
                  reference_dir=None, modes: Sequence[str] = ("open_loop", "closed_loop"),
                  progress: bool = False, car_source: str | None = None) -> dict[str, Path]:
    from harness.report import Report, Section, esc, table_html
    from harness.validation import run_validation, validation_report
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    preset_path = out / "car.json"
    atomic_write_text(preset_path, json.dumps(calibrated_preset(result, car), indent=1) + "\n")
    files = {"car": preset_path}
    for name, text in (("parameters.csv", parameters_csv(result)), ("correlation.csv", correlation_csv(result)),
                       ("residuals.csv", residuals_csv(result))):
        atomic_write_text(out / name, text)
        files[name] = out / name
    report = Report("LT-CAR calibration from traces")
    report.extend([Section("Calibration: fit cases", fit_section_html(result))])
    if holdout:
        fmu = result.problem.fmu
        before = run_validation(fmu, holdout, modes, car=car_source or car.name, reference_dir=reference_dir,
                                progress=progress) if (car_source or _is_named(car)) else None
        after = run_validation(fmu, holdout, modes, car=str(preset_path), reference_dir=reference_dir, progress=progress)
        html = (f"<p>Held-out cases {esc(', '.join(holdout))}, run with the calibrated car "
                f"({esc(preset_path.name)}) by harness.validation, both modes.</p>")
        if before is not None:
            header, rows = holdout_table(before, after, car.name, "calibrated")
            html += table_html(header, rows, left=3)
            atomic_write_text(out / "holdout.csv", ",".join(header) + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
            files["holdout.csv"] = out / "holdout.csv"
        report.extend([Section("Held-out validation", html)])
        report.extend(validation_report(after, "held-out").sections)
        result.holdout = (before, after)
    files["report"] = report.write(out / "report.html")
    return files


def _is_named(car: CarPreset) -> bool:
    from harness.presets import preset_names
    return car.name in preset_names()
