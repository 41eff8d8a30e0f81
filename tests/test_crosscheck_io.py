"""Bad input to the cross-check reader and the validation command: every error names the file, the
column and the row; nothing already written is lost or half-written."""
from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness import report as report_mod
from harness.cli import main
from harness.crosscheck import (
    REF_COLUMNS,
    CrossCheckError,
    VariableMismatchError,
    check_fmu_variables,
    read_case,
    read_options,
    read_table,
    read_thresholds,
)
from harness.fmi import DEFAULT_FMU, LoadedFmu
from harness.metrics import lateral_offset_from_path
from harness.report import Report

FIXTURES = Path(__file__).resolve().parent / "fixtures"
CASE = "synthetic_sine"


@pytest.fixture
def case_dir(tmp_path) -> Path:
    d = tmp_path / CASE
    shutil.copytree(FIXTURES / CASE, d)
    return d


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _write(path: Path, lines: list[str]) -> None:
    path.write_text("\n".join(lines) + "\n")


def _col(path: Path, name: str) -> int:
    return [h.strip('"') for h in _lines(path)[0].split(",")].index(name)


def _set_cell(path: Path, line_no: int, column: str, value: str) -> None:
    lines = _lines(path)
    cells = lines[line_no - 1].split(",")
    cells[_col(path, column)] = value
    lines[line_no - 1] = ",".join(cells)
    _write(path, lines)


def _expect(exc_info, file: Path, column: str | None, row: int | None, *words: str) -> None:
    msg = str(exc_info.value)
    assert str(file) in msg, msg
    if column is not None:
        label = "key" if str(file).endswith(".json") else "column"   # a JSON file's place is a key
        assert f"{label} '{column}'" in msg, msg
        assert exc_info.value.column == column
    if row is not None:
        assert f"row {row}" in msg, msg
        assert exc_info.value.row == row
    for w in words:
        assert w in msg, msg


def test_the_fixture_reads_clean(case_dir):
    case = read_case(case_dir)
    assert case.name == CASE
    assert list(case.reference.columns) == list(REF_COLUMNS)
    assert case.options == {"StartTime": 0.0, "StopTime": 6.0, "StepSize": 0.02, "RelTol": 1e-9}
    assert np.all(np.diff(case.reference.time) > 0)
    assert case.initial_state()[3] == pytest.approx(20.0)


def test_missing_column(case_dir):
    ref = case_dir / f"{CASE}_ref.csv"
    k = _col(ref, "v_y")
    _write(ref, [",".join(c for i, c in enumerate(line.split(",")) if i != k) for line in _lines(ref)])
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, ref, "v_y", 1, "missing column")


def test_wrong_column_name(case_dir):
    inp = case_dir / f"{CASE}_in.csv"
    lines = _lines(inp)
    lines[0] = lines[0].replace('"kappa_rear"', '"kappa_r"')
    _write(inp, lines)
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, inp, "kappa_rear", 1, "missing column")
    lines = _lines(inp)
    lines[0] += ',"steering_wheel"'
    lines[1:] = [line + ",0" for line in lines[1:]]
    lines[0] = lines[0].replace('"kappa_r"', '"kappa_rear"')
    _write(inp, lines)
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, inp, "steering_wheel", 1, "unknown column")


@pytest.mark.parametrize("header, ok", [("v_x [km/h]", False), ("v_x [m/s]", True), ("v_x[mph]", False)])
def test_units_in_the_header(case_dir, header, ok):
    ref = case_dir / f"{CASE}_ref.csv"
    lines = _lines(ref)
    lines[0] = lines[0].replace('"v_x"', f'"{header}"')
    _write(ref, lines)
    if ok:
        assert read_case(case_dir).reference["v_x"][0] == pytest.approx(20.0)
        return
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, ref, "v_x", 1, "expected [m/s]", header.split("[")[1].rstrip("]"))


def test_nan(case_dir):
    ref = case_dir / f"{CASE}_ref.csv"
    _set_cell(ref, 17, "load_rear", "NaN")
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, ref, "load_rear", 17, "not finite")


def test_not_a_number_and_short_row(case_dir):
    inp = case_dir / f"{CASE}_in.csv"
    _set_cell(inp, 40, "delta", "0.01rad")
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, inp, "delta", 40, "not a number")
    lines = _lines(inp)
    lines[41] = ",".join(lines[41].split(",")[:2])
    lines[39] = lines[38]  # repair row 40 with a copy of 39's values but its own time
    cells = lines[39].split(",")
    cells[0] = "0.38"
    lines[39] = ",".join(cells)
    _write(inp, lines)
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, inp, None, 42, "2 values where the header has 4")


def test_non_monotonic_and_repeated_time(case_dir):
    ref = case_dir / f"{CASE}_ref.csv"
    original = _lines(ref)
    lines = list(original)
    lines[50], lines[51] = lines[51], lines[50]  # rows 51 and 52 swapped
    _write(ref, lines)
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, ref, "time", 52, "goes back")
    lines = list(original)
    lines[30] = lines[29]  # row 31 repeats row 30's time
    _write(ref, lines)
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, ref, "time", 31, "repeats")


def test_time_not_first_and_window(case_dir):
    inp = case_dir / f"{CASE}_in.csv"
    lines = [",".join(reversed(line.split(","))) for line in _lines(inp)]
    _write(inp, lines)
    with pytest.raises(CrossCheckError) as e:
        read_table(inp, ["time", "delta", "kappa_front", "kappa_rear"])
    _expect(e, inp, "kappa_rear", 1, "first column must be 'time'")
    shutil.copy(FIXTURES / CASE / f"{CASE}_in.csv", inp)
    _write(inp, _lines(inp)[:200])  # its last row (200) is at 1.98 s, the case runs to 6 s
    with pytest.raises(CrossCheckError) as e:
        read_case(case_dir)
    _expect(e, inp, "time", 200, "asks for [0.0, 6.0]")


def test_options_and_thresholds(case_dir):
    opt = case_dir / f"{CASE}_ref.opt"
    opt.write_text("StartTime, 0\nStopTime, six\nStepSize, 0.02\nRelTol, 1e-6\n")
    with pytest.raises(CrossCheckError) as e:
        read_options(opt)
    _expect(e, opt, "StopTime", 2, "not a number")
    opt.write_text("StartTime, 0\nStopTime, 6\nStepSize, 0.02\n")
    with pytest.raises(CrossCheckError) as e:
        read_options(opt)
    _expect(e, opt, "RelTol", None, "missing option")
    th = case_dir / "thresholds.json"
    th.write_text(json.dumps({"open_loop": {"v_x": -1}}))
    with pytest.raises(CrossCheckError) as e:
        read_thresholds(th)
    _expect(e, th, "v_x", None, "non-negative")
    th.write_text(json.dumps({"openloop": {"v_x": 1}}))
    with pytest.raises(CrossCheckError) as e:
        read_thresholds(th)
    _expect(e, th, "openloop", None, "unknown mode")
    th.write_text(json.dumps({"open_loop": {"v_yy": {"rms": 0.01, "max": 0.02}}}))
    with pytest.raises(CrossCheckError) as e:   # a misspelt signal would leave the case silently unjudged
        read_thresholds(th)
    _expect(e, th, "v_yy", None, "unknown signal 'v_yy' (did you mean 'v_y'?)")


def test_judged_signals_are_the_metrics():
    from harness.crosscheck import JUDGED_SIGNALS
    from harness.metrics import SIGNAL_ORDER
    assert sorted(JUDGED_SIGNALS) == sorted(SIGNAL_ORDER)


def _fmu_with_renamed_variable(tmp_path: Path, old: str, new: str) -> Path:
    src = Path(DEFAULT_FMU)
    dst = tmp_path / "renamed.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(f'name="{old}"'.encode(), f'name="{new}"'.encode())
            zout.writestr(item, data)
    return dst


def test_fmu_variable_mismatch_names_the_variables(tmp_path, case_dir):
    bad = _fmu_with_renamed_variable(tmp_path, "load_front", "normal_load_front")
    fmu = LoadedFmu.load(bad)
    try:
        with pytest.raises(VariableMismatchError) as e:
            check_fmu_variables(fmu, read_case(case_dir))
        assert "load_front" in str(e.value) and str(bad) in str(e.value)
    finally:
        fmu.cleanup()
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("previous report")
    rc = main(["validate", "--fmu", str(bad), "--reference-dir", str(case_dir.parent), "--out", str(out),
               "--no-progress", "--mode", "open_loop"])
    assert rc == 2
    assert (out / "report.html").read_text() == "previous report"
    assert not (out / "metrics.csv").exists()


def test_validate_refuses_bad_case_and_keeps_previous_outputs(tmp_path, case_dir, capsys):
    _set_cell(case_dir / f"{CASE}_ref.csv", 9, "psi_dot", "nan")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("old report")
    (out / "metrics.csv").write_text("old metrics")
    rc = main(["validate", "--reference-dir", str(case_dir.parent), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"{CASE}_ref.csv" in err and "column 'psi_dot'" in err and "row 9" in err
    assert (out / "report.html").read_text() == "old report"
    assert (out / "metrics.csv").read_text() == "old metrics"


def test_report_write_is_atomic(tmp_path, monkeypatch):
    target = tmp_path / "report.html"
    target.write_text("the old report")
    rep = Report("t")
    rep.add_section("a", "<p>x</p>")

    real_replace = report_mod.atomic_write_text.__globals__["os"].replace

    def failing_replace(src, dst):
        raise OSError("simulated failure at rename")
    monkeypatch.setattr(report_mod.atomic_write_text.__globals__["os"], "replace", failing_replace)
    with pytest.raises(OSError):
        rep.write(target)
    monkeypatch.setattr(report_mod.atomic_write_text.__globals__["os"], "replace", real_replace)
    assert target.read_text() == "the old report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]  # no temporary file left
    rep.write(target)
    assert target.read_text().startswith("<!DOCTYPE html>")


def test_lateral_offset_sign_and_size():
    # a path heading north (x), points to the east (y > 0) are on its right
    px, py = np.linspace(0, 100, 11), np.zeros(11)
    e = lateral_offset_from_path(px, py, np.array([5.0, 50.0, 95.0, 50.0]), np.array([0.3, -1.2, 0.0, 2.0]))
    assert e == pytest.approx([0.3, -1.2, 0.0, 2.0])
    # a right-hand arc of radius 50 starting north (centre (0, 50)): points outside it are on its left
    th = np.linspace(0, np.pi, 400)
    cx, cy = 50 * np.sin(th), 50 - 50 * np.cos(th)
    e = lateral_offset_from_path(cx, cy, 51.0 * np.sin([0.5, 1.5]), 50 - 51.0 * np.cos([0.5, 1.5]))
    assert e == pytest.approx([-1.0, -1.0], abs=2e-3)
