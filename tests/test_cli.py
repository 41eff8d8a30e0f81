"""The command line itself: light parsing, complete help texts, `simulate`'s outputs, `--junit-xml`.
(Startup time is measured in benchmarks/bench_cli_startup.py, not here.)"""
from __future__ import annotations

import argparse
import csv
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from harness.cli import build_parser, main

REPO_ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
SYNTHETIC = "synthetic_sine"
HEAVY = ("numpy", "pandas", "matplotlib", "scipy", "fmpy", "tqdm")


def test_parsing_imports_no_heavy_module():
    code = ("import sys, harness.cli as c; p = c.build_parser(); p.parse_args(['validate', '--out', 'x']); "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, check=True)
    assert p.stdout.strip() == "", f"imported while parsing: {p.stdout}"


def test_library_constants_repeated_in_the_commands_agree():
    from harness import cosim, crosscheck, manifold, manoeuvres, tire_fit
    from harness.commands import common, fit_tires, reference, simulate
    from harness.commands import manifold as manifold_cmd
    from harness.fmi import INPUT_NAMES, STATE_NAMES
    assert common.DEFAULT_STEP == cosim.DEFAULT_STEP and common.MODES == crosscheck.MODES
    assert manifold_cmd.SPECIAL_SWEEP_KEYS == manifold.SPECIAL_SWEEP_KEYS
    assert fit_tires.FITTED_DIR == tire_fit.FITTED_DIR and fit_tires.PRESET_NAME == tire_fit.PRESET_NAME
    assert reference.CASE_NAMES == manoeuvres.CASE_NAMES and reference.REFERENCE_DIR == crosscheck.REFERENCE_DIR
    assert simulate.INPUTS == INPUT_NAMES and simulate.STATES == STATE_NAMES
    from harness.simulation import DEFAULT_OUTPUTS
    assert simulate.DEFAULT_OUTPUTS == DEFAULT_OUTPUTS
    from harness.calibration.problem import DEFAULT_SIGNALS
    from harness.commands import calibrate
    assert calibrate.DEFAULT_SIGNALS == DEFAULT_SIGNALS


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_argument_has_help_and_every_default_is_shown():
    for name, sub in _subparsers(build_parser()).items():
        formatter = sub._get_formatter()
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name}: {action.dest} has no help text"
            if action.default in (None, False, [], argparse.SUPPRESS) or not action.option_strings:
                continue
            text = formatter._get_help_string(action) % {"default": action.default}
            assert "default" in text, (name, action.dest)
            first = action.default[0] if isinstance(action.default, list) else action.default
            if isinstance(first, (int, float)):
                numbers = [float(t) for t in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", text)]
                assert float(first) in numbers, (name, action.dest, first, text)
            else:   # an absolute default inside the repository may be shown relative to it
                rel = Path(first).relative_to(REPO_ROOT).as_posix() if Path(first).is_absolute() else str(first)
                assert str(first) in text or rel in text, (name, action.dest, first, text)


def test_demo_help_describes_every_part():
    text = _subparsers(build_parser())["demo"].format_help()
    for part in ("validation", "equilibrium manifold", "chicane exploration", "circuit exploration", "PRONTO",
                 "--junit-xml", "exit codes"):
        assert part in text, part


def test_validate_help_documents_the_exit_codes():
    text = _subparsers(build_parser())["validate"].format_help()
    assert "0    success" in text and "1    a result failed" in text and "2    bad input" in text


def test_simulate_writes_the_trajectory_with_units(tmp_path, capsys):
    out = tmp_path / "run.csv"
    rc = main(["simulate", "--delta", "0.03", "--kappa-rear", "0.01", "--stop", "2", "--step", "0.01",
               "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0
    rows = list(csv.reader(open(out)))
    assert rows[0] == ["time [s]", "x [m]", "y [m]", "psi [rad]", "v_x [m/s]", "v_y [m/s]", "psi_dot [rad/s]",
                       "load_front [N]", "load_rear [N]", "delta [rad]", "kappa_front [1]", "kappa_rear [1]"]
    data = np.array(rows[1:], dtype=float)
    assert len(data) == 201 and data[-1, 0] == 2.0
    assert np.all(data[:, 9] == 0.03) and np.all(data[:, 11] == 0.01)
    assert data[-1, 2] > 0.5 and data[-1, 6] > 0.05          # a right turn: y and psi_dot grow
    # the table: names, units, 6 rows from t = 0 to the stop time
    lines = printed.splitlines()
    assert lines[0].split() == ["time", "x", "y", "psi", "v_x", "v_y", "psi_dot", "load_front", "load_rear"]
    assert lines[1].split()[:5] == ["[s]", "[m]", "[m]", "[rad]", "[m/s]"]
    assert [float(line.split()[0]) for line in lines[2:8]] == [0.0, 0.4, 0.8, 1.2, 1.6, 2.0]
    assert float(lines[7].split()[1]) == pytest.approx(data[-1, 1], rel=1e-4)


def test_simulate_takes_inputs_from_a_csv(tmp_path, capsys):
    table = tmp_path / "inputs.csv"
    table.write_text('"time","delta [rad]"\n0,0\n0.5,0.05\n1.05,0.05\n')
    out = tmp_path / "run.csv"
    rc = main(["simulate", "--inputs", str(table), "--stop", "1", "--step", "0.1", "--kappa-front", "0.005",
               "--outputs", "v_y", "a_y", "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader(open(out)))
    assert list(rows[0]) == ["time [s]", "v_y [m/s]", "a_y [m/s2]", "delta [rad]", "kappa_front [1]", "kappa_rear [1]"]
    delta = np.array([float(r["delta [rad]"]) for r in rows])
    assert delta == pytest.approx(np.interp(np.arange(11) * 0.1, [0, 0.5, 1.05], [0, 0.05, 0.05]), abs=1e-15)
    assert all(float(r["kappa_front [1]"]) == 0.005 for r in rows)
    assert "a_y" in capsys.readouterr().out


def test_simulate_reports_an_fmu_that_stops(tmp_path, capsys):
    """Full brake on both axles from 3 m/s: the car slows below v_min, the FMU refuses the step; simulate
    writes what was simulated and exits 1 with the FMU's reason."""
    out = tmp_path / "run.csv"
    rc = main(["simulate", "--speed", "3", "--delta", "0", "--kappa-front", "-0.2", "--kappa-rear", "-0.2",
               "--stop", "5", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("error: ") and "stopped at t" in err
    rows = list(csv.reader(open(out)))
    assert 2 < len(rows) < 501


# -- JUnit XML

@pytest.fixture
def synthetic(tmp_path) -> Path:
    d = tmp_path / "cases" / SYNTHETIC
    shutil.copytree(FIXTURES / SYNTHETIC, d)
    return d


def _validate(synthetic: Path, out: Path, *extra: str) -> int:
    return main(["validate", "--reference-dir", str(synthetic.parent), "--out", str(out), "--no-progress",
                 "--junit-xml", str(out / "junit.xml"), *extra])


def _judged_rows(out: Path) -> list[dict[str, str]]:
    return [r for r in csv.DictReader(open(out / "metrics.csv")) if r["passed"] != ""]


def test_junit_xml_lists_every_judged_metric(synthetic, tmp_path):
    out = tmp_path / "out"
    assert _validate(synthetic, out) == 0
    root = ET.parse(out / "junit.xml").getroot()
    cases = root.findall("./testsuite/testcase")
    judged = _judged_rows(out)
    assert len(cases) == len(judged) == int(root.get("tests"))
    assert {(c.get("classname"), c.get("name")) for c in cases} == {(f"{r['case']}.{r['mode']}", r["signal"])
                                                                      for r in judged}
    failed = {(f"{r['case']}.{r['mode']}", r["signal"]) for r in judged if r["passed"] == "false"}
    assert {(c.get("classname"), c.get("name")) for c in cases if c.find("failure") is not None} == failed
    assert int(root.get("failures")) == len(failed)
    informational = sum(1 for r in csv.DictReader(open(out / "metrics.csv")) if r["passed"] == "")
    props = root.findall("./testsuite/properties/property[@name='informational_metrics_not_listed']")
    assert sum(int(p.get("value")) for p in props) == informational


def test_junit_xml_failure_carries_value_and_threshold(synthetic, tmp_path):
    import json
    th = json.loads((synthetic / "thresholds.json").read_text())
    th["open_loop"]["v_y"] = 1e-9   # far below what the master reaches: must fail
    (synthetic / "thresholds.json").write_text(json.dumps(th))
    out = tmp_path / "out"
    assert _validate(synthetic, out, "--mode", "open_loop") == 1
    root = ET.parse(out / "junit.xml").getroot()
    (case,) = [c for c in root.iter("testcase") if c.get("classname") == f"{SYNTHETIC}.open_loop"
               and c.get("name") == "v_y"]
    failure = case.find("failure")
    row = next(r for r in _judged_rows(out) if r["mode"] == "open_loop" and r["signal"] == "v_y")
    assert failure is not None and "threshold rms <= 1e-09, max <= 1e-09" in failure.get("message")
    assert f"max {float(row['max_error']):.4g} m/s" in failure.get("message")
    others = [c for c in root.iter("testcase") if c.get("name") != "v_y"]
    assert others and all(c.find("failure") is None for c in others)


def test_junit_xml_a_run_that_stopped_early_fails(synthetic, tmp_path):
    import json

    from harness.presets import resolve_car
    car = resolve_car("adams")
    params = tmp_path / "slow_car.json"
    params.write_text(json.dumps({"driven_axle": car.driven_axle, "parameters": {**car.parameters, "v_min": 50.0}}))
    out = tmp_path / "out"
    assert _validate(synthetic, out, "--car", str(params)) == 1
    root = ET.parse(out / "junit.xml").getroot()
    stopped = [c for c in root.iter("testcase") if c.get("name") == "time_not_simulated"]
    assert len(stopped) == 2 and all(c.find("failure") is not None for c in stopped)
    assert all("v_min" in c.find("failure").get("message") for c in stopped)


def test_car_help_texts_name_every_preset():
    from harness.cli import build_parser
    from harness.presets import preset_names
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command" or a.__class__.__name__ == "_SubParsersAction")
    for command in ("simulate", "manifold"):
        text = sub.choices[command].format_help().replace("\n", " ")
        text = " ".join(text.split())
        for name in preset_names():
            assert name in text, (command, name)
