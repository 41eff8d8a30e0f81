"""`harness import`: a stored case written out in other tools' conventions (commonroad's ISO 8855 at the
centre of mass; SAE J670 at the front axle) and imported back equals the case; every bad mapping, unit
or column is refused naming the file, the entry/column and the row, exit code 2, one line, no traceback."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from harness import crosscheck, manoeuvres, trace_import
from harness.cli import main

REPO = Path(__file__).resolve().parent.parent
CASE_DIR = REPO / "reference_data" / "dlc_080"
LBF = 4.4482216152605
TOL = 1e-9  # relative to each signal's scale (its largest magnitude)


@pytest.fixture(scope="module")
def case() -> crosscheck.Case:
    return crosscheck.read_case(CASE_DIR)


@pytest.fixture(scope="module")
def car() -> dict[str, float]:
    p = json.loads((CASE_DIR / "provenance.json").read_text())["vehicle_parameters"]
    return {"a": p["a"], "b": p["b"], "T_f": p["T_f"], "T_r": p["T_r"], "R_w": p["R_w"]}


@pytest.fixture(scope="module")
def expected(case) -> dict[str, np.ndarray]:
    """The case's signals; station and lateral offset as the generator computes them
    (harness/reference/mb.py: the manoeuvre's centre line projected from the stored positions)."""
    out = {c: case.inputs[c] for c in crosscheck.INPUT_COLUMNS}
    out.update({c: case.reference[c] for c in crosscheck.REF_COLUMNS})
    man = manoeuvres.get_manoeuvre("dlc_080")
    out["station"], out["lateral_offset"] = man.path.project_many(case.reference["x"], case.reference["y"],
                                                                   man.s_start)
    return out


def write_csv(path: Path, cols: dict[str, np.ndarray], header: list[str] | None = None) -> Path:
    names = list(cols)
    lines = [",".join(header or names)]
    lines += [",".join(repr(float(cols[n][k])) for n in names) for k in range(len(cols[names[0]]))]
    path.write_text("\n".join(lines) + "\n")
    return path


def commonroad_trace(case, car) -> dict[str, np.ndarray]:
    """The case in commonroad's convention: ISO 8855 (y left, yaw and steering positive left), centre of
    mass, degrees, km/h, kN per wheel on the front axle, slips in percent, time in ms."""
    ref, inp, b = case.reference, case.inputs, car["b"]
    psi, r = ref["psi"], ref["psi_dot"]
    return {
        "t_ms": ref.time * 1000.0,
        "steer_deg": np.degrees(-inp["delta"]),
        "slip_f_pct": inp["kappa_front"] * 100.0,
        "slip_r_pct": inp["kappa_rear"] * 100.0,
        "X_cg": ref["x"] + b * np.cos(psi),
        "Y_cg": -(ref["y"] + b * np.sin(psi)),
        "yaw_deg": np.degrees(-psi),
        "vx_kmh": ref["v_x"] * 3.6,
        "vy_cg_kmh": -(ref["v_y"] + b * r) * 3.6,   # v_y,R = v_y,C - b psi_dot in NED
        "yaw_rate_degs": np.degrees(-r),
        "Fz_FL_kN": 0.55 * ref["load_front"] / 1000.0,
        "Fz_FR_kN": 0.45 * ref["load_front"] / 1000.0,
        "Fz_R_kN": ref["load_rear"] / 1000.0,
    }


def commonroad_mapping(car) -> dict:
    return {
        "description": "dlc_080 written out in commonroad's convention",
        "frame": "ISO8855", "reference_point": "centre_of_mass", "car": {"b": car["b"]},
        "time": {"column": "t_ms", "unit": "ms"},
        "signals": {
            "delta": {"column": "steer_deg", "unit": "deg"},
            "kappa_front": {"column": "slip_f_pct", "unit": "%"},
            "kappa_rear": {"column": "slip_r_pct", "unit": "%"},
            "x": {"column": "X_cg", "unit": "m"}, "y": {"column": "Y_cg", "unit": "m"},
            "psi": {"column": "yaw_deg", "unit": "deg"},
            "v_x": {"column": "vx_kmh", "unit": "km/h"}, "v_y": {"column": "vy_cg_kmh", "unit": "km/h"},
            "psi_dot": {"column": "yaw_rate_degs", "unit": "deg/s"},
            "load_front": {"columns": ["Fz_FL_kN", "Fz_FR_kN"], "unit": "kN"},
            "load_rear": {"column": "Fz_R_kN", "unit": "kN"},
        },
        "path": {"manoeuvre": "dlc_080"},
    }


def write_mapping(path: Path, mapping: dict) -> Path:
    path.write_text(json.dumps(mapping, indent=1))
    return path


def assert_equals_case(out_dir: Path, expected: dict[str, np.ndarray], name: str = "dlc_080",
                       rows: slice = slice(None)) -> crosscheck.Case:
    got = crosscheck.read_case(out_dir, name)
    for table, columns in ((got.inputs, crosscheck.INPUT_COLUMNS), (got.reference, crosscheck.REF_COLUMNS)):
        for c in columns:
            want = expected[c][rows]
            scale = float(np.max(np.abs(want)))
            assert len(table[c]) == len(want), c
            err = float(np.max(np.abs(table[c] - want))) / scale
            assert err <= TOL, f"{c}: relative error {err:.3g}"
    return got


def test_commonroad_iso_trace_imports_back_to_the_case(tmp_path, case, car, expected):
    trace = write_csv(tmp_path / "commonroad.csv", commonroad_trace(case, car))
    mapping = write_mapping(tmp_path / "map.json", commonroad_mapping(car))
    out = tmp_path / "cases" / "dlc_080"
    assert main(["import", str(trace), "--mapping", str(mapping), "--out", str(out)]) == 0
    got = assert_equals_case(out, expected)
    assert got.options == case.options
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["source"]["sha256"] == trace_import.sha256_of(trace)
    assert prov["mapping"]["content"] == commonroad_mapping(car)
    assert prov["conversions"]["reference_point"]["distance_ahead_of_rear_axle_m"] == car["b"]
    assert "delta" in prov["conversions"]["frame"]["negated"]
    assert "ISO 8855" in (out / "ReadMe.md").read_text()


def test_stored_path_columns_agree_with_the_projection_to_storage_precision(case, expected):
    """The stored station/lateral_offset were projected from unrounded positions; the CSV keeps 9
    significant digits of x (~1e-6 m at 235 m), so they agree with the re-projection only to that."""
    pos_scale = float(np.max(np.abs(case.reference["x"])))
    for c in ("station", "lateral_offset"):
        assert np.max(np.abs(case.reference[c] - expected[c])) <= 1e-8 * pos_scale, c


def test_sae_j670_trace_at_the_front_axle_imports_back(tmp_path, case, car, expected):
    """SAE J670 (the FMU's axes), positions at the front axle, mph, rad, lbf as negative SAE F_z per
    wheel, per-wheel slips combined load-weighted, a steering-wheel angle with ratio 16."""
    ref, inp = case.reference, case.inputs
    L = car["a"] + car["b"]
    psi, r = ref["psi"], ref["psi_dot"]
    split = 0.5 + 0.1 * np.sin(ref.time)  # unequal wheel loads, exercise the weights
    cols = {
        "Time": ref.time, "SteeringWheel": 16.0 * inp["delta"],
        "sFL": inp["kappa_front"], "sFR": inp["kappa_front"], "sRL": inp["kappa_rear"], "sRR": inp["kappa_rear"],
        "Xf_ft": (ref["x"] + L * np.cos(psi)) / 0.3048, "Yf_ft": (ref["y"] + L * np.sin(psi)) / 0.3048,
        "Yaw": psi, "u_mph": ref["v_x"] / 0.44704, "v_mph": (ref["v_y"] + L * r) / 0.44704, "r": r,
        "FzFL": -split * ref["load_front"] / LBF, "FzFR": -(1 - split) * ref["load_front"] / LBF,
        "FzRL": -split * ref["load_rear"] / LBF, "FzRR": -(1 - split) * ref["load_rear"] / LBF,
    }
    trace = tmp_path / "sae.csv"
    write_csv(trace, cols)
    # a units row below the header, as many tools write it
    lines = trace.read_text().splitlines()
    trace.write_text("\n".join([lines[0], ",".join("-" for _ in cols)] + lines[1:]) + "\n")
    mapping = {
        "frame": "SAE_J670", "reference_point": "front_axle", "car": {"a": car["a"], "b": car["b"]},
        "csv": {"skip_rows": 1}, "time": {"column": "Time", "unit": "s"},
        "signals": {
            "delta": {"column": "SteeringWheel", "unit": "rad", "scale": 1 / 16},
            "kappa_front": {"columns": ["sFL", "sFR"], "unit": "1", "combine": "load_weighted"},
            "kappa_rear": {"columns": ["sRL", "sRR"], "unit": "1", "combine": "load_weighted"},
            "x": {"column": "Xf_ft", "unit": "ft"}, "y": {"column": "Yf_ft", "unit": "ft"},
            "psi": {"column": "Yaw", "unit": "rad"}, "v_x": {"column": "u_mph", "unit": "mph"},
            "v_y": {"column": "v_mph", "unit": "mph"}, "psi_dot": {"column": "r", "unit": "rad/s"},
            "load_front": {"columns": ["FzFL", "FzFR"], "unit": "lbf", "sign": -1},
            "load_rear": {"columns": ["FzRL", "FzRR"], "unit": "lbf", "sign": -1},
        },
        "path": {"manoeuvre": "dlc_080"},
    }
    out = tmp_path / "dlc_080"
    assert main(["import", str(trace), "--mapping", str(write_mapping(tmp_path / "sae.json", mapping)),
                 "--out", str(out)]) == 0
    assert_equals_case(out, expected)


def test_slips_derived_from_wheel_speeds(tmp_path, case, car, expected):
    """Wheel speeds made in the ISO frame at the centre of mass (wheel centre velocity v_C + r x p_w,
    along the steered wheel) give back the axle slips."""
    cols = commonroad_trace(case, car)
    a, b, R = car["a"], car["b"], car["R_w"]
    vx, vy = cols["vx_kmh"] / 3.6, cols["vy_cg_kmh"] / 3.6
    r_iso, d_iso = np.radians(cols["yaw_rate_degs"]), np.radians(cols["steer_deg"])
    for axle, l_w, T, kappa in (("f", a, car["T_f"], case.inputs["kappa_front"]),
                                ("r", -b, car["T_r"], case.inputs["kappa_rear"])):
        for side, y_w in (("L", T / 2), ("R", -T / 2)):   # ISO: left is +y
            ux, uy = vx - r_iso * y_w, vy + r_iso * l_w
            d = d_iso if axle == "f" else 0.0
            u = np.cos(d) * ux + np.sin(d) * uy
            cols[f"w_{axle}{side}_rpm"] = (1 + kappa) * u / R * 60 / (2 * math.pi)
    trace = write_csv(tmp_path / "wheels.csv", cols)
    mapping = commonroad_mapping(car)
    mapping["car"] = {"a": a, "b": b}
    mapping["signals"]["kappa_front"] = {"wheel_speed": ["w_fL_rpm", "w_fR_rpm"], "unit": "rpm", "radius": R,
                                         "track": car["T_f"]}
    mapping["signals"]["kappa_rear"] = {"wheel_speed": ["w_rL_rpm", "w_rR_rpm"], "unit": "rpm", "radius": R,
                                        "track": car["T_r"]}
    out = tmp_path / "dlc_080"
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out)
    got = crosscheck.read_case(out)
    for c in ("kappa_front", "kappa_rear"):
        want = case.inputs[c]
        assert np.max(np.abs(got.inputs[c] - want)) <= TOL * np.max(np.abs(want)), c


def test_resampling_window_and_shift(tmp_path, case, car, expected):
    trace = write_csv(tmp_path / "t.csv", commonroad_trace(case, car))
    mapping = commonroad_mapping(car)
    mapping["resample"] = {"step": 0.02, "start_time": 1.0, "stop_time": 9.0}
    out = tmp_path / "dlc_080"
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out)
    got = assert_equals_case(out, expected, rows=slice(100, 901, 2))   # rows at t = 1.00, 1.02, .. 9.00
    assert (got.start_time, got.stop_time) == (1.0, 9.0) and got.options["StepSize"] == 0.02
    # half-step grid: linear interpolation between the trace's samples, shifted to start at 0
    mapping["resample"] = {"step": 0.005, "start_time": 2.0, "stop_time": 3.0, "shift_to_zero": True}
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out, force=True)
    got = crosscheck.read_case(out)
    assert got.start_time == 0.0 and got.reference.time[-1] == pytest.approx(1.0, abs=1e-12)
    t = case.reference.time
    want = np.interp(2.0 + 0.005 * np.arange(201), t, case.reference["v_y"])
    assert np.max(np.abs(got.reference["v_y"] - want)) <= TOL * np.max(np.abs(want))


def test_own_path_station_is_chord_length_and_offset_zero(tmp_path, case, car):
    trace = write_csv(tmp_path / "t.csv", commonroad_trace(case, car))
    mapping = commonroad_mapping(car)
    del mapping["path"]
    out = tmp_path / "own_dlc"
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out)
    got = crosscheck.read_case(out)
    x, y = case.reference["x"], case.reference["y"]
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    assert np.max(np.abs(got.reference["station"] - chord)) <= TOL * chord[-1]
    assert np.all(got.reference["lateral_offset"] == 0.0)


def test_path_from_a_centre_line_file(tmp_path, case, car, expected):
    """The manoeuvre's centre line given as points (ISO frame, mm) reproduces the manoeuvre projection
    (to the chord error of a 0.5 m point spacing)."""
    man = manoeuvres.get_manoeuvre("dlc_080")
    s = np.arange(0.0, man.path.length, 0.5)
    px, py = man.path.position_at(s)
    centre = write_csv(tmp_path / "centre.csv", {"X_mm": px * 1000, "Y_mm": -py * 1000})
    trace = write_csv(tmp_path / "t.csv", commonroad_trace(case, car))
    mapping = commonroad_mapping(car)
    mapping["path"] = {"file": centre.name, "x": {"column": "X_mm", "unit": "mm"}, "y": {"column": "Y_mm", "unit": "mm"}}
    out = tmp_path / "dlc_080"
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out)
    got = crosscheck.read_case(out)
    # stations count from the file's first point = the manoeuvre's station 0
    assert np.max(np.abs(got.reference["station"] - expected["station"])) < 2e-3
    assert np.max(np.abs(got.reference["lateral_offset"] - expected["lateral_offset"])) < 2e-3


def test_ned_rear_axle_trace_with_wrapped_heading(tmp_path):
    """circle_r60 turns almost four laps: a heading written wrapped into [-180, 180) deg comes back
    continuous; semicolon-separated with decimal commas; station continues over the laps."""
    case = crosscheck.read_case(REPO / "reference_data" / "circle_r60")
    ref, inp = case.reference, case.inputs
    wrapped = (np.degrees(ref["psi"]) + 180.0) % 360.0 - 180.0
    assert np.ptp(np.degrees(ref["psi"])) > 1000 and np.max(np.abs(np.diff(wrapped))) > 300
    cols = {"t": ref.time, "d": inp["delta"], "kf": inp["kappa_front"], "kr": inp["kappa_rear"], "x": ref["x"],
            "y": ref["y"], "yaw": wrapped, "u": ref["v_x"], "v": ref["v_y"], "r": ref["psi_dot"],
            "Ff": ref["load_front"], "Fr": ref["load_rear"]}
    lines = [";".join(cols)] + [";".join(repr(float(cols[n][k])).replace(".", ",") for n in cols)
                                for k in range(len(ref.time))]
    trace = tmp_path / "circle.csv"
    trace.write_text("\n".join(lines) + "\n")
    units = {"t": "s", "d": "rad", "kf": "1", "kr": "1", "x": "m", "y": "m", "yaw": "deg", "u": "m/s", "v": "m/s",
             "r": "rad/s", "Ff": "N", "Fr": "N"}
    names = dict(zip(("delta", "kappa_front", "kappa_rear", "x", "y", "psi", "v_x", "v_y", "psi_dot",
                      "load_front", "load_rear"), list(cols)[1:]))
    mapping = {"frame": "NED", "reference_point": "rear_axle", "csv": {"delimiter": ";", "decimal": ","},
               "time": {"column": "t", "unit": "s"},
               "signals": {s: {"column": c, "unit": units[c]} for s, c in names.items()},
               "path": {"manoeuvre": "circle_r60"}}
    out = tmp_path / "circle_r60"
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out)
    expected = {c: inp[c] for c in crosscheck.INPUT_COLUMNS}
    expected.update({c: ref[c] for c in crosscheck.REF_COLUMNS})
    man = manoeuvres.get_manoeuvre("circle_r60")
    expected["station"], expected["lateral_offset"] = man.path.project_many(ref["x"], ref["y"], man.s_start)
    assert_equals_case(out, expected, name="circle_r60")


def test_station_columns_of_the_trace(tmp_path, case, car):
    """A trace with its own station/lateral offset (ISO: offset positive left) at the rear axle."""
    ref, inp = case.reference, case.inputs
    cols = {"t": ref.time, "d": -inp["delta"], "kf": inp["kappa_front"], "kr": inp["kappa_rear"], "x": ref["x"],
            "y": -ref["y"], "psi": -ref["psi"], "u": ref["v_x"], "v": -ref["v_y"], "r": -ref["psi_dot"],
            "Ff": ref["load_front"], "Fr": ref["load_rear"], "s_km": ref["station"] / 1000, "e": -ref["lateral_offset"]}
    trace = write_csv(tmp_path / "t.csv", cols)
    sig = dict(zip(("delta", "kappa_front", "kappa_rear", "x", "y", "psi", "v_x", "v_y", "psi_dot",
                    "load_front", "load_rear", "station", "lateral_offset"), list(cols)[1:]))
    units = dict(zip(list(cols)[1:], ("rad", "1", "1", "m", "m", "rad", "m/s", "m/s", "rad/s", "N", "N", "km", "m")))
    mapping = {"frame": "ISO8855", "reference_point": "rear_axle", "time": {"column": "t", "unit": "s"},
               "signals": {s: {"column": c, "unit": units[c]} for s, c in sig.items()}}
    out = tmp_path / "dlc_080"
    trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", mapping), out)
    expected = {c: inp[c] for c in crosscheck.INPUT_COLUMNS}
    expected.update({c: ref[c] for c in crosscheck.REF_COLUMNS})
    assert_equals_case(out, expected)
    mapping["reference_point"] = "centre_of_mass"
    mapping["car"] = {"b": car["b"]}
    with pytest.raises(trace_import.TraceImportError, match="rear contact point's"):
        trace_import.load_mapping(write_mapping(tmp_path / "m.json", mapping))


def test_imported_case_validates_like_the_stored_one(tmp_path, fmu_path, case, car):
    """End to end: the commonroad-convention trace imported as dlc_080 gives the FMU the same
    open-loop and closed-loop metrics as the stored case."""
    trace = write_csv(tmp_path / "commonroad.csv", commonroad_trace(case, car))
    mapping = write_mapping(tmp_path / "map.json", commonroad_mapping(car))
    cases = tmp_path / "cases"
    assert main(["import", str(trace), "--mapping", str(mapping), "--out", str(cases / "dlc_080"),
                 "--thresholds", str(CASE_DIR / "thresholds.json")]) == 0
    metrics = {}
    for label, root in (("stored", CASE_DIR.parent), ("imported", cases)):
        out = tmp_path / label
        main(["validate", "--fmu", str(fmu_path), "--reference-dir", str(root), "--case", "dlc_080",
              "--out", str(out), "--no-progress"])
        metrics[label] = (out / "metrics.csv").read_text()
    assert metrics["imported"] == metrics["stored"]
    assert metrics["stored"].count("\n") > 10


def test_existing_case_is_kept_unless_forced(tmp_path, case, car):
    trace = write_csv(tmp_path / "t.csv", commonroad_trace(case, car))
    mapping = write_mapping(tmp_path / "m.json", commonroad_mapping(car))
    out = tmp_path / "dlc_080"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    with pytest.raises(trace_import.TraceImportError, match="exists already"):
        trace_import.import_trace(trace, mapping, out)
    assert (out / "keep.txt").read_text() == "old"
    # --force replaces a case folder, not a folder of something else
    with pytest.raises(trace_import.TraceImportError, match="is not a case folder"):
        trace_import.import_trace(trace, mapping, out, force=True)
    assert (out / "keep.txt").read_text() == "old"
    (out / "dlc_080_ref.csv").write_text("an older import")
    trace_import.import_trace(trace, mapping, out, force=True)
    assert not (out / "keep.txt").exists() and (out / "dlc_080_ref.csv").read_text() != "an older import"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []   # no temporary left


# ------------------------------------------------------------------------------------------ bad input


@pytest.fixture
def good(tmp_path, case, car):
    """(trace path, trace columns, mapping) of a valid commonroad import, to be broken by each test."""
    n = 50  # a short trace keeps the error tests fast
    cols = {k: v[:n] for k, v in commonroad_trace(case, car).items()}
    return tmp_path / "trace.csv", cols, commonroad_mapping(car)


def run_cli(tmp_path, trace: Path, mapping_path: Path, capsys) -> tuple[int, str]:
    code = main(["import", str(trace), "--mapping", str(mapping_path), "--out", str(tmp_path / "out" / "case")])
    err = capsys.readouterr().err
    return code, err


def _set(d: dict, dotted: str, value) -> None:
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


_DELETE = object()

# (id, mapping edit (dotted key, value), words the one-line message must contain)
MAPPING_ERRORS = [
    ("unknown unit", ("signals.v_x.unit", "furlong/fortnight"), ["map.json", "signals.v_x", "'vx_kmh'", "unknown unit"]),
    ("wrong dimension", ("signals.psi.unit", "m/s"), ["map.json", "signals.psi", "'yaw_deg'", "speed unit", "angle"]),
    ("unit not a string", ("signals.x.unit", 3), ["map.json", "signals.x", "'X_cg'", "string"]),
    ("missing unit", ("signals.y.unit", _DELETE), ["map.json", "signals.y", "missing 'unit'"]),
    ("unknown frame", ("frame", "ENU"), ["map.json", "entry 'frame'", "unknown frame 'ENU'"]),
    ("unknown reference point", ("reference_point", "roof"), ["map.json", "reference_point", "'roof'"]),
    ("missing b for the centre of mass", ("car", _DELETE), ["map.json", "entry 'car'", "centre of mass", "car.b"]),
    ("missing wheelbase for the front axle", ("reference_point", "front_axle"), ["map.json", "car", "wheelbase"]),
    ("missing loads", ("signals.load_rear", _DELETE), ["map.json", "signals.load_rear", "axle loads are required"]),
    ("missing input", ("signals.kappa_front", _DELETE), ["map.json", "signals.kappa_front", "constant"]),
    ("unknown signal", ("signals.v_z", {"column": "X_cg", "unit": "m"}), ["map.json", "signals.v_z", "unknown signal"]),
    ("bad sign", ("signals.delta.sign", 2), ["map.json", "signals.delta", "'sign' must be 1 or -1"]),
    ("zero scale", ("signals.delta.scale", 0), ["map.json", "signals.delta", "'scale' must not be zero"]),
    ("constant reference signal", ("signals.v_y", {"constant": 0, "unit": "m/s"}), ["map.json", "signals.v_y", "constant"]),
    ("two forms", ("signals.x.columns", ["X_cg"]), ["map.json", "signals.x", "exactly one of"]),
    ("bad resample step", ("resample", {"step": -0.01}), ["map.json", "resample.step", "positive"]),
    ("bad resample method", ("resample", {"method": "cubic"}), ["map.json", "resample.method", "'cubic'"]),
    ("unknown manoeuvre", ("path", {"manoeuvre": "moose"}), ["map.json", "path.manoeuvre", "'moose'"]),
    ("unknown top-level key", ("frmae", "NED"), ["map.json", "frmae", "unknown key"]),
    ("load_weighted without per-wheel loads", ("signals.kappa_rear.combine", "load_weighted"),
     ["map.json", "signals.kappa_rear", "'combine' applies"]),
    ("load_weighted with per-axle load", ("signals.kappa_rear", {"columns": ["slip_r_pct", "slip_r_pct"], "unit": "%",
                                                                 "combine": "load_weighted"}),
     ["map.json", "signals.kappa_rear", "load_rear per wheel"]),
    ("decimal comma with comma delimiter", ("csv", {"decimal": ","}), ["map.json", "csv.decimal", "delimiter"]),
    ("station without lateral offset", ("signals.station", {"column": "X_cg", "unit": "m"}),
     ["map.json", "signals.station", "together"]),
    ("start outside the trace", ("resample", {"start_time": -1.0}), ["map.json", "resample.start_time", "'t_ms'", "outside"]),
]


@pytest.mark.parametrize("edit, words", [e[1:] for e in MAPPING_ERRORS], ids=[e[0] for e in MAPPING_ERRORS])
def test_bad_mapping_is_refused(tmp_path, good, capsys, edit, words):
    trace, cols, mapping = good
    write_csv(trace, cols)
    _set(mapping, *edit)
    code, err = run_cli(tmp_path, trace, write_mapping(tmp_path / "map.json", mapping), capsys)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "out" / "case").exists()


def test_bad_json_names_file_and_line(tmp_path, good, capsys):
    trace, cols, mapping = good
    write_csv(trace, cols)
    text = json.dumps(mapping, indent=1).replace('"frame": "ISO8855",', '"frame": "ISO8855"', 1)
    bad = tmp_path / "map.json"
    bad.write_text(text)
    line = next(i for i, s in enumerate(text.splitlines(), start=1) if '"frame"' in s) + 1
    code, err = run_cli(tmp_path, trace, bad, capsys)
    assert code == 2 and err.count("\n") == 1
    assert "map.json" in err and "not valid JSON" in err and f"row {line}" in err, err


def test_missing_mapping_file(tmp_path, good, capsys):
    trace, cols, _ = good
    write_csv(trace, cols)
    code, err = run_cli(tmp_path, trace, tmp_path / "nope.json", capsys)
    assert code == 2 and "nope.json" in err and "not found" in err


def _break_cell(trace: Path, column: str, data_row: int, value: str) -> int:
    """Replaces one cell; returns its line number."""
    lines = trace.read_text().splitlines()
    header = lines[0].split(",")
    c = header.index(column)
    cells = lines[data_row].split(",")
    cells[c] = lines[data_row - 1].split(",")[c] if value == "PREV" else value
    lines[data_row] = ",".join(cells)
    trace.write_text("\n".join(lines) + "\n")
    return data_row + 1


@pytest.mark.parametrize("column, value, words", [
    ("vx_kmh", "fast", ["'fast' is not a number"]),
    ("Fz_FR_kN", "nan", ["not finite"]),
    ("yaw_deg", "", ["'' is not a number"]),
    ("t_ms", "5", ["time must strictly increase", "goes back"]),
    ("t_ms", "PREV", ["time must strictly increase", "repeats"]),
])
def test_bad_cell_names_file_column_and_row(tmp_path, good, capsys, column, value, words):
    trace, cols, mapping = good
    write_csv(trace, cols)
    line = _break_cell(trace, column, 12, value)   # line 13 (time 110 ms; the previous row's 100 ms)
    code, err = run_cli(tmp_path, trace, write_mapping(tmp_path / "map.json", mapping), capsys)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    for w in ["trace.csv", f"column '{column}'", f"row {line}", *words]:
        assert w in err, (w, err)


def test_missing_column_and_short_row(tmp_path, good, capsys):
    trace, cols, mapping = good
    write_csv(trace, cols)
    mapping["signals"]["v_y"]["column"] = "vy_kmh"
    code, err = run_cli(tmp_path, trace, write_mapping(tmp_path / "map.json", mapping), capsys)
    assert code == 2 and "trace.csv" in err and "column 'vy_kmh'" in err and "row 1" in err, err
    mapping["signals"]["v_y"]["column"] = "vy_cg_kmh"
    lines = trace.read_text().splitlines()
    lines[7] = ",".join(lines[7].split(",")[:5])
    trace.write_text("\n".join(lines) + "\n")
    code, err = run_cli(tmp_path, trace, write_mapping(tmp_path / "map.json", mapping), capsys)
    assert code == 2 and "column 'Y_cg'" in err and "row 8" in err and "5 cells" in err, err


def test_missing_trace_and_bad_output(tmp_path, good, capsys):
    _, cols, mapping = good
    m = write_mapping(tmp_path / "map.json", mapping)
    code, err = run_cli(tmp_path, tmp_path / "absent.csv", m, capsys)
    assert code == 2 and "absent.csv" in err and "file not found" in err
    trace = write_csv(tmp_path / "trace.csv", cols)
    code = main(["import", str(trace), "--mapping", str(m), "--out", str(tmp_path / "bad name!")])
    assert code == 2 and "case name" in capsys.readouterr().err


def test_bad_path_file(tmp_path, good, capsys):
    trace, cols, mapping = good
    write_csv(trace, cols)
    centre = tmp_path / "centre.csv"
    centre.write_text("X,Y\n0,0\n1,0\n1,0\n")
    mapping["path"] = {"file": "centre.csv", "x": {"column": "X", "unit": "m"}, "y": {"column": "Y", "unit": "m"}}
    code, err = run_cli(tmp_path, trace, write_mapping(tmp_path / "map.json", mapping), capsys)
    assert code == 2 and "centre.csv" in err and "row 4" in err and "repeats a point" in err, err


@pytest.mark.parametrize("thresholds,words", [
    ({"open_loop": {"v_yy": {"rms": 0.01, "max": 0.02}}}, ["key 'v_yy'", "unknown signal", "did you mean 'v_y'"]),
    ({"car": "hatchback", "open_loop": {"v_y": 0.1}}, ["'car'", "unknown car 'hatchback'"]),
])
def test_import_refuses_thresholds_validate_could_not_use(tmp_path, case, car, thresholds, words):
    """A misspelt signal would leave the case silently unjudged; an unknown car would fail only in validate."""
    trace = write_csv(tmp_path / "trace.csv", commonroad_trace(case, car))
    th = tmp_path / "thresholds.json"
    th.write_text(json.dumps(thresholds))
    with pytest.raises(ValueError) as info:
        trace_import.import_trace(trace, write_mapping(tmp_path / "m.json", commonroad_mapping(car)), tmp_path / "c",
                                  thresholds=th)
    assert str(th) in str(info.value)
    for w in words:
        assert w in str(info.value), (w, str(info.value))
