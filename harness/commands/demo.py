"""`demo`: the project's main job (`make demo`): the validation of the FMU on every reference case in
open and closed loop, the equilibrium manifold (Section III) and the two PRONTO exploration studies
(Section IV), in one report: DIR/report.html (and DIR/metrics.csv, DIR/manifold/, DIR/explore_*/).

A part that fails is replaced in the report by a section naming the error; the rest is still written,
and the command then exits with status 1.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from harness.commands.common import EXIT_CODES, add_case_arguments, modes_of, output_dir, output_file
from harness.commands.explore import IterationCounter, human_summary
from harness.commands.validate import add_junit_argument, announce_validation

DESCRIPTION = """\
The project's main job (what `make demo` runs), in four parts, each announced on the terminal with what
it does and about how long it takes:

1. validation: the FMU co-simulated against every reference case in open loop (the reference's inputs
   replayed) and closed loop (the reference's driver drives the FMU), judged by each case's
   thresholds.json -> DIR/metrics.csv (and DIR/junit.xml with --junit-xml);
2. equilibrium manifold (Section III of the paper): slices of the saloon and sports cars at 10-40 m/s
   traced through the fold, stability, understeer, the Fig. 3/4 figures -> DIR/manifold/;
3. chicane exploration (Section IV-C, Algorithm 4): PRONTO on the chicane references at 50-100 % of the
   lateral limit -> DIR/explore_chicane/ (summary.json, optimal trajectories, iteration logs); skipped,
   with a note, when the reference folder has no chicane family (your own cases);
4. circuit exploration (Section IV-D, Algorithm 5): PRONTO at constant speeds 20-25 m/s on the study
   circuit, LT-CAR and the bicycle model -> DIR/explore_track/.

The case options (--case, --mode, --step, --car) shape the validation part alone (--reference-dir also
gives part 3 its references); parts 2-4 run the paper's studies with their own cars and settings
(`manifold` and `explore` take yours).
Everything goes into one self-contained DIR/report.html. A part that fails is replaced in the report by
a section naming the error, the other parts still run, and the exit status is then 1 (failed thresholds
do not change the exit status here: they are in the report, metrics.csv and the JUnit file). DIR/timings.json
keeps each part's wall time: the next run's estimates come from it."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: validation on all reference cases, equilibrium manifold and "
                                    "the PRONTO studies -> DIR/report.html",
                       description=DESCRIPTION, epilog=EXIT_CODES)
    add_case_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--out", default="out/demo", metavar="DIR", help="output folder")
    add_junit_argument(p)
    p.set_defaults(func=run)


def _announce(part: str, what: str, expected: str) -> None:
    print(f"\n== {part}: {what}" + (f"; {expected}" if expected else ""), flush=True)


def run(args: argparse.Namespace) -> int:
    out = output_dir(args.out)
    junit = output_file(args.junit_xml, "--junit-xml") if args.junit_xml else None
    from harness.crosscheck import list_cases
    from harness.estimates import Timings
    from harness.exploration_report import report_section as exploration_section
    from harness.exploration_studies import (
        ChicaneStudy,
        TrackStudy,
        missing_chicane_percents,
        run_chicane_study,
        run_track_study,
    )
    from harness.manifold_report import report_section as manifold_section
    from harness.manifold_study import ManifoldStudy, run_manifold_study, write_manifold_outputs
    from harness.report import Report, Section, esc
    from harness.validation import print_summary, run_validation, validation_report, write_outputs
    timings = Timings(out)
    status = 0
    result = None
    started = time.perf_counter()
    if list_cases(args.reference_dir) or args.cases:
        _announce("validation", "co-simulation of the FMU against the reference cases", "")
        announce_validation(args)
        t0 = time.perf_counter()
        result = run_validation(args.fmu, args.cases, modes_of(args), args.step, args.car, args.reference_dir,
                                progress=not args.no_progress, echo=print)
        print_summary(result)
        print(f"making the validation figures {timings.expect('validation report')}".rstrip(), flush=True)
        t1 = time.perf_counter()
        report = validation_report(result, title="LT-CAR FMU: validation report")
        timings.record("validation report", time.perf_counter() - t1)
        timings.record("validation", time.perf_counter() - t0)
    else:
        report = Report("LT-CAR FMU: validation report")
        report.add_section("Validation", "<p class=\"fail\">No reference case found: generate them with "
                                         "<code>python -m harness reference</code>.</p>")
        print("warning: no reference case found; the report has no validation section")

    def manifold() -> Section:
        target = out / "manifold"
        study = ManifoldStudy(fmu=args.fmu)
        write_manifold_outputs(run_manifold_study(study, progress=not args.no_progress), target)
        return manifold_section(target)

    def exploration(study: str) -> Section:
        target = out / f"explore_{study}"
        target.mkdir(parents=True, exist_ok=True)
        counter = IterationCounter(enabled=not args.no_progress)
        try:
            summary = (run_chicane_study(ChicaneStudy(fmu=args.fmu, references=args.reference_dir), target, counter)
                       if study == "chicane" else run_track_study(TrackStudy(fmu=args.fmu), target, counter))
        finally:
            counter.close()
        (target / "summary.json").write_text(json.dumps(summary, indent=1))
        for line in human_summary(summary):
            print(line)
        print(f"wrote {target / 'summary.json'}")
        return exploration_section(target)

    parts = [("equilibrium manifold",
              "slices of the saloon and sports cars through the fold by continuation (the bar counts slices)",
              manifold),
             ("chicane exploration",
              "PRONTO on the chicane references, one problem per continuation step (iterations counted: their "
              "number is not known in advance)", lambda: exploration("chicane")),
             ("circuit exploration",
              "PRONTO at constant speeds on the study circuit, LT-CAR then the bicycle model (iterations counted)",
              lambda: exploration("track"))]
    from harness.crosscheck import default_reference_dir
    refs = default_reference_dir() if args.reference_dir is None else Path(args.reference_dir)
    missing = missing_chicane_percents(refs)
    for name, what, make in parts:
        if name == "chicane exploration" and missing:   # a user's own reference folder: not a failure
            note = (f"skipped: the reference folder {refs} has no chicane_{missing[0]:03d} (the chicane study's "
                    f"desired curves are chicane_050 ... chicane_100; `explore chicane --cases` takes your own)")
            print(f"{name}: {note}")
            report.add_section(f"{name}: skipped", f"<p>{esc(note)}</p>")
            continue
        _announce(name, what, timings.expect(name))
        t0 = time.perf_counter()
        try:
            report.extend([make()])
        except Exception as exc:  # a broken part must not cost the rest of the report
            status = 1
            report.add_section(f"{name}: failed", f"<p class=\"fail\">{esc(type(exc).__name__)}: {esc(exc)}</p>")
            print(f"error: the {name} failed: {exc}")
        timings.record(name, time.perf_counter() - t0)
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    print("\n== writing the report", flush=True)
    if result is not None:
        csv_path, html_path = write_outputs(result, out, report)
    else:
        html_path, csv_path = report.write(out / "report.html"), None
    print(f"wrote {html_path}" + (f" and {csv_path}" if csv_path else ""))
    if junit is not None and result is not None:
        from harness.junit import write_junit_xml
        print(f"wrote {write_junit_xml(result.comparisons, junit, result.elapsed)}")
    timings.record("total", time.perf_counter() - started)
    timings.save()
    print(f"demo: {time.perf_counter() - started:.0f} s in all (each part's time in {timings.path})")
    return status
