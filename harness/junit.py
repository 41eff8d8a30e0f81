"""The validation's verdicts as a JUnit XML file, the format CI systems display as a test report.

One <testsuite> per case; one <testcase> per mode x judged signal, classname `<case>.<mode>`, name the
signal (`path_error`, `v_x`, `load_front_correlation`, ..., `time_not_simulated`). A failed threshold is a
<failure> whose message gives the measured value and the bound; a run that stopped early fails its
`time_not_simulated` case (always judged: the whole reference window must be simulated) and every other
judged signal of that run, with the FMU's message. Informational metrics (no threshold in the case's
thresholds.json) are not listed; their number per case is the suite's property `informational_metrics_not_listed`.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

from harness.crosscheck import atomic_write_text
from harness.metrics import SIGNAL_UNITS, Comparison, SignalMetric


def _num(v: float | None) -> str:
    return "nan" if v is None or not math.isfinite(v) else f"{v:.4g}"


def measured_text(m: SignalMetric) -> str:
    """The measured value in the terms of its threshold."""
    if m.signal.endswith("_correlation"):
        return f"r = {_num(m.correlation)}"
    unit = SIGNAL_UNITS.get(m.signal, "")
    return f"rms {_num(m.rms_error)} {unit}, max {_num(m.max_error)} {unit}".replace(" ,", ",").strip()


def failure_message(c: Comparison, m: SignalMetric) -> str:
    text = f"{c.case} {c.mode} {m.signal}: measured {measured_text(m)}; threshold {m.threshold_text or 'none'}"
    if m.signal == "time_not_simulated":
        text = f"{c.case} {c.mode}: the run stopped {_num(m.max_error)} s before the end of the reference window"
    if c.failure:
        text += f" (the run stopped early: {c.failure})"
    return text


def junit_tree(comparisons: Sequence[Comparison], elapsed: float | None = None,
               name: str = "ltcar-validation") -> ET.ElementTree:
    root = ET.Element("testsuites", name=name)
    by_case: dict[str, list[Comparison]] = {}
    for c in comparisons:
        by_case.setdefault(c.case, []).append(c)
    total = failed = 0
    for case, runs in by_case.items():
        suite = ET.SubElement(root, "testsuite", name=case)
        prop = ET.SubElement(ET.SubElement(suite, "properties"), "property", name="informational_metrics_not_listed")
        tests = failures = informational = 0
        for c in runs:
            for m in c.metrics:
                if m.passed is None:
                    informational += 1
                    continue
                tests += 1
                tc = ET.SubElement(suite, "testcase", classname=f"{c.case}.{c.mode}", name=m.signal, time="0")
                if not m.passed:
                    failures += 1
                    f = ET.SubElement(tc, "failure", type="threshold" if not c.failure else "run stopped",
                                      message=failure_message(c, m))
                    f.text = f"measured: {measured_text(m)}\nthreshold: {m.threshold_text or 'none'}" + (
                        f"\nmaximum at t = {m.max_time:g} s, station {m.max_station:g} m"
                        if m.max_time is not None and m.max_station is not None else "")
        suite.set("tests", str(tests))
        suite.set("failures", str(failures))
        suite.set("errors", "0")
        suite.set("skipped", "0")
        prop.set("value", str(informational))
        total += tests
        failed += failures
    root.set("tests", str(total))
    root.set("failures", str(failed))
    root.set("errors", "0")
    if elapsed is not None:
        root.set("time", f"{elapsed:.3f}")
    return ET.ElementTree(root)


def write_junit_xml(comparisons: Sequence[Comparison], path: str | Path, elapsed: float | None = None) -> Path:
    """Writes the file atomically (a reader sees the old file or the whole new one)."""
    tree = junit_tree(comparisons, elapsed)
    ET.indent(tree)
    text = ET.tostring(tree.getroot(), encoding="unicode", xml_declaration=False)
    atomic_write_text(path, '<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n")
    return Path(path)
