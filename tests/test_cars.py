"""Any reference car: commonroad vehicles 1-3 and parameter files, the car-specific manoeuvres, the static
settle, the fitted presets of the three cars, and `validate` refusing a case whose stored manoeuvre or car
disagree with what the code rebuilds."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness import manoeuvres as M
from harness.case_manoeuvre import check_car, rebuild_manoeuvre
from harness.crosscheck import REFERENCE_DIR, CrossCheckError, read_case
from harness.driver import driver_for, gains_for
from harness.presets import resolve_car
from harness.reference import mb, thresholds_for
from harness.reference.vehicles import VehicleFileError, load_vehicle

VEHICLE_DIR = Path(__import__("vehiclemodels").__file__).parent / "parameters"


def test_the_three_commonroad_cars_and_their_limits():
    escort, bmw, vanagon = (load_vehicle(v) for v in ("1", "2", 3))
    assert (escort.name, bmw.name, vanagon.name) == ("ford_escort", "bmw320i", "vw_vanagon")
    assert (escort.driven_axle, bmw.driven_axle, vanagon.driven_axle) == ("front", "rear", "rear")
    assert bmw.car == M.DEFAULT_CAR   # the BMW's cases keep their constants and names
    assert escort.car.width == 1.674 and escort.car.drive_v_switch == 4.755
    assert escort.car.wheelbase == pytest.approx(escort.p.a + escort.p.b, abs=5e-5)
    assert vanagon.car.width == 1.844 and vanagon.car.v_max == 41.7
    with pytest.raises(ValueError, match="unknown commonroad vehicle 7"):
        load_vehicle("7")


def test_case_names_carry_the_car():
    escort = load_vehicle(1).car
    assert M.case_name("dlc_080", escort) == "dlc_080_ford_escort" and M.case_name("dlc_080") == "dlc_080"
    assert M.split_case_name("chicane_100_vw_vanagon") == ("chicane_100", "vw_vanagon")
    assert M.split_case_name("circle_r60") == ("circle_r60", None)
    with pytest.raises(ValueError, match="unknown case"):
        M.split_case_name("chicane_055")
    with pytest.raises(ValueError, match="needs that car"):
        M.get_manoeuvre("dlc_080_ford_escort")
    with pytest.raises(ValueError, match="names car"):
        M.get_manoeuvre("dlc_080_vw_vanagon", escort)


def test_manoeuvres_take_width_wheelbase_and_drive_limit_from_the_car():
    escort = load_vehicle(1).car
    m_bmw, m_esc = M.get_manoeuvre("dlc_080"), M.get_manoeuvre("dlc_080_ford_escort", escort)
    w1 = M.dlc_layout(escort.width)["widths"]
    assert w1 == pytest.approx((1.1 * 1.674 + 0.25, 1.2 * 1.674 + 0.25, 1.3 * 1.674 + 0.25))
    assert "1.674 m wide" in m_esc.path.description and "1.61 m wide" in m_bmw.path.description
    assert gains_for(m_esc).wheelbase == 2.3927 and gains_for(m_bmw).wheelbase == 2.5789
    assert driver_for(m_esc).drive_limit(30.0) == pytest.approx(11.5 * 4.755 / 30.0)
    # the chicane profile respects the car's own traction limit (0.8 of it): the BMW's profile does not
    # for the Escort (the issue: 1.9-2.1 m/s^2 asked against the Escort's 1.64-1.76)
    c_esc, c_bmw = M.get_manoeuvre("chicane_100_ford_escort", escort), M.get_manoeuvre("chicane_100")
    ds = np.diff(c_esc.speed.s)
    lim = np.array([escort.drive_limit(v, 0.8) for v in c_esc.speed.v[:-1]])
    a_esc = np.diff(c_esc.speed.v**2) / (2 * ds)
    a_bmw = np.diff(c_bmw.speed.v**2) / (2 * ds)
    lim_bmw_v = np.array([escort.drive_limit(v, 1.0) for v in c_bmw.speed.v[:-1]])
    assert np.all(a_esc <= lim + 1e-9)
    assert np.sum(a_bmw > lim_bmw_v) > 100


def test_settle_is_judged_by_the_residual_on_all_three_cars():
    for v in (1, 2, 3):
        veh = load_vehicle(v)
        m = M.get_manoeuvre(M.case_name("dlc_080", veh.car), veh.car)
        x = mb.initial_state(m, veh.p)
        f = np.array(mb.vehicle_dynamics_mb(list(x), [0.0, 0.0], veh.p))
        assert np.max(np.abs(f[list(mb._VERTICAL_ACC)])) <= mb.SETTLE_RESIDUAL


def test_load_bounds_scale_with_the_weight_and_the_rest_do_not():
    m = M.get_manoeuvre("chicane_100")
    base, heavy = thresholds_for(m), thresholds_for(m, 2.0 * 1093.2952334674046 * 9.81)
    assert base["closed_loop"]["load_rear"] == {"rms": 300.0, "max": 1200.0}
    assert heavy["closed_loop"]["load_rear"] == {"rms": 600.0, "max": 2400.0}
    for mode in ("closed_loop", "open_loop"):
        for sig, b in base[mode].items():
            if not sig.startswith("load_") or sig.endswith("_correlation"):
                assert heavy[mode][sig] == b


# ---------------------------------------------------------------------------------- parameter files

def _vehicle1_yaml(tmp_path: Path, edit=None, suffix=".yaml") -> Path:
    from harness.reference.vehicles import _yaml_loader  # commonroad's file has YAML 1.2 floats (10.0e3)
    data = yaml.load((VEHICLE_DIR / "parameters_vehicle1.yaml").read_text(), Loader=_yaml_loader())
    if edit:
        edit(data)
    path = tmp_path / f"my_escort{suffix}"
    path.write_text(json.dumps(data) if suffix == ".json" else yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_a_parameter_file_gives_the_same_car_as_commonroad(tmp_path, suffix):
    veh = load_vehicle(str(_vehicle1_yaml(tmp_path, suffix=suffix)))
    ref = load_vehicle(1)
    assert veh.name == "my_escort" and veh.vehicle_id is None and len(veh.source_sha256) == 64
    for k in ("m", "a", "b", "I_z", "K_zt", "T_se", "R_w"):
        assert getattr(veh.p, k) == getattr(ref.p, k)
    assert veh.p.tire.p_dy1 == ref.p.tire.p_dy1 and veh.p.longitudinal.v_switch == 4.755
    assert veh.car.driven_axle == "front" and veh.car.width == ref.car.width


@pytest.mark.parametrize("edit, field, message", [
    (lambda d: d.pop("K_zt"), "K_zt", "missing"),
    (lambda d: d.update(m="heavy"), "m", "not a finite number"),
    (lambda d: d.update(colour=3), "colour", "unknown field"),
    (lambda d: d["longitudinal"].pop("v_switch"), "longitudinal.v_switch", "missing"),
    (lambda d: d["steering"].update(speed=1.0), "steering.speed", "unknown field"),
    (lambda d: d.update(T_se=0.4), "T_se", "splits the drive"),
    (lambda d: d.update(w=-1.6), "w", "must be positive"),
    (lambda d: d.update(m=2000.0), "m", "is not m_s"),
    (lambda d: d.update(name="BMW"), "name", "lower-case"),
    (lambda d: d.update(tire={"p_dy1": "x"}), "tire.p_dy1", "not a finite number"),
])
def test_bad_parameter_files_are_refused_naming_the_field(tmp_path, edit, field, message):
    path = _vehicle1_yaml(tmp_path, edit)
    with pytest.raises(VehicleFileError, match=message) as e:
        load_vehicle(str(path))
    assert e.value.field == field and str(path) in str(e.value) and repr(field) in str(e.value)


def test_unreadable_parameter_files(tmp_path):
    bad = tmp_path / "car.yaml"
    bad.write_text("m: [1, 2\n")
    with pytest.raises(VehicleFileError, match="not valid YAML"):
        load_vehicle(str(bad))
    with pytest.raises(VehicleFileError, match="not found"):
        load_vehicle(str(tmp_path / "none.json"))
    other = tmp_path / "car.txt"
    other.write_text("m: 1")
    with pytest.raises(VehicleFileError, match=".yaml, .yml or .json"):
        load_vehicle(str(other))


def test_reference_command_refuses_a_bad_vehicle(tmp_path, capsys):
    from harness.cli import main
    assert main(["reference", "--case", "dlc_080", "--vehicle", "9", "--out", str(tmp_path)]) == 2
    assert "unknown commonroad vehicle 9" in capsys.readouterr().err
    path = _vehicle1_yaml(tmp_path, lambda d: d.pop("h_cg"))
    assert main(["reference", "--case", "dlc_080", "--vehicle", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "'h_cg'" in capsys.readouterr().err and not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------ fitted presets

@pytest.mark.parametrize("vehicle", [1, 2, 3])
def test_fitted_presets_are_the_cars(vehicle):
    veh = load_vehicle(vehicle)
    car = resolve_car(veh.name)
    assert car.driven_axle == veh.driven_axle
    for key, source in (("m", "m"), ("a", "a"), ("b", "b"), ("h", "h_cg"), ("I_zz", "I_z")):
        assert car.parameters[key] == pytest.approx(float(getattr(veh.p, source)), rel=1e-12)


# ----------------------------------------------------------------------- validate refuses a mismatch

@pytest.fixture
def escort_case(tmp_path) -> Path:
    name = "dlc_080_ford_escort"
    if not (REFERENCE_DIR / name).is_dir():
        pytest.fail(f"{REFERENCE_DIR / name} missing: `python -m harness reference --case dlc_080 --vehicle 1`")
    d = tmp_path / name
    shutil.copytree(REFERENCE_DIR / name, d)
    return d


def _edit_json(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


def test_the_stored_case_rebuilds(escort_case):
    case = read_case(escort_case)
    m = rebuild_manoeuvre(case)
    assert m.name == case.name and m.car.name == "ford_escort" and m.car.width == 1.674
    check_car(case, resolve_car("ford_escort"))


@pytest.mark.parametrize("file, edit, column", [
    ("provenance.json", lambda d: d["car"].update(width=1.61), "car.width"),
    ("provenance.json", lambda d: d["car"].update(drive_v_switch=7.319), "car.drive_v_switch"),
    ("provenance.json", lambda d: d["manoeuvre_parameters"].update(speed=23.0), "manoeuvre_parameters"),
    ("provenance.json", lambda d: d["check"]["path"].update(kappa_max_abs=0.02), "check"),
    ("provenance.json", lambda d: d["driver_gains"].update(wheelbase=2.5789), "driver_gains"),
    ("provenance.json", lambda d: d.pop("car"), "car"),
    ("thresholds.json", lambda d: d.update(car="bmw320i"), "car"),
])
def test_validate_refuses_a_case_whose_stored_data_disagree(escort_case, file, edit, column):
    _edit_json(escort_case / file, edit)
    case = read_case(escort_case)
    with pytest.raises(CrossCheckError) as e:
        rebuild_manoeuvre(case)
    assert e.value.column == column and "dlc_080_ford_escort" in str(e.value) and file in str(e.value)


def test_validate_refuses_another_cars_preset(escort_case, tmp_path, capsys):
    from harness.cli import main
    case = read_case(escort_case)
    with pytest.raises(CrossCheckError, match="drives the rear axle"):
        check_car(case, resolve_car("bmw320i"))
    # the vehicle parameters the preset must match: the Escort's mass in a renamed preset
    heavy = resolve_car("ford_escort")
    p = tmp_path / "heavy.json"
    p.write_text(json.dumps({"driven_axle": "front", "parameters": {**heavy.parameters, "m": 1300.0}}))
    with pytest.raises(CrossCheckError, match="vehicle_parameters.m"):
        check_car(case, resolve_car(str(p)))
    # through the command: a wrong 'car' in thresholds.json is refused before any simulation (exit 2)
    _edit_json(escort_case / "thresholds.json", lambda d: d.update(car="bmw320i"))
    rc = main(["validate", "--reference-dir", str(escort_case.parent), "--out", str(tmp_path / "out"),
               "--no-progress", "--mode", "open_loop"])
    err = capsys.readouterr().err
    assert rc == 2 and "dlc_080_ford_escort" in err and "key 'car'" in err


def test_a_case_of_other_origin_is_driven_on_a_manoeuvre_only_where_its_mapping_declares_one(escort_case, tmp_path):
    """An imported trace (provenance of `harness import`): its name is the user's (dlc_080, dlc_080_run2 or
    anything), not a claim about its manoeuvre; it is driven on a manoeuvre only where its mapping's path
    declares one, for the default car, unchecked; otherwise on its own trajectory (None)."""
    for name in ("dlc_080", "dlc_080_run2", "my_run"):
        d = tmp_path / "imported" / name
        d.mkdir(parents=True)
        for f in escort_case.iterdir():
            if f.name.startswith("dlc_080_ford_escort"):
                shutil.copy(f, d / f.name.replace("dlc_080_ford_escort", name))
        prov = {"case": name, "generator": {"tool": "python -m harness import"}, "mapping": {"content": {}}}
        (d / "provenance.json").write_text(json.dumps(prov))
        case = read_case(d)
        assert rebuild_manoeuvre(case) is None, name
        check_car(case, resolve_car("ford_escort"))   # nothing stored to hold the preset against
        prov["mapping"]["content"]["path"] = {"manoeuvre": "dlc_080"}
        (d / "provenance.json").write_text(json.dumps(prov))
        m = rebuild_manoeuvre(read_case(d))
        assert m.name == "dlc_080" and m.car == M.DEFAULT_CAR, name
        prov["mapping"]["content"]["path"] = {"manoeuvre": "no_such"}
        (d / "provenance.json").write_text(json.dumps(prov))
        with pytest.raises(CrossCheckError, match="its import mapping's path names manoeuvre 'no_such'"):
            rebuild_manoeuvre(read_case(d))
