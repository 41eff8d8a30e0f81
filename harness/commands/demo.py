"""`demo`: the project's main job (`make demo`): the validation of the FMU on every reference case in
open and closed loop, the equilibrium manifold (Section III) and the two PRONTO exploration studies
(Section IV), in one report: DIR/report.html (and DIR/metrics.csv, DIR/manifold/, DIR/explore_*/).

A part that fails is replaced in the report by a section naming the error; the rest is still written,
and the command then exits with status 1.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from harness.commands.common import add_case_arguments, modes_of


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: validation on all reference cases, equilibrium manifold and "
                                    "the PRONTO studies -> DIR/report.html")
    add_case_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from harness.crosscheck import list_cases
    from harness.exploration_report import report_section as exploration_section
    from harness.exploration_studies import ChicaneStudy, TrackStudy, run_chicane_study, run_track_study
    from harness.manifold_report import report_section as manifold_section
    from harness.manifold_study import ManifoldStudy, run_manifold_study, write_manifold_outputs
    from harness.report import Report, Section, esc
    from harness.validation import print_summary, run_validation, validation_report, write_outputs
    out = Path(args.out)
    status = 0
    result = None
    if list_cases(args.reference_dir) or args.cases:
        result = run_validation(args.fmu, args.cases, modes_of(args), args.step, args.car, args.reference_dir,
                                progress=not args.no_progress, echo=print)
        report = validation_report(result, title="LT-CAR FMU: validation report")
        print_summary(result)
    else:
        report = Report("LT-CAR FMU: validation report")
        report.add_section("Validation", "<p class=\"fail\">No reference case found: generate them with "
                                         "<code>python -m harness reference</code>.</p>")
        print("warning: no reference case found; the report has no validation section")

    def manifold() -> Section:
        target = out / "manifold"
        write_manifold_outputs(run_manifold_study(ManifoldStudy(fmu=args.fmu), progress=not args.no_progress),
                               target)
        return manifold_section(target)

    def exploration(study: str) -> Section:
        target = out / f"explore_{study}"
        target.mkdir(parents=True, exist_ok=True)
        summary = (run_chicane_study(ChicaneStudy(fmu=args.fmu, references=args.reference_dir), target)
                   if study == "chicane" else run_track_study(TrackStudy(fmu=args.fmu), target))
        (target / "summary.json").write_text(json.dumps(summary, indent=1))
        return exploration_section(target)

    parts = [("equilibrium manifold", manifold), ("chicane exploration", lambda: exploration("chicane")),
             ("circuit exploration", lambda: exploration("track"))]
    for name, make in parts:
        try:
            report.extend([make()])
        except Exception as exc:  # a broken part must not cost the rest of the report
            status = 1
            report.add_section(f"{name}: failed", f"<p class=\"fail\">{esc(type(exc).__name__)}: {esc(exc)}</p>")
            print(f"error: the {name} failed: {exc}")
    if result is not None:
        csv_path, html_path = write_outputs(result, out, report)
    else:
        out.mkdir(parents=True, exist_ok=True)
        html_path, csv_path = report.write(out / "report.html"), None
    print(f"wrote {html_path}" + (f" and {csv_path}" if csv_path else ""))
    return status
