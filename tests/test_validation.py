"""CI regression of the FMU on the reference cases, and the validation pipeline on a synthetic case.

For every case in reference_data/:
  (i)  the FMU reproduces its own recorded output (ltcar_expected.csv, `python -m harness record`)
       at a relative tolerance of 1e-9: any change of the model's results fails here until it is
       re-recorded on purpose;
  (ii) the FMU stays within the case's thresholds (thresholds.json) against the reference trace.
Open loop runs for every case, closed loop for the cases up to SHORT_CASE_S long (time budget;
the closed loop costs about 0.2 ms per 10 ms step, mostly the driver).

The synthetic fixture (tests/fixtures/synthetic_sine, made by the FMU itself) checks the pipeline
end to end whether or not reference cases exist.
"""
from __future__ import annotations

import csv
import re
import shutil
from pathlib import Path

import fmu_compare as fc
import numpy as np
import pytest

from harness.cli import main
from harness.cosim import SlipMapping, communication_grid, run_open_loop
from harness.crosscheck import MODES, REFERENCE_DIR, list_cases, read_case
from harness.fmi import DEFAULT_FMU, LoadedFmu, fmu_file_hash
from harness.metrics import compare
from harness.presets import resolve_car
from harness.regression import EXPECTED_CSV, case_fingerprint, compare_with_expected, read_expected
from harness.validation import car_for, simulate_case

FIXTURES = Path(__file__).resolve().parent / "fixtures"
SYNTHETIC = "synthetic_sine"
SHORT_CASE_S = 180.0  # closed loop in CI only for cases up to this long (all current ones: ~25 s in all)
CASES = list_cases(REFERENCE_DIR)


def modes_for(case) -> tuple[str, ...]:
    return MODES if case.stop_time - case.start_time <= SHORT_CASE_S else ("open_loop",)


_RUNS: dict[tuple[str, str], object] = {}


def _run(sim, case, mode):
    key = (case.name, mode)
    if key not in _RUNS:
        _RUNS[key] = simulate_case(sim, case, mode, car_for(case))
    return _RUNS[key]


def _case_params():
    if not CASES:
        return [pytest.param(None, marks=pytest.mark.skip(reason="reference_data/ holds no case yet"))]
    return CASES


def _case_mode_params():
    if not CASES:
        return [pytest.param(None, None, marks=pytest.mark.skip(reason="reference_data/ holds no case yet"))]
    out = []
    for name in CASES:
        case = read_case(REFERENCE_DIR / name)
        out.extend(pytest.param(name, m, id=f"{name}-{m}") for m in modes_for(case))
    return out


@pytest.mark.parametrize("name", _case_params())
def test_fmu_reproduces_its_recorded_output(sim, name):
    case = read_case(REFERENCE_DIR / name)
    if not (case.directory / EXPECTED_CSV).is_file():
        pytest.fail(f"{case.directory / EXPECTED_CSV} missing: record it with `python -m harness record --case {name}`")
    table, meta = read_expected(case)
    modes = [m for m in meta.get("modes", MODES) if m in modes_for(case)]
    traces = {m: _run(sim, case, m) for m in modes}
    problems = compare_with_expected(traces, table)
    if problems:
        hint = ""
        if meta.get("case_files_sha256") and meta["case_files_sha256"] != case_fingerprint(case):
            hint = " The case's files changed since the recording (regenerated reference?)."
        elif meta.get("fmu_sha256") and meta["fmu_sha256"] != fmu_file_hash(sim.fmu.path):
            hint = " The FMU changed since the recording."
        pytest.fail(f"case {name}: the FMU's results moved.{hint} If intended, re-record with "
                    f"`python -m harness record --case {name}`:\n  " + "\n  ".join(problems[:12]))


# Where the LT-CAR FMU does not follow the Escort's and the Vanagon's MB traces within their thresholds
# (the figures and reasons: reference_data/README.md, "The three cars: validation"): exactly these signals
# fail, so a new failure and a failure that goes away both fail the test. STOPPED: the replay spins and the
# FMU refuses (a contact-point speed below v_min), so every signal fails. The BMW passes everything.
STOPPED = "stopped"
KNOWN_FAILURES: dict[tuple[str, str], frozenset[str] | str] = {
    ("chicane_050_ford_escort", "open_loop"): frozenset({"v_x"}),
    ("chicane_060_ford_escort", "open_loop"): frozenset({"v_x"}),
    ("chicane_070_ford_escort", "open_loop"): frozenset({"v_x", "v_y", "psi_dot"}),
    ("chicane_090_ford_escort", "closed_loop"): frozenset({"path_error"}),
    ("chicane_100_ford_escort", "closed_loop"): frozenset({"path_error"}),
    ("circle_r60_ford_escort", "open_loop"): frozenset({"v_y", "psi_dot"}),
    # measured along the reference's own lap since the path error follows the station (max 0.372 m > 0.3);
    # the nearest point of any lap, which the Escort's widening laps made look closer, passed
    ("circle_r60_ford_escort", "closed_loop"): frozenset({"path_error"}),
    ("dlc_080_ford_escort", "open_loop"): frozenset({"psi_dot"}),
    ("dlc_080_ford_escort", "closed_loop"): frozenset({"v_y", "psi_dot"}),
    ("handling_track_ford_escort", "open_loop"): frozenset({"v_x", "v_y", "psi_dot"}),
    ("handling_track_ford_escort", "closed_loop"): frozenset({"path_error"}),
    ("chicane_050_vw_vanagon", "open_loop"): frozenset({"v_x"}),
    ("chicane_060_vw_vanagon", "open_loop"): frozenset({"v_x"}),
    ("chicane_070_vw_vanagon", "open_loop"): frozenset({"v_x"}),
    ("chicane_080_vw_vanagon", "open_loop"): frozenset({"v_x", "v_y"}),
    ("chicane_090_vw_vanagon", "open_loop"): frozenset({"v_x", "v_y", "psi_dot"}),
    ("circle_r60_vw_vanagon", "open_loop"): frozenset({"v_x", "v_y", "psi_dot"}),
    ("handling_track_vw_vanagon", "open_loop"): frozenset({"v_x", "v_y", "psi_dot"}),
    **{(name, "open_loop"): STOPPED for name in fc.REFUSED_REPLAYS},
}


@pytest.mark.parametrize("name, mode", _case_mode_params())
def test_fmu_within_the_case_thresholds(sim, name, mode):
    case = read_case(REFERENCE_DIR / name)
    if not case.thresholds.per_mode.get(mode):
        pytest.fail(f"case {name} has no {mode} thresholds in {case.directory / 'thresholds.json'}")
    c = compare(case, _run(sim, case, mode))
    failed = {m.signal: f"{m.signal}: rms {m.rms_error:.4g}, max {m.max_error:.4g}"
              + (f", r {m.correlation:.4f}" if m.correlation is not None else "") + f" (bound {m.threshold_text})"
              for m in c.metrics if m.passed is False}
    known = KNOWN_FAILURES.get((name, mode), frozenset())
    where = f"case {name} [{mode}]" + (f" ({c.failure})" if c.failure else "")
    if known == STOPPED:
        assert c.failure and "below minimum speed" in c.failure and "time_not_simulated" in failed, where
        assert f"stopped at t = {fc.REFUSED_REPLAYS[name]:.2f} s" in c.failure, where
        return
    assert set(failed) == set(known), (f"{where}: failing signals {sorted(failed)}, known {sorted(known)}:\n  "
                                       + "\n  ".join(failed.values()))


# -- the pipeline on the synthetic case

@pytest.fixture
def synthetic(tmp_path) -> Path:
    d = tmp_path / "cases" / SYNTHETIC
    shutil.copytree(FIXTURES / SYNTHETIC, d)
    return d


def test_validate_command_on_the_synthetic_case(synthetic, tmp_path):
    out = tmp_path / "out"
    rc = main(["validate", "--reference-dir", str(synthetic.parent), "--mode", "open_loop", "--out", str(out),
               "--no-progress"])
    assert rc == 0
    with open(out / "metrics.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["case", "mode", "signal", "rms_error", "max_error", "threshold", "passed"]
    body = {r[2]: r for r in rows[1:]}
    for signal in ("path_error", "v_x", "v_y", "psi_dot", "load_front", "load_rear", "load_front_correlation"):
        row = body[signal]
        assert row[0] == SYNTHETIC and row[1] == "open_loop"
        assert row[6] == "true", row
        assert float(row[3]) <= float(row[4]) + 1e-15 or signal.endswith("_correlation")
        assert float(row[4]) <= float(row[5])
    # the FMU replays its own output: the errors are those of the master, far below the bounds
    assert float(body["path_error"][4]) < 5e-4 and float(body["v_y"][4]) < 2e-4
    html = (out / "report.html").read_text()
    # the case figures as inline SVG (line plots need no bitmap), the synthetic case has three
    assert html.count("<svg") >= 3 and html.count("</svg>") == html.count("<svg")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), "the report must not load anything"
    assert "<script" not in html
    fmu = LoadedFmu.load(DEFAULT_FMU)
    try:
        assert fmu.model_description.guid in html
    finally:
        fmu.cleanup()
    assert fmu_file_hash(DEFAULT_FMU) in html
    assert "SYNTHETIC" in html  # the case's provenance (ReadMe.md) is in the report


def test_held_inputs_fail_where_interpolated_inputs_pass(sim, synthetic):
    """The synthetic bounds are tight enough to see the input reconstruction between communication points."""
    case = read_case(synthetic)
    car = car_for(case)
    good = compare(case, run_open_loop(sim, case, car.parameters, interpolate=True))
    held = compare(case, run_open_loop(sim, case, car.parameters, interpolate=False))
    assert good.passed is True
    assert held.passed is False
    assert held.metric("path_error").max_error > 20 * good.metric("path_error").max_error


def test_record_then_regression_catches_a_model_change(synthetic, sim, tmp_path):
    rc = main(["record", "--reference-dir", str(synthetic.parent), "--mode", "open_loop", "closed_loop"])
    assert rc == 0
    case = read_case(synthetic)
    table, meta = read_expected(case)
    assert meta["modes"] == ["open_loop", "closed_loop"] and meta["car"] == case.thresholds.car
    car = car_for(case)
    traces = {m: simulate_case(sim, case, m, car) for m in MODES}
    assert compare_with_expected(traces, table) == []
    # half a kilogram more: the regression must see it
    heavier = car.with_parameters(m=car.parameters["m"] + 0.5)
    moved = {m: simulate_case(sim, case, m, heavier) for m in MODES}
    problems = compare_with_expected(moved, table)
    assert any(p.startswith("open_loop.v_x") for p in problems), problems
    assert any(p.startswith("closed_loop.delta") for p in problems), problems


def test_report_identity_and_failed_run(sim, synthetic):
    """A run the FMU refuses (here: v_min above a speed the car passes through) is reported and never passes."""
    case = read_case(synthetic)
    car = car_for(case).with_parameters(v_min=19.0)
    trace = run_open_loop(sim, case, car.parameters)
    assert trace.failure and "v_min" in trace.failure
    c = compare(case, trace)
    assert 0.5 < c.metric("time_not_simulated").max_error < 6.0
    assert c.passed is False


@pytest.mark.parametrize("a_dem", [1.0, -3.0])
def test_slip_mapping_delivers_the_demanded_acceleration(sim, a_dem):
    """The acceleration -> slip mapping, through the FMU on a straight: the measured a_x follows a_dem
    (linearised tire: a few per cent at these slips); traction on the driven axle only."""
    car = resolve_car("sports")
    mapping = SlipMapping.from_parameters(car.parameters, car.driven_axle, kappa_limit=0.1)

    class Constant:
        rates = None

        def reset(self, t0, outputs):
            pass

        def __call__(self, t, outputs):
            kf, kr = mapping(a_dem, outputs["load_front"], outputs["load_rear"])
            return 0.0, kf, kr

    t = communication_grid(0.0, 1.0)
    trace = sim.closed_loop(t, [0, 0, 0, 25.0, 0, 0], Constant(), car.parameters)
    assert trace.failure is None
    a_x = trace["a_x"][10:]
    assert np.all(np.abs(a_x - a_dem) < 0.05 * abs(a_dem)), (a_x.min(), a_x.max())
    if a_dem > 0:
        assert np.all(trace.inputs[:, 1] == 0.0) and np.all(trace.inputs[:, 2] > 0)
    else:
        assert np.all(trace.inputs[:, 1] < 0) and np.all(trace.inputs[:, 2] < 0)
    # the ABS-like limit
    kf, kr = mapping(-50.0, 5000.0, 5000.0)
    assert kf == -0.1 and kr == -0.1


def test_a_run_the_fmu_refuses_to_start_is_reported(synthetic, tmp_path):
    """v_min above the starting speed: the FMU refuses to initialize; validate reports it and fails."""
    import json
    car = resolve_car("adams")
    params = tmp_path / "slow_car.json"
    params.write_text(json.dumps({"driven_axle": car.driven_axle, "parameters": {**car.parameters, "v_min": 50.0}}))
    out = tmp_path / "out"
    rc = main(["validate", "--reference-dir", str(synthetic.parent), "--car", str(params), "--out", str(out),
               "--no-progress"])
    assert rc == 1
    rows = list(csv.DictReader(open(out / "metrics.csv", newline="")))
    tns = [r for r in rows if r["signal"] == "time_not_simulated"]
    assert [r["passed"] for r in tns] == ["false", "false"] and float(tns[0]["max_error"]) == pytest.approx(6.0)
    assert "v_min" in (out / "report.html").read_text()


@pytest.mark.skipif("dlc_080" not in CASES, reason="needs the dlc_080 reference case")
def test_closed_loop_refuses_a_case_its_manoeuvre_no_longer_matches(tmp_path):
    """A reference whose start speed is not the manoeuvre's profile speed (the manoeuvre changed after
    the case was generated) is refused, naming the file, column and row."""
    from harness.cosim import controller_for_case
    from harness.crosscheck import CrossCheckError
    d = tmp_path / "dlc_080"
    shutil.copytree(REFERENCE_DIR / "dlc_080", d)
    ref = d / "dlc_080_ref.csv"
    lines = ref.read_text().splitlines()
    header = [h.strip('"') for h in lines[0].split(",")]
    k = header.index("v_x")
    cells = lines[1].split(",")
    cells[k] = repr(float(cells[k]) * 1.1)
    lines[1] = ",".join(cells)
    ref.write_text("\n".join(lines) + "\n")
    case = read_case(d)
    with pytest.raises(CrossCheckError) as e:
        controller_for_case(case, car_for(case))
    msg = str(e.value)
    assert str(ref) in msg and "column 'v_x'" in msg and "row 2" in msg and "regenerate" in msg


def test_a_case_of_no_known_manoeuvre_is_driven_along_its_own_smoothed_trajectory(tmp_path, sim):
    """dlc_080 under another name (as an imported trace would be): the closed loop follows the reference car's
    own trajectory (smoothed; the raw samples' curvature made the driver weave: path rms 1.67 m, max 2.98 m)
    with the driver gains of its provenance, and stays within the path bound."""
    src = REFERENCE_DIR / "dlc_080"
    d = tmp_path / "my_dlc"
    d.mkdir()
    for f in src.iterdir():
        shutil.copy(f, d / f.name.replace("dlc_080", "my_dlc"))
    case = read_case(d)
    c = compare(case, _run(sim, case, "closed_loop"))
    path = c.metric("path_error")
    assert path.max_error < 0.3 and path.rms_error < 0.15, (path.rms_error, path.max_error)


def test_record_keeps_each_cases_recorded_modes(tmp_path):
    """`record` without --mode re-records each case in the modes it was recorded in: a case whose open loop
    stops early (the Escort's chicane_080 spins) stays closed loop only, and the result is the committed
    file; asking for the mode that stops says how to leave it out."""
    import json

    from harness.regression import record_cases
    name = "chicane_080_ford_escort"
    shutil.copytree(REFERENCE_DIR / name, tmp_path / name)
    (written,) = record_cases(reference_dir=tmp_path)
    assert json.loads((tmp_path / name / "ltcar_expected.json").read_text())["modes"] == ["closed_loop"]
    assert written.read_bytes() == (REFERENCE_DIR / name / EXPECTED_CSV).read_bytes()
    with pytest.raises(RuntimeError, match="leave that mode out with --mode closed_loop"):
        record_cases(reference_dir=tmp_path, modes=MODES)
