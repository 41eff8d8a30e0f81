"""The reference cars: commonroad vehicle parameter sets (vehicles 1, 2, 3 of `vehiclemodels`, or a user's
file with the same fields) and what the harness takes from each.

    load_vehicle("1")            -> ReferenceVehicle of the Ford Escort (commonroad vehicle 1)
    load_vehicle("my_car.yaml")  -> the same from a file (YAML or JSON)

A file holds the fields of `vehiclemodels.parameters_vehicle*` (the commonroad YAML layout: top-level
numbers l, w, m, m_s, ..., T_sb, T_se and the groups `steering` and `longitudinal`); the tire group
`tire` is optional (default: commonroad's parameters_tire.yaml, which its three cars share). Two
optional keys are the harness's own: `name` (the LT-CAR preset and case suffix, default the file's
stem) and `title`. Every field is checked: a missing, unknown or non-numeric one is an error that names
the file and the field.

Everything car-specific of a reference comes from here (`manoeuvre_car`): the body width (ISO 3888-1
cone widths), the wheelbase of the driver's steering feedforward, the MB powertrain and brake limits
(commonroad's acceleration constraint: a_max, v_switch; v_max), the steering-rate clamp and the
driven axle (T_se: the share of the engine torque on the front axle; LT-CAR drives one axle).
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from harness.crosscheck import read_text
from harness.manoeuvres import DEFAULT_CAR, ManoeuvreCar

# commonroad's three passenger cars: id -> (preset name, title)
COMMONROAD_CARS = {1: ("ford_escort", "Ford Escort (commonroad vehicle 1)"),
                   2: ("bmw320i", "BMW 320i (commonroad vehicle 2)"),
                   3: ("vw_vanagon", "VW Vanagon (commonroad vehicle 3)")}
DEFAULT_VEHICLE = 2

# the numeric fields of a commonroad parameter set (vehiclemodels.vehicle_parameters.VehicleParameters)
TOP_FIELDS = ("l", "w", "m", "m_s", "m_uf", "m_ur", "a", "b", "I_Phi_s", "I_y_s", "I_z", "I_xz_s", "K_sf", "K_sdf",
              "K_sr", "K_sdr", "T_f", "T_r", "K_ras", "K_tsf", "K_tsr", "K_rad", "K_zt", "h_cg", "h_raf", "h_rar",
              "h_s", "I_uf", "I_ur", "I_y_w", "K_lt", "R_w", "T_sb", "T_se", "D_f", "D_r", "E_f", "E_r")
GROUP_FIELDS = {"steering": ("min", "max", "v_min", "v_max", "kappa_dot_max", "kappa_dot_dot_max"),
                "longitudinal": ("a_max", "j_max", "j_dot_max", "v_max", "v_min", "v_switch")}
# fields that must be strictly positive (masses, lengths, inertias, stiffnesses the MB model divides by)
POSITIVE = ("l", "w", "m", "m_s", "m_uf", "m_ur", "a", "b", "I_Phi_s", "I_y_s", "I_z", "K_sf", "K_sr", "T_f",
            "T_r", "K_zt", "h_cg", "h_s", "I_y_w", "R_w", "longitudinal.a_max", "longitudinal.v_max",
            "longitudinal.v_switch", "steering.v_max", "steering.max")
HARNESS_KEYS = ("name", "title")
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{0,39}$")


class VehicleFileError(ValueError):
    """A bad vehicle parameter file; the message names the file and the field."""

    def __init__(self, path: str | Path, message: str, field: str | None = None):
        self.path, self.field = Path(path), field
        super().__init__(f"{path}: " + (f"field {field!r}: " if field else "") + message)


@dataclass(frozen=True)
class ReferenceVehicle:
    """A commonroad parameter set with its harness identity."""

    name: str                 # LT-CAR preset name and case suffix (bmw320i: none)
    title: str
    vehicle_id: int | None    # commonroad id, None for a file
    source: str               # "vehiclemodels parameters_vehicle2" or the file path
    source_sha256: str | None
    p: object                 # the vehiclemodels VehicleParameters object

    @property
    def driven_axle(self) -> str:
        return driven_axle(self.p, self.source)

    @property
    def car(self) -> ManoeuvreCar:
        return manoeuvre_car(self.p, self.name, self.source)

    def describe(self) -> dict:
        return {"name": self.name, "title": self.title, "vehicle_id": self.vehicle_id, "source": self.source,
                "source_sha256": self.source_sha256}


def driven_axle(p, source: str = "vehicle") -> str:
    """"front" for T_se = 1 (all engine torque on the front axle), "rear" for T_se = 0; LT-CAR drives one
    axle, so a split drive is refused."""
    t_se = float(p.T_se)
    if t_se == 1.0:
        return "front"
    if t_se == 0.0:
        return "rear"
    raise VehicleFileError(source, f"T_se = {t_se:g} splits the drive between the axles; LT-CAR drives one axle "
                                   f"(T_se must be 0, rear, or 1, front)", "T_se")


def manoeuvre_car(p, name: str, source: str = "vehicle") -> ManoeuvreCar:
    """What the manoeuvres and the driver take from the car (harness.manoeuvres.ManoeuvreCar)."""
    lo = p.longitudinal
    return ManoeuvreCar(name=name, width=float(p.w), wheelbase=round(float(p.a) + float(p.b), 4),
                        drive_a_max=float(lo.a_max), drive_v_switch=float(lo.v_switch), brake_a_max=float(lo.a_max),
                        v_max=float(lo.v_max), max_steer_rate=min(float(p.steering.v_max), -float(p.steering.v_min)),
                        driven_axle=driven_axle(p, source))


def _commonroad(vehicle_id: int) -> ReferenceVehicle:
    import importlib
    mod = importlib.import_module(f"vehiclemodels.parameters_vehicle{vehicle_id}")
    p = getattr(mod, f"parameters_vehicle{vehicle_id}")()
    name, title = COMMONROAD_CARS[vehicle_id]
    return ReferenceVehicle(name, title, vehicle_id, f"vehiclemodels parameters_vehicle{vehicle_id}", None, p)


def _yaml_loader():
    """PyYAML's safe loader with YAML 1.2 floats: commonroad's own files write `10.0e3`, which YAML 1.1
    (PyYAML's default) reads as text."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass
    Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                                 re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$"),
                                 list("-+0123456789."))
    return Loader


def _read_mapping(path: Path) -> dict:
    text = read_text(path, VehicleFileError, encoding="utf-8")
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise VehicleFileError(path, f"not valid JSON: {exc.msg} (line {exc.lineno})") from None
    elif path.suffix.lower() in (".yaml", ".yml"):
        import yaml
        try:
            data = yaml.load(text, Loader=_yaml_loader())
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" (line {mark.line + 1})" if mark is not None else ""
            raise VehicleFileError(path, f"not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    else:
        raise VehicleFileError(path, "a vehicle file must be .yaml, .yml or .json")
    if not isinstance(data, dict):
        raise VehicleFileError(path, "must hold a mapping of commonroad parameter names to values")
    return data


def _number(path: Path, field: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise VehicleFileError(path, f"{value!r} is not a finite number", field)
    return float(value)


def read_vehicle_file(path: str | Path) -> ReferenceVehicle:
    """A commonroad parameter set from a YAML or JSON file (fields: see the module docstring)."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException
    from vehiclemodels.vehicle_parameters import VehicleParameters
    path = Path(path)
    data = _read_mapping(path)
    known = set(TOP_FIELDS) | set(GROUP_FIELDS) | {"tire", "trailer"} | set(HARNESS_KEYS)
    unknown = sorted(k for k in data if k not in known)
    if unknown:
        raise VehicleFileError(path, "unknown field (not a commonroad vehicle parameter)", str(unknown[0]))
    values: dict = {}
    for key in TOP_FIELDS:
        if key not in data:
            raise VehicleFileError(path, "missing", key)
        values[key] = _number(path, key, data[key])
    for group, keys in GROUP_FIELDS.items():
        sub = data.get(group)
        if not isinstance(sub, dict):
            raise VehicleFileError(path, "missing or not a mapping" if sub is None else "must be a mapping", group)
        bad = sorted(k for k in sub if k not in keys)
        if bad:
            raise VehicleFileError(path, "unknown field", f"{group}.{bad[0]}")
        values[group] = {}
        for k in keys:
            if k not in sub:
                raise VehicleFileError(path, "missing", f"{group}.{k}")
            values[group][k] = _number(path, f"{group}.{k}", sub[k])
    for key in POSITIVE:
        v = values[key] if "." not in key else values[key.split(".")[0]][key.split(".")[1]]
        if not v > 0:
            raise VehicleFileError(path, f"must be positive, got {v:g}", key)
    if abs(values["m_s"] + values["m_uf"] + values["m_ur"] - values["m"]) > 1e-6 * values["m"]:
        raise VehicleFileError(path, f"m = {values['m']:g} kg is not m_s + m_uf + m_ur = "
                                     f"{values['m_s'] + values['m_uf'] + values['m_ur']:g} kg", "m")
    for key in ("T_sb", "T_se"):
        if not 0.0 <= values[key] <= 1.0:
            raise VehicleFileError(path, f"a torque split must lie in [0, 1], got {values[key]:g}", key)
    if values["longitudinal"]["v_switch"] >= values["longitudinal"]["v_max"]:
        raise VehicleFileError(path, "must be below longitudinal.v_max", "longitudinal.v_switch")
    conf = [OmegaConf.structured(VehicleParameters), OmegaConf.create(values)]
    tire_default = OmegaConf.load(Path(__import__("vehiclemodels").__file__).parent / "parameters" / "parameters_tire.yaml")
    conf.append(tire_default)
    if "tire" in data:
        if not isinstance(data["tire"], dict):
            raise VehicleFileError(path, "must be a mapping of commonroad tire parameters", "tire")
        for k, v in data["tire"].items():
            _number(path, f"tire.{k}", v)
        conf.append(OmegaConf.create({"tire": data["tire"]}))
    try:
        p = OmegaConf.to_object(OmegaConf.merge(*conf))
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None)
        raise VehicleFileError(path, f"not accepted by commonroad's parameter layout: {exc.msg if hasattr(exc, 'msg') else exc}",
                               str(key) if key else None) from None
    name = data.get("name", re.sub(r"[^a-z0-9_]", "_", path.stem.lower()))
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise VehicleFileError(path, f"{name!r}: lower-case letters, digits and '_', starting with a letter "
                                     f"(at most 40)", "name")
    if name == DEFAULT_CAR.name:
        raise VehicleFileError(path, f"{name!r} is the name of commonroad vehicle 2's preset; choose another", "name")
    title = data.get("title", f"{name} (parameter file {path.name})")
    if not isinstance(title, str):
        raise VehicleFileError(path, "must be text", "title")
    vehicle = ReferenceVehicle(name, title, None, str(path), hashlib.sha256(path.read_bytes()).hexdigest(), p)
    manoeuvre_car(p, name, str(path))  # checks the derived limits and the driven axle (a T_se split is refused)
    return vehicle


def load_vehicle(spec: str | int | None = None) -> ReferenceVehicle:
    """Vehicle 1, 2 or 3 of commonroad (as int or text), or a parameter file's path; default vehicle 2."""
    if spec is None:
        spec = DEFAULT_VEHICLE
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        vid = int(spec)
        if vid not in COMMONROAD_CARS:
            raise ValueError(f"unknown commonroad vehicle {vid}: choose 1 (Ford Escort), 2 (BMW 320i), 3 (VW Vanagon) "
                             f"or give a parameter file (YAML or JSON)")
        return _commonroad(vid)
    return read_vehicle_file(spec)


def vehicle_of_car(name: str) -> ReferenceVehicle:
    """The commonroad vehicle whose preset is `name` (ford_escort, bmw320i, vw_vanagon)."""
    for vid, (n, _) in COMMONROAD_CARS.items():
        if n == name:
            return _commonroad(vid)
    raise ValueError(f"car {name!r} is not one of commonroad's ({', '.join(n for n, _ in COMMONROAD_CARS.values())}); "
                     f"give its parameter file with --vehicle FILE")


def vehicle_for_cases(names, vehicle: str | None) -> str:
    """The --vehicle of `reference --case NAME ...`: the one given, else the commonroad vehicle a name's car
    suffix names (dlc_080_ford_escort: "1"), else "2" (the BMW, whose cases have no suffix). A name with a car
    suffix must be the case that vehicle writes (a bare manoeuvre name is that manoeuvre for the vehicle);
    ValueError otherwise, naming the case."""
    from harness.manoeuvres import case_name, split_case_name
    split = [(n, *split_case_name(n)) for n in names]
    if vehicle is None:
        known = {load_vehicle(k).car.name: k for k in ("1", "2", "3")}
        named = {known.get(sfx, sfx) if sfx is not None else "2" for _, _, sfx in split} or {"2"}
        unknown = sorted(v for v in named if v not in ("1", "2", "3"))
        if unknown:
            raise ValueError(f"--case: car suffix {unknown[0]!r} is not one of the commonroad vehicles "
                             f"({', '.join(k for k in known if k != 'bmw320i')}; the BMW's cases have no suffix): "
                             "give its vehicle file with --vehicle")
        if len(named) > 1:
            raise ValueError("--case: the names ask for different vehicles; generate them in separate calls")
        vehicle = named.pop()
    car = load_vehicle(vehicle).car
    for n, base, suffix in split:
        if suffix is not None and case_name(base, car) != n:
            raise ValueError(f"--case {n}: vehicle {vehicle} ({car.name}) drives it as {case_name(base, car)}; "
                             "give the vehicle whose car the name's suffix is (or the name of its case)")
    return vehicle
