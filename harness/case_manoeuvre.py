"""The manoeuvre and car a reference case was generated with, read back from its provenance.json and
checked against what the code rebuilds.

A case of a documented manoeuvre (harness.manoeuvres: chicane_050 ... handling_track, with a car suffix
for cars other than the BMW) stores in provenance.json the car it was laid out for and driven by ("car":
harness.manoeuvres.ManoeuvreCar), the manoeuvre's parameters, path and speed-profile descriptions and
figures ("check"), the driver's gains and the commonroad vehicle parameters; thresholds.json names the
LT-CAR preset ("car") and the weight its load bounds were scaled with. `rebuild_manoeuvre` rebuilds the
manoeuvre from the stored car and refuses (CrossCheckError naming the case, the file and the field)
any disagreement; `check_car` refuses an LT-CAR preset that is not the case's car (mass data, driven
axle). Only cases of the reference generator (provenance.json "generator.package" commonroad-vehicle-
models) carry that record; a case of other origin (an imported trace, `python -m harness import`) is driven
on a manoeuvre only where its mapping declares one as its path (`"path": {"manoeuvre": "dlc_080"}`), as the
code builds it for the default car, unchecked, whatever the case is called; otherwise, and for a case not
named after a manoeuvre (the synthetic fixture), the manoeuvre is None (the case's own trajectory).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from harness.crosscheck import CrossCheckError
from harness.manoeuvres import Manoeuvre, ManoeuvreCar, get_manoeuvre, split_case_name

REL_TOL = 1e-9
# LT-CAR preset parameter <- commonroad vehicle parameter (harness.tire_fit.car_parameters)
PRESET_FROM_VEHICLE = {"m": "m", "a": "a", "b": "b", "h": "h_cg", "I_zz": "I_z"}


def is_documented(case) -> bool:
    try:
        split_case_name(case.name)
    except ValueError:
        return False
    return True


GENERATOR_PACKAGE = "commonroad-vehicle-models"


def is_generated(prov: dict) -> bool:
    """Whether a provenance record is the reference generator's (harness/reference/__init__.py)."""
    gen = prov.get("generator")
    return isinstance(gen, dict) and gen.get("package") == GENERATOR_PACKAGE


def read_provenance(case) -> dict:
    path = Path(case.directory) / "provenance.json"
    if not path.is_file():
        raise CrossCheckError(path, f"case {case.name}: no provenance.json, so its manoeuvre and car cannot be "
                                    f"rebuilt (regenerate it with `python -m harness reference`)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise CrossCheckError(path, f"case {case.name}: not valid JSON: {exc.msg}", row=exc.lineno) from None
    if not isinstance(data, dict):
        raise CrossCheckError(path, f"case {case.name}: must hold a JSON object")
    return data


def _same(a, b) -> bool:
    """Equal, numbers to REL_TOL (recursively through dicts and lists)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=REL_TOL, abs_tol=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):
        return set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _first_difference(stored, rebuilt, field: str) -> str:
    if isinstance(stored, dict) and isinstance(rebuilt, dict):
        for k in sorted(set(stored) | set(rebuilt)):
            if k not in stored or k not in rebuilt or not _same(stored[k], rebuilt[k]):
                return _first_difference(stored.get(k), rebuilt.get(k), f"{field}.{k}")
    return f"{field}: stored {stored!r}, rebuilt {rebuilt!r}"


def stored_car(case, prov: dict | None = None) -> ManoeuvreCar:
    prov = read_provenance(case) if prov is None else prov
    path = Path(case.directory) / "provenance.json"
    if "car" not in prov:
        raise CrossCheckError(path, f"case {case.name}: no 'car' (the car the manoeuvre was laid out for): "
                                    f"regenerate the case with `python -m harness reference`", column="car")
    try:
        return ManoeuvreCar.from_dict(prov["car"], f"case {case.name}: car")
    except (TypeError, ValueError) as exc:
        raise CrossCheckError(path, str(exc), column="car") from None


def _check_car_against_vehicle(case, car: ManoeuvreCar, prov: dict, path: Path) -> None:
    """The stored car's limits must be those of the stored commonroad parameters."""
    vp = prov.get("vehicle_parameters")
    if not isinstance(vp, dict) or not isinstance(vp.get("longitudinal"), dict):
        raise CrossCheckError(path, f"case {case.name}: vehicle_parameters (with 'longitudinal') missing",
                              column="vehicle_parameters")
    lo = vp["longitudinal"]
    try:
        expected = {"width": float(vp["w"]), "wheelbase": round(float(vp["a"]) + float(vp["b"]), 4),
                    "drive_a_max": float(lo["a_max"]),
                    "drive_v_switch": float(lo["v_switch"]), "brake_a_max": float(lo["a_max"]),
                    "v_max": float(lo["v_max"]),
                    "driven_axle": {1.0: "front", 0.0: "rear"}.get(float(vp["T_se"]), f"split T_se {vp['T_se']}")}
    except (KeyError, TypeError, ValueError) as exc:
        raise CrossCheckError(path, f"case {case.name}: vehicle_parameters incomplete ({exc})",
                              column="vehicle_parameters") from None
    for key, value in expected.items():
        if not _same(getattr(car, key), value):
            raise CrossCheckError(path, f"case {case.name}: car.{key} = {getattr(car, key)!r} disagrees with the stored "
                                        f"vehicle parameters ({value!r})", column=f"car.{key}")


def declared_manoeuvre(case, prov: dict, path: Path) -> Manoeuvre | None:
    """The manoeuvre a case of other origin declares as its path (an import mapping's "path": {"manoeuvre":
    NAME}, recorded in its provenance), as the code builds it for the default car; None (the closed loop then
    drives the case's own trajectory) when it declares none, whatever the case is called."""
    mapping = prov.get("mapping")
    content = mapping.get("content") if isinstance(mapping, dict) else None
    declared = content.get("path") if isinstance(content, dict) else None
    if not (isinstance(declared, dict) and "manoeuvre" in declared):
        return None
    try:
        return get_manoeuvre(str(declared["manoeuvre"]))
    except ValueError as exc:
        raise CrossCheckError(path, f"case {case.name}: its import mapping's path names manoeuvre "
                                    f"{declared['manoeuvre']!r}: {exc}", column="mapping.content.path") from None


def rebuild_manoeuvre(case) -> Manoeuvre | None:
    """The manoeuvre of a documented case, rebuilt for its stored car and checked field by field against
    provenance.json and thresholds.json; None for a case that is not a documented manoeuvre (unless its
    import mapping declares one, declared_manoeuvre)."""
    if not is_documented(case):
        prov_path = Path(case.directory) / "provenance.json"
        if not prov_path.is_file():
            return None
        prov = read_provenance(case)
        return None if is_generated(prov) else declared_manoeuvre(case, prov, prov_path)
    from harness.driver import gains_for
    from harness.reference import path_check
    prov = read_provenance(case)
    path = Path(case.directory) / "provenance.json"
    if not is_generated(prov):   # an imported trace: its name is the user's, not a claim about its manoeuvre
        return declared_manoeuvre(case, prov, path)
    if prov.get("case") != case.name:
        raise CrossCheckError(path, f"case {case.name}: provenance.json is that of case {prov.get('case')!r}",
                              column="case")
    car = stored_car(case, prov)
    _check_car_against_vehicle(case, car, prov, path)
    try:
        m = get_manoeuvre(case.name, car)
    except ValueError as exc:
        raise CrossCheckError(path, f"case {case.name}: {exc}", column="car.name") from None
    rebuilt = {"title": m.title, "manoeuvre_parameters": m.parameters, "path": m.path.description,
               "speed_profile": m.speed.description, "notes": m.notes,
               "stations_m": {"start": m.s_start, "stop": m.s_stop}, "driver_gains": gains_for(m).as_dict(),
               "check": path_check(m)}
    for field, value in rebuilt.items():
        if field not in prov:
            raise CrossCheckError(path, f"case {case.name}: no {field!r} stored: regenerate the case with "
                                        f"`python -m harness reference`", column=field)
        if not _same(prov[field], value):
            raise CrossCheckError(path, f"case {case.name}: the stored manoeuvre is not the one harness/manoeuvres.py "
                                        f"builds for car {car.name}: " + _first_difference(prov[field], value, field)
                                  + " (regenerate the case, or restore the code it was made with)",
                                  column=field)
    th = case.thresholds
    th_path = th.path or Path(case.directory) / "thresholds.json"
    if th.car != car.name:
        raise CrossCheckError(th_path, f"case {case.name}: thresholds.json names car {th.car!r}, but the case was "
                                       f"driven by {car.name!r} (provenance.json)", column="car")
    return m


def check_car(case, preset) -> None:
    """Refuses an LT-CAR preset that is not the case's car: its mass data (m, a, b, h, I_zz) must be the stored
    commonroad vehicle parameters', its driven axle the car's. For documented cases only."""
    if not is_documented(case):
        return
    prov = read_provenance(case)
    if not is_generated(prov):
        return
    path = Path(case.directory) / "provenance.json"
    car = stored_car(case, prov)
    if preset.driven_axle != car.driven_axle:
        raise CrossCheckError(path, f"case {case.name}: the LT-CAR preset {preset.name!r} drives the "
                                    f"{preset.driven_axle} axle, the case's car {car.name!r} the {car.driven_axle}",
                              column="car.driven_axle")
    vp = prov.get("vehicle_parameters") or {}
    for key, source in PRESET_FROM_VEHICLE.items():
        if source not in vp:
            raise CrossCheckError(path, f"case {case.name}: vehicle_parameters.{source} missing",
                                  column=f"vehicle_parameters.{source}")
        if key in preset.parameters and not _same(preset.parameters[key], vp[source]):
            raise CrossCheckError(path, f"case {case.name}: the LT-CAR preset {preset.name!r} has {key} = "
                                        f"{preset.parameters[key]:.6g}, the case's car {car.name!r} {source} = "
                                        f"{float(vp[source]):.6g} (vehicle_parameters.{source}); give the case's "
                                        f"preset or pass --car explicitly",
                                  column=f"vehicle_parameters.{source}")
