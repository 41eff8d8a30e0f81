"""Every bad input to the command line ends with one line `error: ...` naming the problem and exit code 2,
without a traceback unless --debug (harness/cli.py).

Most cases call harness.cli.main in-process (fast); a few run `python -m harness` as a subprocess to see
exactly what a user sees (stderr, exit code, no traceback).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from harness.cli import main
from harness.fmi import default_fmu_path

REPO_ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
SYNTHETIC = "synthetic_sine"


def run_main(capsys, *argv: str) -> tuple[int, str]:
    """main(argv), with argparse's SystemExit turned into its code; returns (code, stderr)."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    return code, err


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("co-simulat")]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


@pytest.fixture
def synthetic(tmp_path) -> Path:
    d = tmp_path / "cases" / SYNTHETIC
    shutil.copytree(FIXTURES / SYNTHETIC, d)
    return d


@pytest.fixture(scope="module")
def bad_fmus(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bad_fmus")
    (d / "empty.fmu").write_bytes(b"")
    (d / "text.fmu").write_text("this is not an FMU\n")
    with zipfile.ZipFile(d / "no_description.fmu", "w") as z:
        z.writestr("binaries/linux64/readme.txt", "no modelDescription.xml here")
    (d / "folder.fmu").mkdir()
    # an FMU of another model: the LT-CAR binary with its states renamed in the model description
    with zipfile.ZipFile(default_fmu_path()) as src, zipfile.ZipFile(d / "other_model.fmu", "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb'name="(x|y|psi|v_x|v_y|psi_dot)"', rb'name="q_\1"', data)
            dst.writestr(item, data)
    return {"empty": d / "empty.fmu", "text": d / "text.fmu", "no_description": d / "no_description.fmu",
            "folder": d / "folder.fmu", "other_model": d / "other_model.fmu"}


FMU_MESSAGES = {"empty": "not an FMU", "text": "not an FMU", "no_description": "no modelDescription.xml",
                "folder": "is a directory", "other_model": "q_x"}


@pytest.mark.parametrize("kind", list(FMU_MESSAGES))
def test_simulate_refuses_a_bad_fmu(capsys, bad_fmus, kind):
    code, err = run_main(capsys, "simulate", "--fmu", str(bad_fmus[kind]))
    assert_one_line_error(code, err, str(bad_fmus[kind]), FMU_MESSAGES[kind])


@pytest.mark.parametrize("kind", ["no_description", "text", "folder", "other_model"])
def test_validate_refuses_a_bad_fmu(capsys, bad_fmus, synthetic, tmp_path, kind):
    code, err = run_main(capsys, "validate", "--fmu", str(bad_fmus[kind]), "--reference-dir", str(synthetic.parent),
                         "--out", str(tmp_path / "out"), "--no-progress")
    assert_one_line_error(code, err, str(bad_fmus[kind]))
    if kind == "other_model":
        assert "x" in err and "variable" in err


def test_manifold_refuses_an_fmu_without_model_description(capsys, bad_fmus, tmp_path):
    code, err = run_main(capsys, "manifold", "--fmu", str(bad_fmus["no_description"]), "--car", "sports",
                         "--speeds", "20", "--out", str(tmp_path / "m"), "--quiet", "--no-plots", "--workers", "1",
                         "--lt2-speed", "--sensitivity-b")
    assert_one_line_error(code, err, "no modelDescription.xml")


@pytest.mark.parametrize("option,value,message", [
    ("--step", "0", "must be positive"), ("--step", "-0.01", "must be positive"),
    ("--step", "inf", "must be a finite number"), ("--step", "nan", "must be a finite number"),
    ("--step", "ten", "is not a number"),
    ("--stop", "0", "must be positive"), ("--stop", "-1", "must be positive"),
    ("--stop", "inf", "must be a finite number"), ("--stop", "nan", "must be a finite number"),
    ("--speed", "0", "must be positive"), ("--delta", "nan", "must be a finite number"),
])
def test_simulate_refuses_bad_numbers(capsys, option, value, message):
    code, err = run_main(capsys, "simulate", option, value)
    assert_one_line_error(code, err, f"argument {option}", message)


def test_simulate_refuses_too_many_steps(capsys):
    code, err = run_main(capsys, "simulate", "--stop", "1e6", "--step", "1e-4")
    assert_one_line_error(code, err, "communication steps", "at most")


def test_validate_refuses_a_zero_step(capsys, synthetic, tmp_path):
    code, err = run_main(capsys, "validate", "--step", "0", "--reference-dir", str(synthetic.parent),
                         "--out", str(tmp_path / "out"))
    assert_one_line_error(code, err, "argument --step", "must be positive")


def test_unwritable_out_a_file_in_its_place(capsys, synthetic, tmp_path):
    blocker = tmp_path / "taken"
    blocker.write_text("a file, not a folder")
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(blocker))
    assert_one_line_error(code, err, f"--out {blocker}", "is a file, not a folder")
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(blocker / "sub"))
    assert_one_line_error(code, err, "--out", "is a file, not a folder")
    code, err = run_main(capsys, "simulate", "--out", str(blocker / "run.csv"))
    assert_one_line_error(code, err, "--out", "is a file, not a folder")
    code, err = run_main(capsys, "simulate", "--out", str(tmp_path))
    assert_one_line_error(code, err, "--out", "is a folder, not a file")
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(tmp_path / "o"),
                         "--junit-xml", str(tmp_path))
    assert_one_line_error(code, err, "--junit-xml", "is a folder, not a file")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_out_a_read_only_folder(capsys, synthetic, tmp_path):
    ro = tmp_path / "read_only"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(ro))
        assert_one_line_error(code, err, f"--out {ro}", "cannot write")
    finally:
        ro.chmod(0o755)


def test_unknown_case(capsys, synthetic, tmp_path):
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--case", "no_such_case",
                         "--out", str(tmp_path / "out"))
    assert_one_line_error(code, err, "unknown case(s) no_such_case", SYNTHETIC)


SPORTS = {"m": 1480.0, "a": 1.421, "b": 1.029, "h": 0.42, "I_zz": 1950.0, "I_xz": -50.0, "g": 9.81}


@pytest.mark.parametrize("content,message", [
    ("{not json", "not valid JSON"),
    (json.dumps({"parameters": {"m": 1200.0}}), "missing field(s) a, b"),
    (json.dumps({"driven_axle": "rear", "parameters": {**SPORTS, "m": "heavy"}}), "'m'"),
    (json.dumps({"driven_axle": "rear", "parameters": {**SPORTS, "mass_typo": 1200.0}}),
     "unknown parameter 'mass_typo'"),
])
def test_bad_car_file(capsys, synthetic, tmp_path, content, message):
    """Refused before any run, with the file named (not as failed runs of every case)."""
    car = tmp_path / "car.json"
    car.write_text(content)
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--car", str(car),
                         "--out", str(tmp_path / "out"), "--no-progress")
    assert_one_line_error(code, err, message)


def test_unknown_car_preset(capsys):
    code, err = run_main(capsys, "simulate", "--car", "lorry")
    assert_one_line_error(code, err, "unknown car 'lorry'")


@pytest.mark.parametrize("csv_text,message", [
    ('"time","steer"\n0,0\n10,0\n', "steer"),
    ('"time","delta"\n0,0\n1,x\n', "'x' is not a number"),
    ('"time","delta [deg]"\n0,0\n10,1\n', "[deg]"),
    ('"time","delta"\n0,0\n2,0.01\n', "time covers [0, 2] s"),
    ('"time","kappa_rear"\n0,0\n10,0.01\n', None),   # the CSV's column and a constant for it
])
def test_simulate_refuses_a_bad_input_csv(capsys, tmp_path, csv_text, message):
    table = tmp_path / "inputs.csv"
    table.write_text(csv_text)
    extra = ["--kappa-rear", "0.02"] if message is None else []
    code, err = run_main(capsys, "simulate", "--inputs", str(table), *extra)
    assert_one_line_error(code, err, str(table), message or "kappa_rear")


def test_unknown_output_name(capsys):
    code, err = run_main(capsys, "simulate", "--outputs", "v_x", "yaw_rate")
    assert_one_line_error(code, err, "'yaw_rate'", "psi_dot")


def test_interrupt_exits_130(capsys, monkeypatch):
    import harness.commands.simulate as simulate

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(simulate, "run", interrupted)
    code, err = run_main(capsys, "simulate")
    assert code == 130 and err.strip() == "interrupted"


def test_internal_error_is_named_as_such(capsys, monkeypatch):
    import harness.commands.simulate as simulate

    def broken(args):
        return {}["missing"]
    monkeypatch.setattr(simulate, "run", broken)
    code, err = run_main(capsys, "simulate")
    assert code == 3 and err.startswith("internal error: KeyError") and "--debug" in err


def _harness(*argv: str, cwd: Path = REPO_ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "LTCAR_FMU": str(default_fmu_path().resolve())}
    return subprocess.run([sys.executable, "-m", "harness", *argv], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def test_a_user_sees_one_line_and_exit_code_2(bad_fmus):
    p = _harness("simulate", "--fmu", str(bad_fmus["no_description"]))
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr == f"error: {bad_fmus['no_description']}: not an FMU: the archive has no modelDescription.xml\n"
    p = _harness("simulate", "--step", "0")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--step" in p.stderr


def test_debug_shows_the_traceback(bad_fmus):
    p = _harness("--debug", "simulate", "--fmu", str(bad_fmus["text"]))
    assert p.returncode != 0 and "Traceback (most recent call last)" in p.stderr and "FmuFileError" in p.stderr
    p = _harness("simulate", "--fmu", str(bad_fmus["text"]), "--debug")   # also after the command
    assert "Traceback (most recent call last)" in p.stderr


def test_a_reader_closing_the_output_early_does_not_cost_the_results(tmp_path):
    """`python -m harness simulate ... | head -c 1`: the rest of the output is dropped, the run goes on and
    writes its file, and no traceback appears."""
    out = tmp_path / "trajectory.csv"
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "harness", "simulate", "--stop", "3", "--rows", "200",
                             "--out", str(out)], cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    assert proc.stdout.read(1)       # the first byte, then the reader goes away
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert out.exists() and len(out.read_text().splitlines()) > 100


@pytest.mark.parametrize("option,value", [("--kappa-rear", "1.5"), ("--kappa-front", "-1.2")])
def test_simulate_names_an_input_outside_its_range(capsys, option, value):
    """The harness's own range check of a start value reaches the user (not 'the FMU logged no message')."""
    code, err = run_main(capsys, "simulate", option, value, "--stop", "1")
    name = option[2:].replace("-", "_")
    assert_one_line_error(code, err, f"start value {name} = {float(value)!r} is outside its range [-1, 1]")


def test_validate_refuses_a_case_that_names_no_car(capsys, synthetic, tmp_path):
    """A user's case without a 'car' is not run with some default car: --car is asked for."""
    th = synthetic / "thresholds.json"
    data = json.loads(th.read_text())
    del data["car"]
    th.write_text(json.dumps(data))
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(tmp_path / "o"),
                         "--no-progress")
    assert_one_line_error(code, err, f"case {SYNTHETIC} names no car", "--car")
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(tmp_path / "o"),
                         "--no-progress", "--car", "adams")
    assert code == 0, err


def test_validate_refuses_a_step_longer_than_the_case(capsys, synthetic, tmp_path):
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(tmp_path / "o"),
                         "--step", "100", "--no-progress")
    assert_one_line_error(code, err, "--step 100 s is longer than case", SYNTHETIC)


def test_validate_names_the_case_whose_trace_is_too_short_for_a_path(capsys, synthetic, tmp_path):
    """A trace of a few samples gives the closed-loop driver no path: the error names the case."""
    for name in (f"{SYNTHETIC}_ref.csv", f"{SYNTHETIC}_in.csv"):
        lines = (synthetic / name).read_text().splitlines()
        (synthetic / name).write_text("\n".join(lines[:4]) + "\n")
    (synthetic / f"{SYNTHETIC}_ref.opt").write_text("StartTime, 0.0\nStopTime, 0.02\nStepSize, 0.01\nRelTol, 1e-09\n")
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(tmp_path / "o"),
                         "--no-progress", "--step", "0.01")
    assert_one_line_error(code, err, f"case {SYNTHETIC}: its reference trajectory", "no path")


def test_calibrate_starts_from_the_cases_car_and_checks_its_folder_first(capsys, tmp_path):
    """No silent bmw320i start for another car's traces; a folder that cannot be written is refused before
    the fit (fit-tires too)."""
    code, err = run_main(capsys, "calibrate", "--cases", "dlc_080_ford_escort", "dlc_080", "--parameters", "I_zz",
                         "--out", str(tmp_path / "c"))
    assert_one_line_error(code, err, "different cars", "dlc_080_ford_escort: ford_escort", "dlc_080: bmw320i",
                          "--car")
    blocker = tmp_path / "taken"
    blocker.write_text("a file")
    code, err = run_main(capsys, "calibrate", "--cases", "dlc_080", "--parameters", "I_zz", "--out", str(blocker))
    assert_one_line_error(code, err, f"--out {blocker}", "is a file, not a folder")
    code, err = run_main(capsys, "fit-tires", "--out-dir", str(blocker))
    assert_one_line_error(code, err, f"--out-dir {blocker}", "is a file, not a folder")


def test_validate_explore_refuses_a_folder_that_is_not_an_explore_run(capsys, synthetic, tmp_path):
    other = tmp_path / "manifold_out"
    other.mkdir()
    (other / "summary.json").write_text(json.dumps({"lines": ["a manifold summary"]}))
    code, err = run_main(capsys, "validate", "--reference-dir", str(synthetic.parent), "--out", str(tmp_path / "o"),
                         "--no-progress", "--explore", str(other))
    assert_one_line_error(code, err, "not the summary of an `explore chicane|track` run")
