"""Validation of the FMU against reference cases: co-simulation runs, their comparison with the
references, the report.

For every case (default: all under the reference folder) and mode (open_loop: replay of <case>_in.csv;
closed_loop: the reference's driver with the FMU in the loop) the FMU's Co-Simulation interface runs with
the harness as master (harness.cosim); the errors against <case>_ref.csv are judged by the case's
thresholds.json (harness.metrics) and written as metrics.csv and a self-contained report.html.
"""
from __future__ import annotations

import platform
import shlex
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from harness.case_manoeuvre import check_car, rebuild_manoeuvre
from harness.cosim import (
    DEFAULT_STEP,
    CoSimulator,
    Trace,
    case_grid,
    controller_for_case,
    run_closed_loop,
    run_open_loop,
)
from harness.crosscheck import MODES, Case, atomic_write_text, check_fmu_variables, default_reference_dir, load_cases
from harness.fmi import FmuError, LoadedFmu, default_fmu_path, fmu_file_hash
from harness.metrics import Comparison, compare, failed_comparison, metrics_csv, summary_line
from harness.presets import CarPreset, resolve_car

DEFAULT_CAR = "bmw320i"


@dataclass
class ValidationRun:
    cases: list[Case]
    traces: dict[str, dict[str, Trace]] = field(default_factory=dict)
    comparisons: list[Comparison] = field(default_factory=list)
    identity: dict[str, object] = field(default_factory=dict)
    parameters: dict[str, dict[str, object]] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    elapsed: float = 0.0

    @property
    def all_passed(self) -> bool:
        return all(c.passed is not False for c in self.comparisons)


def car_for(case: Case, override: str | None = None) -> CarPreset:
    """The LT-CAR parameters of a case: `override` (a preset name or file), else the case's thresholds.json
    "car", which for a documented manoeuvre must be the car it was generated with (harness.case_manoeuvre)."""
    name = override or case.thresholds.car or DEFAULT_CAR
    try:
        preset = resolve_car(name)
    except ValueError as exc:
        raise ValueError(f"case {case.name}: LT-CAR parameters {name!r}: {exc}") from None
    if override is None:
        check_car(case, preset)
    return preset


def fmu_identity(fmu: LoadedFmu) -> dict[str, object]:
    md = fmu.model_description
    return {"FMU file": str(fmu.path), "FMU sha256": fmu_file_hash(fmu.path), "FMU GUID": md.guid,
            "model name": md.modelName, "model version": getattr(md, "version", "") or "",
            "generation tool": md.generationTool or "", "FMI version": md.fmiVersion}


def simulate_case(sim: CoSimulator, case: Case, mode: str, car: CarPreset, step: float = DEFAULT_STEP,
                  progress: Callable[[int], None] | None = None) -> Trace:
    if mode == "open_loop":
        return run_open_loop(sim, case, car.parameters, step=step, progress=progress)
    if mode == "closed_loop":   # the reference's driver, with the car's slip mapping
        return run_closed_loop(sim, case, car.parameters, controller_for_case(case, car, step), step=step,
                               progress=progress)
    raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")


def _simulate_all(fmu: LoadedFmu, cases: list[Case], modes: Sequence[str], step: float, car: str | None,
                  progress: bool) -> ValidationRun:
    from tqdm import tqdm
    for case in cases:
        check_fmu_variables(fmu, case)
        rebuild_manoeuvre(case)   # refuses a case whose stored manoeuvre or car disagree with the code's
    run = ValidationRun(cases=cases)
    run.identity = fmu_identity(fmu)
    from harness.report import git_revision
    run.identity.update({
        "git revision": git_revision(), "communication step": f"{step} s", "modes": ", ".join(modes),
        "command": " ".join(shlex.quote(a) for a in [Path(sys.executable).name, "-m", "harness"] + sys.argv[1:]),
        "Python / platform": f"{platform.python_version()} / {platform.platform()}",
    })
    cars = {c.name: car_for(c, car) for c in cases}
    total = sum((len(case_grid(c, step)) - 1) * len(modes) for c in cases)
    sim = CoSimulator(fmu)
    bar = tqdm(total=total, unit="step", desc="co-simulation", disable=not progress, mininterval=0.3,
               file=sys.stderr, dynamic_ncols=True)
    try:
        for case in cases:
            preset = cars[case.name]
            run.parameters[case.name] = {"car": preset.name, "driven_axle": preset.driven_axle, **preset.parameters}
            for mode in modes:
                bar.set_postfix_str(f"{case.name} {mode}")
                try:
                    trace = simulate_case(sim, case, mode, preset, step, progress=bar.update)
                except FmuError as exc:  # the FMU refused to start this run: report it, go on with the rest
                    bar.update(len(case_grid(case, step)) - 1)
                    run.comparisons.append(failed_comparison(case, mode, str(exc)))
                    continue
                run.traces.setdefault(case.name, {})[mode] = trace
                run.comparisons.append(compare(case, trace))
    finally:
        bar.close()
        sim.close()
    return run


def run_validation(fmu_path: str | Path | None = None, case_names: Sequence[str] | None = None,
                   modes: Sequence[str] = MODES, step: float = DEFAULT_STEP, car: str | None = None,
                   reference_dir: str | Path | None = None, progress: bool = True) -> ValidationRun:
    """Co-simulates the FMU on the cases (default: all under the reference folder) in each mode."""
    if not step > 0:
        raise ValueError(f"communication step must be positive, got {step}")
    reference_dir = default_reference_dir() if reference_dir is None else Path(reference_dir)
    started = _time.perf_counter()
    cases = load_cases(case_names, reference_dir)
    if not cases:
        raise ValueError(f"no reference case found under {reference_dir} (generate them with "
                         f"`python -m harness reference`)")
    fmu = LoadedFmu.load(fmu_path if fmu_path is not None else default_fmu_path())
    try:
        run = _simulate_all(fmu, cases, modes, step, car, progress)
    finally:
        fmu.cleanup()
    run.notes = paper_bar_notes(run.comparisons)
    run.elapsed = _time.perf_counter() - started
    return run


# Section IV-C of the paper: LT-CAR against Adams on the chicane, after its trajectory optimization
PAPER_CHICANE_BAR = {"path_error": 0.2, "v_x": 0.36, "v_y": 0.22}


def paper_bar_notes(comparisons: Sequence[Comparison]) -> dict[str, str]:
    """For the chicane cases: the paper's Adams comparison next to what co-simulation alone gives."""
    notes: dict[str, str] = {}
    for c in comparisons:
        if not c.case.startswith("chicane"):
            continue
        got = ", ".join(f"{s} {c.metric(s).max_error:.3g}" for s in PAPER_CHICANE_BAR)
        notes.setdefault(c.case, "The paper's bar for its Adams chicane (Section IV-C, reached there after "
                                 "trajectory optimization, see the exploration section): path error < 0.2 m, v_x error "
                                 "< 0.36 m/s, v_y error < 0.22 m/s. "
                                 "Maximum errors here, co-simulation alone:")
        notes[c.case] += f" {c.mode.replace('_', ' ')}: {got};"
    return {k: v.rstrip(";") + "." for k, v in notes.items()}


def validation_report(run: ValidationRun, title: str = "LT-CAR FMU validation against reference traces"):
    from harness.report import Report, validation_sections
    report = Report(title, intro_html=READING_GUIDE)
    report.extend(validation_sections(run.cases, run.traces, run.comparisons, run.identity, run.parameters,
                                      run.notes))
    return report


READING_GUIDE = """<p class="small">How to read this report: every case is run twice, <b>open loop</b> (the
reference's own inputs delta, kappa_front, kappa_rear replayed into the FMU from the reference's initial
state: how far the model drifts from the reference for the same inputs) and <b>closed loop</b> (the same
driver as the reference tracks the same path and speed profile with the FMU in the loop: how differently
the model drives the manoeuvre). Errors are FMU minus reference at the reference's samples.
<i>path error</i> is the distance from the reference car's driven path (positive: FMU to the right),
<i>position error</i> the distance at equal time (it also counts lag along the path). Speeds are those of
the rear contact point in the body frame (v_x forward, v_y right). Axle loads are in N, positive in
compression; <i>load correlation</i> r measures how well the load transfer follows the reference's (the CSV
gives 1 - r). Green rows pass the case's threshold, red rows fail, grey rows have no threshold.</p>"""


def write_outputs(run: ValidationRun, out: str | Path, report=None) -> tuple[Path, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = report or validation_report(run)
    html = report.render()  # rendered before anything is written: a failure leaves both files as they were
    csv_text = metrics_csv(run.comparisons)
    atomic_write_text(out / "metrics.csv", csv_text)
    atomic_write_text(out / "report.html", html)
    return out / "metrics.csv", out / "report.html"


def print_summary(run: ValidationRun, file=sys.stdout) -> None:
    for c in run.comparisons:
        print(summary_line(c), file=file)
        if c.failure:
            print(f"  {c.failure}", file=file)
