"""Named car parameter sets (Appendix A) and user parameter files.

A parameter set maps FMU parameter names to values. Presets live in
harness/data/car_presets.json; a user file (README, "Your car") is a JSON object with the same
`parameters` (and optional `driven_axle`, `description`) fields, or a flat name->value map. It gives every
parameter of the equations (MODEL_PARAMETERS: the body's 7 and the 28 tire coefficients), or names a preset
to start from (`"base": "sports"`) whose values it then overrides; the FMU's settings (SETTINGS) are
optional. An unknown name, a missing parameter or a value that is not a finite number is refused with the
file named.
"""
from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PRESET_FILE = Path(__file__).resolve().parent / "data" / "car_presets.json"
DRIVEN_AXLES = ("front", "rear")
REQUIRED_PARAMETERS = ("m", "a", "b", "h", "I_zz", "I_xz", "g")
# Appendix A's coefficients of one tire, as the FMU names them with the axle's suffix
TIRE_COEFFICIENT_NAMES = ("d_x", "c_x", "b_x", "e_x", "c_xbeta", "r_bx1", "r_bx2",
                          "d_y", "c_y", "b_y", "e_y", "c_ykappa", "r_by1", "r_by2")
TIRE_PARAMETERS = tuple(f"{c}_{axle}" for axle in ("front", "rear") for c in TIRE_COEFFICIENT_NAMES)
MODEL_PARAMETERS = REQUIRED_PARAMETERS + TIRE_PARAMETERS
# the FMU's other parameters: thresholds of its refusals, the variant, the integrator's settings
SETTINGS = ("v_min", "det_tolerance", "cs_rel_tol", "cs_max_step", "variant", "loss_function_form")
_NOT_PARAMETERS = ("description", "driven_axle", "inertia_tensor", "base")


@dataclass(frozen=True)
class CarPreset:
    name: str
    description: str
    driven_axle: str
    parameters: dict[str, float] = field(default_factory=dict)

    def with_parameters(self, **overrides: float) -> "CarPreset":
        return CarPreset(self.name, self.description, self.driven_axle, {**self.parameters, **overrides})


FITTED_DIR = PRESET_FILE.parent / "fitted"  # presets written by `python -m harness fit-tires`


def _all_presets() -> dict[str, Any]:
    data = json.loads(PRESET_FILE.read_text())
    presets = {k: v for k, v in data.items() if not k.startswith("_")}
    for path in sorted(FITTED_DIR.glob("*.json")) if FITTED_DIR.is_dir() else ():
        if path.stem not in presets:
            try:
                presets[path.stem] = json.loads(path.read_text())
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: not valid JSON ({exc})") from None
    return presets


def preset_names() -> list[str]:
    return sorted(_all_presets())


def _validated(source: str, name: str, entry: dict[str, Any], presets: dict[str, Any] | None = None) -> CarPreset:
    params = entry.get("parameters", entry)
    if not isinstance(params, dict):
        raise ValueError(f"{source}: 'parameters' must be an object of name: number")
    clean: dict[str, float] = {}
    for key, value in params.items():
        if key in _NOT_PARAMETERS:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
            raise ValueError(f"{source}: field {key!r} = {value!r} is not a finite number")
        clean[key] = float(value)
    axle = entry.get("driven_axle")
    base = entry.get("base")
    if base is not None:   # a preset to start from: the file's values override it
        if presets is None or not isinstance(base, str) or base not in presets:
            choices = ", ".join(sorted(presets or {}))
            raise ValueError(f"{source}: base {base!r} is not a car preset (choose one of {choices})")
        start = _validated(f"{PRESET_FILE} [{base}]", base, presets[base])
        clean = {**start.parameters, **clean}
        axle = start.driven_axle if axle is None else axle
    missing = [k for k in REQUIRED_PARAMETERS if k not in clean]
    if missing:
        raise ValueError(f"{source}: missing field(s) {', '.join(missing)}")
    axle = "rear" if axle is None else axle
    if axle not in DRIVEN_AXLES:
        raise ValueError(f"{source}: driven_axle must be 'front' or 'rear', got {axle!r}")
    unknown = [k for k in clean if k not in MODEL_PARAMETERS and k not in SETTINGS]
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(k, MODEL_PARAMETERS + SETTINGS, n=1)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        plural = "s" if len(hints) > 1 else ""
        raise ValueError(f"{source}: unknown parameter{plural} {', '.join(hints)}: a car file takes the model's "
                         f"parameters ({', '.join(REQUIRED_PARAMETERS)}, the tire coefficients such as d_y_front) "
                         f"and the FMU's settings ({', '.join(SETTINGS)})")
    tires = [k for k in TIRE_PARAMETERS if k not in clean]
    if tires:
        shown = ", ".join(tires[:6]) + (f" and {len(tires) - 6} more" if len(tires) > 6 else "")
        raise ValueError(f"{source}: missing tire coefficient(s) {shown}: give all 28 (14 per axle, Appendix A) "
                         "or start from a preset with \"base\": \"sports\" (its values for the ones not given)")
    return CarPreset(name, str(entry.get("description", name)), axle, clean)


def load_preset(name: str) -> CarPreset:
    presets = _all_presets()
    if name not in presets:
        raise ValueError(f"unknown car {name!r}: choose one of {', '.join(sorted(presets))} or give a parameter file")
    source = FITTED_DIR / f"{name}.json" if (FITTED_DIR / f"{name}.json").is_file() else f"{PRESET_FILE} [{name}]"
    return _validated(str(source), name, presets[name])


def load_parameter_file(path: str | Path) -> CarPreset:
    path = Path(path)
    try:
        entry = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: parameter file not found") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(entry, dict):
        raise ValueError(f"{path}: must hold a JSON object")
    return _validated(str(path), path.stem, entry, _all_presets())


def resolve_car(car: str) -> CarPreset:
    """A preset name or the path of a parameter file."""
    if car in _all_presets():
        return load_preset(car)
    if car.endswith(".json") or Path(car).exists():
        return load_parameter_file(car)
    return load_preset(car)  # raises with the list of names
