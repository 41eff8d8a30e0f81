"""Validation of the FMU against reference cases: co-simulation runs, their comparison with the
references, the report.

For every case (default: all under the reference folder) and mode (open_loop: replay of <case>_in.csv;
closed_loop: the reference's driver with the FMU in the loop) the FMU's Co-Simulation interface runs with
the harness as master (harness.cosim); the errors against <case>_ref.csv are judged by the case's
thresholds.json (harness.metrics) and written as metrics.csv and a self-contained report.html.
"""
from __future__ import annotations

import os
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


@dataclass
class ValidationRun:
    cases: list[Case]
    traces: dict[str, dict[str, Trace]] = field(default_factory=dict)
    comparisons: list[Comparison] = field(default_factory=list)
    identity: dict[str, object] = field(default_factory=dict)
    parameters: dict[str, dict[str, object]] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    elapsed: float = 0.0
    figures: dict[str, list] = field(default_factory=dict)  # per case, made with the runs (RunOptions.figures)
    units: dict[str, str] = field(default_factory=dict)      # the FMU's parameter units
    echoed: bool = False                                     # the per-run lines were printed as runs finished
    figure_kind: str | None = None                           # the kind of `figures`

    @property
    def all_passed(self) -> bool:
        return all(c.passed is not False for c in self.comparisons)


def car_for(case: Case, override: str | None = None) -> CarPreset:
    """The LT-CAR parameters of a case: `override` (a preset name or file), else the case's thresholds.json
    "car", which for a documented manoeuvre must be the car it was generated with (harness.case_manoeuvre).
    A case that names no car (a user's imported trace, say) needs `override`: no silent default car."""
    name = override or case.thresholds.car
    if not name:
        raise ValueError(f"case {case.name} names no car (no 'car' in its thresholds.json): give --car with a "
                         "preset name or your car's parameter file (README, 'Your car')")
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


@dataclass(frozen=True)
class RunOptions:
    """How the runs are made (picklable: it travels to worker processes and Dask workers).

    The defaults are the fast path; replay="fmpy", fast_driver=False, figures="matplotlib" and workers=1 in
    run_validation give the former code path (fmpy's Python loop, the numpy driver, matplotlib PNGs,
    one case after the other), which benchmarks/bench_validation.py measures against."""

    modes: tuple[str, ...] = MODES
    step: float = DEFAULT_STEP
    car: str | None = None
    replay: str = "c"            # open loop: "c" (harness/fmi/replay.c) or "fmpy" (the Python loop)
    fast_driver: bool = True     # the driver's scalar look-ups (bit for bit the numpy ones) or numpy
    figures: str | None = "svg"  # per-case figures made with the runs: "png", "svg", "matplotlib" or None


@dataclass
class CaseResult:
    """Everything one case contributes to a ValidationRun (made in a worker or in this process)."""

    name: str
    parameters: dict[str, object]
    traces: dict[str, Trace] = field(default_factory=dict)
    comparisons: list[Comparison] = field(default_factory=list)
    figures: list[tuple[str, object]] | None = None
    steps: int = 0


def simulate_case(sim: CoSimulator, case: Case, mode: str, car: CarPreset, step: float = DEFAULT_STEP,
                  progress: Callable[[int], None] | None = None, replay: str = "c",
                  fast_driver: bool = True) -> Trace:
    if mode == "open_loop":
        return run_open_loop(sim, case, car.parameters, step=step, progress=progress, use_c=replay == "c")
    if mode == "closed_loop":   # the reference's driver, with the car's slip mapping
        controller = controller_for_case(case, car, step)
        controller.driver.fast = fast_driver
        return run_closed_loop(sim, case, car.parameters, controller, step=step, progress=progress)
    raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")


def validate_case(sim: CoSimulator, case: Case, options: RunOptions,
                  progress: Callable[[int], None] | None = None) -> CaseResult:
    """Runs one case in every mode, compares each run with the reference, makes the case's figures."""
    preset = car_for(case, options.car)
    res = CaseResult(case.name, {"car": preset.name, "driven_axle": preset.driven_axle, **preset.parameters})
    for mode in options.modes:
        n = len(case_grid(case, options.step)) - 1
        res.steps += n
        try:
            trace = simulate_case(sim, case, mode, preset, options.step, progress, options.replay, options.fast_driver)
        except FmuError as exc:  # the FMU refused to start this run: report it, go on with the rest
            if progress is not None:
                progress(n)
            res.comparisons.append(failed_comparison(case, mode, str(exc)))
            continue
        res.traces[mode] = trace
        res.comparisons.append(compare(case, trace))
    if options.figures:
        from harness.report import case_figures_for
        res.figures = case_figures_for(case, res.traces, {c.mode: c for c in res.comparisons}, options.figures)
    return res


def _validate_case_job(fmu_path: str, case: Case, options: RunOptions) -> CaseResult:
    """validate_case in a worker process (or on a Dask worker): its own FMU instance."""
    with CoSimulator(str(fmu_path)) as sim:
        return validate_case(sim, case, options)


def _simulate_all(fmu: LoadedFmu, cases: list[Case], options: RunOptions, progress: bool, workers: int,
                  dask: str | None, echo: Callable[[str], None] | None) -> ValidationRun:
    from tqdm import tqdm
    for case in cases:
        check_fmu_variables(fmu, case)
        rebuild_manoeuvre(case)   # refuses a case whose stored manoeuvre or car disagree with the code's
        car_for(case, options.car)  # a bad --car fails here, before any run
    run = ValidationRun(cases=cases)
    run.identity = fmu_identity(fmu)
    from harness.report import git_revision
    run.identity.update({
        "git revision": git_revision(), "communication step": f"{options.step} s", "modes": ", ".join(options.modes),
        "command": " ".join(shlex.quote(a) for a in [Path(sys.executable).name, "-m", "harness"] + sys.argv[1:]),
        "Python / platform": f"{platform.python_version()} / {platform.platform()}",
    })
    run.units = {n: fmu.unit(n) or "" for n in _parameter_names(fmu)}
    total = sum((len(case_grid(c, options.step)) - 1) * len(options.modes) for c in cases)
    bar = tqdm(total=total, unit="step", desc="co-simulation", disable=not progress, mininterval=0.3,
               file=sys.stderr, dynamic_ncols=True)
    results: dict[str, CaseResult] = {}

    def finished(res: CaseResult) -> None:
        results[res.name] = res
        if echo is not None:
            for c in res.comparisons:
                (bar.write if progress else echo)(summary_line(c))

    try:
        if dask or workers > 1:
            for res in _run_parallel(fmu, cases, options, workers, dask, bar):
                finished(res)
        else:
            sim = CoSimulator(fmu)
            try:
                for case in cases:
                    bar.set_postfix_str(case.name)
                    finished(validate_case(sim, case, options, progress=bar.update))
            finally:
                sim.close()
    finally:
        bar.close()
    for case in cases:  # the serial order, whatever order the runs finished in
        res = results[case.name]
        run.parameters[case.name] = res.parameters
        if res.traces:
            run.traces[case.name] = res.traces
        run.comparisons.extend(res.comparisons)
        if res.figures is not None:
            run.figures[case.name] = res.figures
    run.echoed = echo is not None
    run.figure_kind = options.figures
    return run


def _run_parallel(fmu: LoadedFmu, cases: list[Case], options: RunOptions, workers: int, dask: str | None, bar):
    """Yields the CaseResults as they finish: on a Dask cluster (scheduler address) or in worker processes."""
    jobs = sorted(cases, key=lambda c: -(c.stop_time - c.start_time))  # longest first: shorter tail
    if dask:
        from distributed import Client, as_completed
        with Client(dask, timeout="20s") as client:
            futures = [client.submit(_validate_case_job, str(fmu.path), c, options, pure=False) for c in jobs]
            for fut in as_completed(futures):
                res = fut.result()
                bar.update(res.steps)
                yield res
        return
    import concurrent.futures as cf
    import multiprocessing as mp
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(_validate_case_job, str(fmu.path), c, options) for c in jobs]
        for fut in cf.as_completed(futures):
            res = fut.result()
            bar.update(res.steps)
            yield res


def _parameter_names(fmu: LoadedFmu) -> list[str]:
    return [v.name for v in fmu.model_description.modelVariables if v.causality == "parameter"]


def default_workers(n_cases: int) -> int:
    """Worker processes for n cases: one per core, at most one per case. (On a machine whose cores are
    all busy with other work the extra processes only add their start-up: `workers=1` is then as fast.)"""
    return max(1, min(n_cases, os.cpu_count() or 1))


def run_validation(fmu_path: str | Path | None = None, case_names: Sequence[str] | None = None,
                   modes: Sequence[str] = MODES, step: float = DEFAULT_STEP, car: str | None = None,
                   reference_dir: str | Path | None = None, progress: bool = True, workers: int | None = None,
                   dask: str | None = None, replay: str = "c", fast_driver: bool = True,
                   figures: str | None = "svg", echo: Callable[[str], None] | None = None) -> ValidationRun:
    """Co-simulates the FMU on the cases (default: all under the reference folder) in each mode.

    workers: processes running cases side by side (default `default_workers`: one per core, at most one
    per case; 1: all in this process); dask: the address of a Dask scheduler (tcp://host:port) to run the cases on
    instead. The results are the same whichever runs them. figures: the per-case report figures are
    made with the runs (harness.report.FIGURE_KINDS: "png", "svg", "matplotlib" the former figures; None:
    later, by validation_report). echo: called with
    each run's one-line summary as soon as its case has finished (e.g. print)."""
    if not step > 0:
        raise ValueError(f"communication step must be positive, got {step}")
    if replay not in ("c", "fmpy"):
        raise ValueError(f"replay must be 'c' or 'fmpy', got {replay!r}")
    if figures not in (None, "png", "svg", "matplotlib"):
        raise ValueError(f"figures must be 'png', 'svg', 'matplotlib' or None, got {figures!r}")
    reference_dir = default_reference_dir() if reference_dir is None else Path(reference_dir)
    started = _time.perf_counter()
    cases = load_cases(case_names, reference_dir)
    if not cases:
        raise ValueError(f"no reference case found under {reference_dir} (generate them with "
                         f"`python -m harness reference`)")
    options = RunOptions(tuple(modes), float(step), car, replay, fast_driver, figures)
    workers = default_workers(len(cases)) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    fmu = LoadedFmu.load(fmu_path if fmu_path is not None else default_fmu_path())
    try:
        run = _simulate_all(fmu, cases, options, progress, workers, dask, echo)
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


def validation_report(run: ValidationRun, title: str = "LT-CAR FMU validation against reference traces",
                      figures: str | None = None):
    """The report of a run; the per-case figures made with the runs are used when the run has them (of the
    kind asked, default: the run's), else they are made here ("png", "svg", or "matplotlib")."""
    from harness.report import Report, validation_sections
    report = Report(title, intro_html=READING_GUIDE)
    figures = figures or run.figure_kind or "svg"
    made = run.figures if figures == run.figure_kind else None
    report.extend(validation_sections(run.cases, run.traces, run.comparisons, run.identity, run.parameters,
                                      run.notes, run.units, made, figures))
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
gives 1 - r). Green rows pass the case's threshold, red rows fail, grey rows are informational (the row says
why).</p>"""


def write_outputs(run: ValidationRun, out: str | Path, report=None) -> tuple[Path, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = report or validation_report(run)
    html = report.render()  # rendered before anything is written: a failure leaves both files as they were
    csv_text = metrics_csv(run.comparisons)
    atomic_write_text(out / "metrics.csv", csv_text)
    atomic_write_text(out / "report.html", html)
    return out / "metrics.csv", out / "report.html"


def print_summary(run: ValidationRun, file=None) -> None:
    """The per-run lines (unless they were printed as the runs finished) and a count of the verdicts
    (file None: the standard output of the time of the call, not of the import)."""
    file = sys.stdout if file is None else file
    if not run.echoed:
        for c in run.comparisons:
            print(summary_line(c), file=file)
    for c in run.comparisons:
        if c.failure:
            print(f"  {c.case} [{c.mode}]: {c.failure}", file=file)
    verdicts = [c.passed for c in run.comparisons]
    print(f"{len(verdicts)} runs of {len(run.cases)} case(s): {verdicts.count(True)} passed, "
          f"{verdicts.count(False)} failed, {verdicts.count(None)} without thresholds", file=file)


def preflight(fmu_path: str | Path | None, case_names: Sequence[str] | None, modes: Sequence[str], step: float,
              car: str | None, reference_dir: str | Path | None = None) -> str | None:
    """Checks the inputs of a validation before it starts (the cases, the FMU, each case's stored manoeuvre and
    car, each car's parameters against the FMU's) and returns what the co-simulation will do and about how
    long it takes (from a short calibration run per mode); None when there is no case (run_validation says so).
    A parameter the FMU does not take is bad input (ValueError), not a failed run."""
    from harness.case_manoeuvre import rebuild_manoeuvre
    from harness.estimates import cosimulation_cost, cosimulation_plan
    from harness.fmi import ParameterSet
    cases = load_cases(case_names, default_reference_dir() if reference_dir is None else Path(reference_dir))
    if not cases:
        return None
    with LoadedFmu.load(fmu_path if fmu_path is not None else default_fmu_path()) as fmu:
        for case in cases:
            check_fmu_variables(fmu, case)
            window = case.stop_time - case.start_time
            if step > window:
                raise ValueError(f"--step {step:g} s is longer than case {case.name}'s window of {window:g} s "
                                 f"(StartTime {case.start_time:g} to StopTime {case.stop_time:g} s): give a shorter step")
            rebuild_manoeuvre(case)   # a stored manoeuvre or car that disagree with the code's: refused here
            preset = car_for(case, car)
            try:
                ParameterSet.from_mapping(fmu, dict(preset.parameters))
            except FmuError as exc:
                raise ValueError(f"case {case.name}: car {preset.name}: {exc}") from None
        cost = cosimulation_cost(fmu, cases[0], modes, step, car)
    return cosimulation_plan(cases, modes, step, cost)

