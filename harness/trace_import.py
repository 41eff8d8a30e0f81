"""Import a vehicle trace (a CSV from any tool) into the FMI cross-check layout of a reference case.

`import_trace(trace, mapping, out)` reads the trace's columns named by a mapping file, converts units,
frame and reference point to the LT-CAR FMU's conventions (docs/model.md: north-east-down, body
forward-right-down at the rear contact point, right turns positive, axle loads positive N), resamples,
computes station and lateral offset of the rear contact point along a path, and writes
`<case>_in.csv`, `<case>_ref.csv`, `<case>_ref.opt`, `ReadMe.md` and `provenance.json` into the case
folder, all at once (a reader sees the old folder or the new one, never part of one).

Mapping file (JSON object; docs/trace-import.md has a worked example):

    {
      "description": "free text, copied to ReadMe.md",                          (optional)
      "csv": {"delimiter": ",", "decimal": ".", "header_row": 1, "skip_rows": 0},   (optional)
      "frame": "ISO8855" | "SAE_J670" | "NED",                                 (required)
      "reference_point": "centre_of_mass" | "rear_axle" | "front_axle"
                         | {"ahead_of_rear_axle": 0.9},                         (required, metres)
      "car": {"a": 1.156, "b": 1.423, "wheelbase": 2.579},                      (as needed, metres)
      "time": {"column": "t", "unit": "ms"},                                    (required)
      "signals": {
        "<signal>": {"column": "name", "unit": "deg",
                     "scale": 1.0, "offset": 0.0, "sign": 1},                  (scale/offset/sign optional)
        ...
      },
      "resample": {"step": 0.01 | "as_is", "method": "linear",
                   "start_time": 0.0, "stop_time": 10.0, "shift_to_zero": false},   (optional)
      "path": "own" | {"manoeuvre": "dlc_080"}
              | {"file": "centre.csv", "x": {"column": .., "unit": ..}, "y": {...}},  (optional)
      "options": {"RelTol": 1e-6, "StepSize": 0.01}                             (optional)
    }

Signals: delta, kappa_front, kappa_rear (the FMU inputs), x, y, psi, v_x, v_y, psi_dot, load_front,
load_rear (the reference), and optionally station, lateral_offset (if the trace has them, of the rear
contact point, so only with reference_point rear_axle; then no "path"). Each value in SI is
`sign * unit_factor * (scale * raw + offset)` (scale and offset act in the column's own unit, e.g.
`"scale": 0.0625` for a steering-wheel angle with ratio 16), then the frame and the reference point
are converted. Other forms of an entry:

- `{"constant": 0.0, "unit": "1"}` for an input the trace does not have (e.g. kappa_front of a
  rear-driven car rolling freely).
- loads per wheel: `{"columns": ["Fz_FL", "Fz_FR"], "unit": "kN"}` (summed per axle).
- slips per wheel: `{"columns": ["s_FL", "s_FR"], "unit": "%", "combine": "mean" | "load_weighted"}`
  (load_weighted: weights are the same axle's per-wheel loads clipped at 0, as the commonroad
  reference does; needs that load given per wheel with as many columns).
- slips derived from wheel speeds: `{"wheel_speed": ["w_RL", "w_RR"], "unit": "rpm", "radius": 0.344,
  "track": 1.364}` (left wheel first; kappa = (R omega - u) / u per wheel with u the wheel centre's
  speed along the wheel's heading from v_x, v_y, psi_dot and delta; the axle's value is the mean).

Units (case-insensitive): time s ms us min h; length m mm cm km in ft mi; angle rad mrad deg;
angular rate rad/s deg/s rpm rev/s; speed m/s km/h kph mph ft/s knot; acceleration m/s^2 g;
force N kN daN lbf kgf; dimensionless 1 - % (percent) per_mille. A unit of another dimension than the
signal's is refused.

Frames: the trace's spatial X axis is taken as the FMU's north axis. ISO 8855 (x forward, y left, z up,
yaw and steering positive left) flips the sign of y, psi, v_y, psi_dot, delta and lateral_offset;
SAE J670 (x forward, y right, z down) and NED are the FMU's axes. Axle loads are read as magnitudes
in compression in every frame (a tool that writes SAE tire forces F_z < 0 needs `"sign": -1`); slips
are positive in traction in every frame.

Reference point: the point the trace's positions and velocities belong to, at distance d ahead of the
rear axle on the body x axis: centre_of_mass d = b, front_axle d = wheelbase (a + b), rear_axle d = 0.
The rear contact point is R = P - d (cos psi, sin psi), v_y,R = v_y,P - d psi_dot, v_x,R = v_x,P
(rigid yaw-plane body; roll and pitch ignored). `car` gives a, b and/or wheelbase (two of them fix
the third); one the shift needs and the mapping lacks is refused.

Resampling: `"step": "as_is"` (default) keeps the trace's samples from StartTime to StopTime; a number
(seconds) resamples every signal by linear interpolation onto StartTime + k step. start_time/stop_time
(seconds, trace time) default to the trace's first/last sample; `shift_to_zero` makes StartTime 0.
Headings are unwrapped (a jump of more than pi between samples is taken as a wrap) before any
interpolation.

Path (station, lateral offset of the rear contact point, lateral offset positive right):
- "own" (default): the imported trajectory itself, station its chord length from the first sample,
  lateral offset 0 (what the closed loop drives for a case that is not a harness manoeuvre);
- {"manoeuvre": NAME}: the centre line of a harness manoeuvre (harness/manoeuvres.py), projected as
  the reference generator projects it;
- {"file": ..., "x": .., "y": ..}: a centre line given as points in the trace's frame and units (a CSV
  with a header row), station its arc length from its first point.

Missing signals: every FMU input and reference signal must be mapped (an input may be a constant).
In particular axle loads are required: the cross-check layout compares them, and inventing them (e.g.
static loads) would make the validation judge the model against numbers nobody measured; the import
refuses with a message naming the missing signal.

Errors raise `TraceImportError` (a ValueError) naming the file and, where they apply, the mapping entry,
the trace column and the row (row N is line N of the file).
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from harness import crosscheck

# ------------------------------------------------------------------------------------------- units

G0 = 9.80665  # standard gravity [m/s^2]
LBF = 4.4482216152605  # pound-force [N]

# unit (lower case, no spaces) -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0), "sec": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
    "min": ("time", 60.0), "h": ("time", 3600.0),
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2), "km": ("length", 1e3),
    "in": ("length", 0.0254), "ft": ("length", 0.3048), "mi": ("length", 1609.344),
    "rad": ("angle", 1.0), "mrad": ("angle", 1e-3), "deg": ("angle", math.pi / 180.0),
    "°": ("angle", math.pi / 180.0),
    "rad/s": ("angular_rate", 1.0), "deg/s": ("angular_rate", math.pi / 180.0),
    "°/s": ("angular_rate", math.pi / 180.0), "rpm": ("angular_rate", 2.0 * math.pi / 60.0),
    "rev/min": ("angular_rate", 2.0 * math.pi / 60.0), "rev/s": ("angular_rate", 2.0 * math.pi),
    "m/s": ("speed", 1.0), "km/h": ("speed", 1.0 / 3.6), "kph": ("speed", 1.0 / 3.6),
    "kmh": ("speed", 1.0 / 3.6), "mph": ("speed", 0.44704), "ft/s": ("speed", 0.3048),
    "knot": ("speed", 1852.0 / 3600.0),
    "m/s2": ("acceleration", 1.0), "g": ("acceleration", G0),
    "n": ("force", 1.0), "kn": ("force", 1e3), "dan": ("force", 10.0), "lbf": ("force", LBF),
    "kgf": ("force", G0),
    "1": ("dimensionless", 1.0), "-": ("dimensionless", 1.0), "": ("dimensionless", 1.0),
    "none": ("dimensionless", 1.0), "%": ("dimensionless", 1e-2), "percent": ("dimensionless", 1e-2),
    "per_mille": ("dimensionless", 1e-3), "‰": ("dimensionless", 1e-3),
}

INPUT_SIGNALS: tuple[str, ...] = ("delta", "kappa_front", "kappa_rear")
STATE_SIGNALS: tuple[str, ...] = ("x", "y", "psi", "v_x", "v_y", "psi_dot")
LOAD_SIGNALS: tuple[str, ...] = ("load_front", "load_rear")
PATH_SIGNALS: tuple[str, ...] = ("station", "lateral_offset")
REQUIRED_SIGNALS: tuple[str, ...] = INPUT_SIGNALS + STATE_SIGNALS + LOAD_SIGNALS
SIGNAL_DIMENSION: dict[str, str] = {
    "time": "time", "delta": "angle", "kappa_front": "dimensionless", "kappa_rear": "dimensionless",
    "x": "length", "y": "length", "psi": "angle", "v_x": "speed", "v_y": "speed",
    "psi_dot": "angular_rate", "load_front": "force", "load_rear": "force",
    "station": "length", "lateral_offset": "length",
}
# signals whose sign flips between a z-up (ISO 8855) and a z-down (SAE J670, NED) frame
LATERAL_SIGNALS: frozenset[str] = frozenset({"y", "psi", "v_y", "psi_dot", "delta", "lateral_offset"})

FRAMES: dict[str, str] = {"iso8855": "ISO 8855", "iso": "ISO 8855", "saej670": "SAE J670", "sae": "SAE J670",
                          "ned": "NED", "fmu": "NED"}
REFERENCE_POINTS: dict[str, str] = {
    "centreofmass": "centre_of_mass", "centerofmass": "centre_of_mass", "com": "centre_of_mass",
    "cog": "centre_of_mass", "cg": "centre_of_mass", "rearaxle": "rear_axle", "rearcontactpoint": "rear_axle",
    "frontaxle": "front_axle",
}
MAPPING_KEYS = frozenset({"description", "csv", "frame", "reference_point", "car", "time", "signals", "resample",
                          "path", "options", "_comment", "notes"})
DEFAULT_RELTOL = 1e-6


class TraceImportError(ValueError):
    """Bad trace, mapping or output; the message names the file and where applicable the mapping entry,
    the trace column and the row (row N is line N of the file)."""

    def __init__(self, file: str | Path, message: str, entry: str | None = None, column: str | None = None,
                 row: int | None = None):
        self.file, self.entry, self.column, self.row = str(file), entry, column, row
        where = [self.file]
        if entry is not None:
            where.append(f"entry '{entry}'")
        if column is not None:
            where.append(f"column '{column}'")
        if row is not None:
            where.append(f"row {row}")
        super().__init__(f"{', '.join(where)}: {' '.join(message.split())}")


def unit_key(unit: str) -> str:
    return str(unit).strip().lower().replace(" ", "").replace("^", "").replace("²", "2").replace("*", ".")


def unit_factor(unit: Any, dimension: str, file: Path, entry: str, column: str | None) -> float:
    """Factor from `unit` to SI, refusing an unknown unit or one of another dimension."""
    if not isinstance(unit, str):
        raise TraceImportError(file, f"'unit' must be a string such as {_units_of(dimension)}, got {unit!r}",
                               entry=entry, column=column)
    found = UNITS.get(unit_key(unit))
    if found is None:
        raise TraceImportError(file, f"unknown unit {unit!r}; {dimension.replace('_', ' ')} units are "
                                     f"{_units_of(dimension)}", entry=entry, column=column)
    if found[0] != dimension:
        raise TraceImportError(file, f"unit {unit!r} is a {found[0].replace('_', ' ')} unit, but {entry} needs "
                                     f"{_article(dimension)} {dimension.replace('_', ' ')} unit ({_units_of(dimension)})",
                               entry=entry, column=column)
    return found[1]


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def _units_of(dimension: str) -> str:
    return ", ".join(u or "''" for u, (d, _) in UNITS.items() if d == dimension)


# ----------------------------------------------------------------------------------------- mapping


@dataclass
class SignalSpec:
    """How one FMU signal is read from the trace."""

    name: str
    kind: str                       # "column" | "columns" | "constant" | "wheel_speed"
    columns: list[str]
    factor: float                   # unit to SI
    unit: str
    scale: float = 1.0
    offset: float = 0.0
    sign: float = 1.0
    constant: float = 0.0
    combine: str = "sum"            # for "columns": "sum" (loads), "mean" or "load_weighted" (slips)
    radius: float = 0.0             # wheel_speed
    track: float = 0.0

    def describe(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "unit": self.unit, "to_si_factor": self.factor}
        if self.kind == "constant":
            d["value"] = self.constant
        else:
            d["columns" if len(self.columns) > 1 or self.kind != "column" else "column"] = \
                self.columns if len(self.columns) > 1 or self.kind != "column" else self.columns[0]
        if self.kind == "columns":
            d["combine"] = self.combine
        if self.kind == "wheel_speed":
            d.update(radius_m=self.radius, track_m=self.track)
        d.update(scale=self.scale, offset=self.offset, sign=self.sign)
        return d


@dataclass
class TraceMapping:
    path: Path
    raw: dict[str, Any]
    sha256: str
    frame: str
    reference_point: str
    distance: float                  # of the reference point ahead of the rear axle [m]
    time: SignalSpec
    signals: dict[str, SignalSpec]
    delimiter: str = ","
    decimal: str = "."
    header_row: int = 1
    skip_rows: int = 0
    step: float | None = None        # None: as is
    start_time: float | None = None
    stop_time: float | None = None
    shift_to_zero: bool = False
    path_kind: str = "own"           # "own" | "manoeuvre" | "file" | "columns"
    path_manoeuvre: str | None = None
    path_file: Path | None = None
    path_x: SignalSpec | None = None
    path_y: SignalSpec | None = None
    options: dict[str, float] = field(default_factory=dict)
    description: str = ""
    car: dict[str, float] = field(default_factory=dict)   # a, b, wheelbase [m] as given (or implied)

    def frame_sign(self, signal: str) -> float:
        return -1.0 if self.frame == "ISO 8855" and signal in LATERAL_SIGNALS else 1.0


def _number(file: Path, entry: str, value: Any, what: str, positive: bool = False, nonzero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TraceImportError(file, f"{what} must be a finite number, got {value!r}", entry=entry)
    if positive and value <= 0:
        raise TraceImportError(file, f"{what} must be positive, got {value!r}", entry=entry)
    if nonzero and value == 0:
        raise TraceImportError(file, f"{what} must not be zero", entry=entry)
    return float(value)


def _column_name(file: Path, entry: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise TraceImportError(file, f"a column must be named by a non-empty string, got {value!r}", entry=entry)
    return value.strip()


def _signal_spec(file: Path, name: str, spec: Any, car: Mapping[str, float]) -> SignalSpec:
    entry = f"signals.{name}" if name != "time" else "time"
    if not isinstance(spec, dict):
        raise TraceImportError(file, "must be an object such as {\"column\": \"...\", \"unit\": \"...\"}, "
                                     f"got {spec!r}", entry=entry)
    allowed = {"column", "columns", "unit", "scale", "offset", "sign", "constant", "combine", "wheel_speed",
               "radius", "track", "_comment"}
    extra = sorted(set(spec) - allowed)
    if extra:
        raise TraceImportError(file, f"unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(allowed))}",
                               entry=entry)
    forms = [k for k in ("column", "columns", "constant", "wheel_speed") if k in spec]
    if len(forms) != 1:
        raise TraceImportError(file, "needs exactly one of 'column', 'columns', 'constant', 'wheel_speed'"
                                     + (f", got {', '.join(forms)}" if forms else ""), entry=entry)
    kind = forms[0]
    dimension = SIGNAL_DIMENSION[name]
    if kind == "wheel_speed":
        if not name.startswith("kappa_"):
            raise TraceImportError(file, "'wheel_speed' derives a slip; only kappa_front/kappa_rear take it",
                                   entry=entry)
        dimension = "angular_rate"
    if "unit" not in spec:
        raise TraceImportError(file, f"missing 'unit' (a {dimension.replace('_', ' ')} unit: "
                                     f"{_units_of(dimension)})", entry=entry)
    columns: list[str] = []
    if kind == "column":
        columns = [_column_name(file, entry, spec["column"])]
    elif kind in ("columns", "wheel_speed"):
        cols = spec[kind]
        if not isinstance(cols, list) or not cols:
            raise TraceImportError(file, f"'{kind}' must be a non-empty list of column names", entry=entry)
        columns = [_column_name(file, entry, c) for c in cols]
        if kind == "wheel_speed" and len(columns) != 2:
            raise TraceImportError(file, "'wheel_speed' takes two columns, the axle's left and right wheel",
                                   entry=entry)
    factor = unit_factor(spec["unit"], dimension, file, entry, columns[0] if columns else None)
    s = SignalSpec(name=name, kind=kind, columns=columns, factor=factor, unit=str(spec["unit"]))
    if "scale" in spec:
        s.scale = _number(file, entry, spec["scale"], "'scale'", nonzero=True)
    if "offset" in spec:
        s.offset = _number(file, entry, spec["offset"], "'offset'")
    if "sign" in spec:
        if spec["sign"] not in (1, -1) or isinstance(spec["sign"], bool):
            raise TraceImportError(file, f"'sign' must be 1 or -1, got {spec['sign']!r}", entry=entry)
        s.sign = float(spec["sign"])
    if kind == "constant":
        if name not in INPUT_SIGNALS:
            raise TraceImportError(file, f"only an input ({', '.join(INPUT_SIGNALS)}) may be a constant; "
                                         f"{name} is reference data and must come from the trace", entry=entry)
        s.constant = _number(file, entry, spec["constant"], "'constant'")
    if kind == "columns":
        if name.startswith("load_"):
            default, allowed_comb = "sum", ("sum",)
        elif name.startswith("kappa_"):
            default, allowed_comb = "mean", ("mean", "load_weighted")
        else:
            raise TraceImportError(file, "'columns' (per wheel) applies to loads and slips only; give one "
                                         "'column'", entry=entry)
        s.combine = spec.get("combine", default)
        if s.combine not in allowed_comb:
            raise TraceImportError(file, f"'combine' must be one of {', '.join(allowed_comb)}, got {s.combine!r}",
                                   entry=entry)
    elif "combine" in spec:
        raise TraceImportError(file, "'combine' applies to per-wheel 'columns' only", entry=entry)
    if kind == "wheel_speed":
        for key in ("radius", "track"):
            if key not in spec:
                raise TraceImportError(file, f"a slip derived from wheel speeds needs '{key}' (metres)", entry=entry)
        s.radius = _number(file, entry, spec["radius"], "'radius'", positive=True)
        s.track = _number(file, entry, spec["track"], "'track'", positive=True)
        if name == "kappa_front" and "wheelbase" not in car:
            raise TraceImportError(file, "a front slip derived from wheel speeds needs the car's wheelbase "
                                         "(car.wheelbase, or car.a and car.b)", entry=entry)
    elif "radius" in spec or "track" in spec:
        raise TraceImportError(file, "'radius'/'track' apply to 'wheel_speed' only", entry=entry)
    return s


def _car(file: Path, car: Any) -> dict[str, float]:
    if car is None:
        return {}
    if not isinstance(car, dict):
        raise TraceImportError(file, f"must be an object with a, b and/or wheelbase in metres, got {car!r}",
                               entry="car")
    out: dict[str, float] = {}
    for key, value in car.items():
        if key in ("a", "b", "wheelbase"):
            out[key] = _number(file, f"car.{key}", value, key, positive=True)
        elif key not in ("name", "_comment"):
            raise TraceImportError(file, f"unknown key {key!r}; expected a, b, wheelbase, name", entry="car")
    if "wheelbase" not in out and "a" in out and "b" in out:
        out["wheelbase"] = out["a"] + out["b"]
    if "b" not in out and "a" in out and "wheelbase" in out:
        out["b"] = out["wheelbase"] - out["a"]
    if "a" in out and "b" in out and abs(out["a"] + out["b"] - out["wheelbase"]) > 1e-9 * out["wheelbase"]:
        raise TraceImportError(file, f"a + b = {out['a'] + out['b']} m disagrees with wheelbase "
                                     f"{out['wheelbase']} m", entry="car")
    if "b" in out and not 0 < out["b"] < out.get("wheelbase", math.inf):
        raise TraceImportError(file, f"b = {out['b']} m must lie between 0 and the wheelbase", entry="car")
    return out


def _reference_point(file: Path, spec: Any, car: Mapping[str, float]) -> tuple[str, float]:
    if isinstance(spec, dict):
        if set(spec) != {"ahead_of_rear_axle"}:
            raise TraceImportError(file, "an object form must be {\"ahead_of_rear_axle\": metres}, got "
                                         f"{sorted(spec)}", entry="reference_point")
        d = _number(file, "reference_point", spec["ahead_of_rear_axle"], "ahead_of_rear_axle")
        return "ahead_of_rear_axle", d
    if not isinstance(spec, str):
        raise TraceImportError(file, f"must be centre_of_mass, rear_axle, front_axle or "
                                     f"{{\"ahead_of_rear_axle\": metres}}, got {spec!r}", entry="reference_point")
    point = REFERENCE_POINTS.get(spec.lower().replace("_", "").replace(" ", "").replace("-", ""))
    if point is None:
        raise TraceImportError(file, f"unknown reference point {spec!r}; expected centre_of_mass, rear_axle, "
                                     f"front_axle or {{\"ahead_of_rear_axle\": metres}}", entry="reference_point")
    if point == "rear_axle":
        return point, 0.0
    need = "b" if point == "centre_of_mass" else "wheelbase"
    if need not in car:
        what = "b (centre of mass to rear axle)" if need == "b" else "wheelbase (or a and b)"
        raise TraceImportError(file, f"positions at the {point.replace('_', ' ')} need the car geometry "
                                     f"car.{what} to move them to the rear contact point", entry="car")
    return point, car[need]


def load_mapping(path: str | Path) -> TraceMapping:
    """Reads and checks a mapping file (schema: the module docstring)."""
    path = Path(path)
    try:
        data_bytes = path.read_bytes()
    except FileNotFoundError:
        raise TraceImportError(path, "mapping file not found") from None
    except OSError as exc:
        raise TraceImportError(path, f"cannot read the mapping file ({exc.strerror})") from None
    try:
        raw = json.loads(data_bytes.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise TraceImportError(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise TraceImportError(path, f"not valid JSON: {exc.msg} (column {exc.colno})", row=exc.lineno) from None
    if not isinstance(raw, dict):
        raise TraceImportError(path, f"must hold a JSON object, got {type(raw).__name__}")
    extra = sorted(set(raw) - MAPPING_KEYS)
    if extra:
        raise TraceImportError(path, f"unknown key(s) {', '.join(extra)}; expected "
                                     f"{', '.join(sorted(MAPPING_KEYS - {'_comment', 'notes'}))}", entry=extra[0])
    for key in ("frame", "reference_point", "time", "signals"):
        if key not in raw:
            raise TraceImportError(path, f"missing required key '{key}'", entry=key)
    frame_raw = raw["frame"]
    frame = FRAMES.get(str(frame_raw).lower().replace(" ", "").replace("_", "").replace("-", "")) \
        if isinstance(frame_raw, str) else None
    if frame is None:
        raise TraceImportError(path, f"unknown frame {frame_raw!r}; expected ISO8855, SAE_J670 or NED", entry="frame")
    car = _car(path, raw.get("car"))
    point, distance = _reference_point(path, raw["reference_point"], car)
    time = _signal_spec(path, "time", raw["time"], car)
    if time.kind != "column":
        raise TraceImportError(path, "time must come from one 'column'", entry="time")
    if time.sign != 1.0 or time.scale <= 0:
        raise TraceImportError(path, "time takes neither a negative 'sign' nor a negative 'scale' (it must "
                                     "increase as the trace's time column does)", entry="time")
    signals_raw = raw["signals"]
    if not isinstance(signals_raw, dict):
        raise TraceImportError(path, "must map FMU signal names to column specifications", entry="signals")
    known = REQUIRED_SIGNALS + PATH_SIGNALS
    unknown = [s for s in signals_raw if s not in known and not s.startswith("_")]
    if unknown:
        raise TraceImportError(path, f"unknown signal {unknown[0]!r}; the FMU signals are {', '.join(known)}",
                               entry=f"signals.{unknown[0]}")
    missing = [s for s in REQUIRED_SIGNALS if s not in signals_raw]
    if missing:
        hint = (" (axle loads are required: the cross-check compares them, and the import does not invent them; "
                "give them per axle with 'column' or per wheel with 'columns')" if missing[0] in LOAD_SIGNALS else
                " (an input the trace lacks may be given as {\"constant\": value, \"unit\": ...})"
                if missing[0] in INPUT_SIGNALS else "")
        raise TraceImportError(path, f"no mapping for signal(s) {', '.join(missing)}{hint}",
                               entry=f"signals.{missing[0]}")
    signals = {s: _signal_spec(path, s, spec, car) for s, spec in signals_raw.items() if not s.startswith("_")}
    for s in ("kappa_front", "kappa_rear"):
        spec = signals[s]
        if spec.kind == "columns" and spec.combine == "load_weighted":
            load = signals["load_" + s.split("_")[1]]
            if load.kind != "columns" or len(load.columns) != len(spec.columns):
                raise TraceImportError(path, f"'load_weighted' needs {load.name} per wheel ('columns') with "
                                             f"{len(spec.columns)} columns, one per slip column",
                                       entry=f"signals.{s}")
    m = TraceMapping(path=path, raw=raw, sha256=hashlib.sha256(data_bytes).hexdigest(), frame=frame,
                     reference_point=point, distance=distance, time=time, signals=signals,
                     description=str(raw.get("description", "")), car=car)
    _csv_options(m, raw.get("csv", {}))
    _resample_options(m, raw.get("resample", {}))
    _path_options(m, raw.get("path", "own"), car)
    _output_options(m, raw.get("options", {}))
    return m


def _csv_options(m: TraceMapping, spec: Any) -> None:
    if not isinstance(spec, dict):
        raise TraceImportError(m.path, "must be an object", entry="csv")
    for key, value in spec.items():
        if key == "delimiter":
            if not isinstance(value, str) or len(value) != 1 or value in "\"\r\n":
                raise TraceImportError(m.path, f"delimiter must be one character, got {value!r}", entry="csv.delimiter")
            m.delimiter = value
        elif key == "decimal":
            if value not in (".", ","):
                raise TraceImportError(m.path, f"decimal must be '.' or ',', got {value!r}", entry="csv.decimal")
            m.decimal = value
        elif key in ("header_row", "skip_rows"):
            if isinstance(value, bool) or not isinstance(value, int) or value < (1 if key == "header_row" else 0):
                raise TraceImportError(m.path, f"{key} must be an integer >= {1 if key == 'header_row' else 0}, "
                                               f"got {value!r}", entry=f"csv.{key}")
            setattr(m, key, value)
        else:
            raise TraceImportError(m.path, f"unknown key {key!r}; expected delimiter, decimal, header_row, "
                                           "skip_rows", entry="csv")
    if m.decimal == "," and m.delimiter == ",":
        raise TraceImportError(m.path, "a decimal comma needs another delimiter (e.g. ';')", entry="csv.decimal")


def _resample_options(m: TraceMapping, spec: Any) -> None:
    if not isinstance(spec, dict):
        raise TraceImportError(m.path, "must be an object", entry="resample")
    for key, value in spec.items():
        entry = f"resample.{key}"
        if key == "step":
            if value == "as_is":
                m.step = None
            else:
                m.step = _number(m.path, entry, value, "step (seconds, or \"as_is\")", positive=True)
        elif key == "method":
            if value != "linear":
                raise TraceImportError(m.path, f"unknown method {value!r}; the import interpolates 'linear'ly",
                                       entry=entry)
        elif key in ("start_time", "stop_time"):
            setattr(m, key, _number(m.path, entry, value, f"{key} (seconds)"))
        elif key == "shift_to_zero":
            if not isinstance(value, bool):
                raise TraceImportError(m.path, f"must be true or false, got {value!r}", entry=entry)
            m.shift_to_zero = value
        else:
            raise TraceImportError(m.path, f"unknown key {key!r}; expected step, method, start_time, stop_time, "
                                           "shift_to_zero", entry="resample")
    if m.start_time is not None and m.stop_time is not None and not m.stop_time > m.start_time:
        raise TraceImportError(m.path, f"stop_time {m.stop_time} must exceed start_time {m.start_time}",
                               entry="resample.stop_time")


def _path_options(m: TraceMapping, spec: Any, car: Mapping[str, float]) -> None:
    has_columns = [s for s in PATH_SIGNALS if s in m.signals]
    if has_columns:
        if len(has_columns) != 2:
            raise TraceImportError(m.path, "station and lateral_offset come together (both mapped, or neither)",
                                   entry=f"signals.{has_columns[0]}")
        if "path" in m.raw:
            raise TraceImportError(m.path, "the trace's station/lateral_offset columns and a 'path' exclude "
                                           "each other", entry="path")
        if m.distance != 0.0:
            raise TraceImportError(m.path, f"station/lateral_offset columns are taken as the rear contact point's, "
                                           f"but the trace's reference point is the {m.reference_point.replace('_', ' ')}; "
                                           "give a 'path' instead (the import projects the rear contact point on it)",
                                   entry="signals.station")
        m.path_kind = "columns"
        return
    if spec == "own":
        m.path_kind = "own"
        return
    if isinstance(spec, dict) and set(spec) == {"manoeuvre"}:
        from harness import manoeuvres
        name = spec["manoeuvre"]
        if name not in manoeuvres.CASE_NAMES:
            raise TraceImportError(m.path, f"unknown manoeuvre {name!r}; choose one of "
                                           f"{', '.join(manoeuvres.CASE_NAMES)}", entry="path.manoeuvre")
        m.path_kind, m.path_manoeuvre = "manoeuvre", name
        return
    if isinstance(spec, dict) and set(spec) - {"_comment"} == {"file", "x", "y"}:
        if not isinstance(spec["file"], str) or not spec["file"]:
            raise TraceImportError(m.path, f"must name a CSV file, got {spec['file']!r}", entry="path.file")
        f = Path(spec["file"])
        m.path_kind, m.path_file = "file", f if f.is_absolute() else m.path.parent / f
        m.path_x = _signal_spec(m.path, "x", spec["x"], car)
        m.path_y = _signal_spec(m.path, "y", spec["y"], car)
        for s in (m.path_x, m.path_y):
            if s.kind != "column":
                raise TraceImportError(m.path, "a path coordinate comes from one 'column'", entry=f"path.{s.name}")
        return
    raise TraceImportError(m.path, f"must be \"own\", {{\"manoeuvre\": NAME}} or {{\"file\": CSV, \"x\": {{..}}, "
                                   f"\"y\": {{..}}}}, got {spec!r}", entry="path")


def _output_options(m: TraceMapping, spec: Any) -> None:
    if not isinstance(spec, dict):
        raise TraceImportError(m.path, "must be an object", entry="options")
    for key, value in spec.items():
        if key == "RelTol":
            v = _number(m.path, "options.RelTol", value, "RelTol", positive=True)
            if not v < 1:
                raise TraceImportError(m.path, f"RelTol {v} must lie in (0, 1)", entry="options.RelTol")
            m.options[key] = v
        elif key == "StepSize":
            m.options[key] = _number(m.path, "options.StepSize", value, "StepSize", positive=True)
        else:
            raise TraceImportError(m.path, f"unknown option {key!r}; expected RelTol, StepSize", entry="options")


# ------------------------------------------------------------------------------------------- trace


def read_columns(path: Path, names: Sequence[str], delimiter: str = ",", header_row: int = 1,
                 skip_rows: int = 0, time_column: str | None = None, decimal: str = ".") -> dict[str, np.ndarray]:
    """The named columns of a CSV as float arrays; every cell must be a finite number and time (if
    named) must strictly increase. Errors name the file, the column and the row (line) number."""
    path = Path(path)
    text = crosscheck.read_text(path, TraceImportError)
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if len(lines) < header_row:
        raise TraceImportError(path, f"has {len(lines)} line(s), the header is expected on line {header_row}",
                               row=header_row)
    header = [c.strip().strip('"').strip() for c in next(csv.reader([lines[header_row - 1]], delimiter=delimiter))]
    index: dict[str, int] = {}
    for i, h in enumerate(header):
        index.setdefault(h, i)
    for n in names:
        if n not in index:
            shown = ", ".join(header[:40]) + (", ..." if len(header) > 40 else "")
            raise TraceImportError(path, f"no column {n!r} in the header (line {header_row}: {shown})",
                                   column=n, row=header_row)
        if header.count(n) > 1:
            raise TraceImportError(path, "the header names this column twice", column=n, row=header_row)
    first = header_row + skip_rows  # 0-based index of the first data line
    data_lines = lines[first:]
    if len(data_lines) < 2:
        raise TraceImportError(path, f"needs at least two data rows, found {len(data_lines)}",
                               row=first + len(data_lines) + 1)
    out = {n: np.empty(len(data_lines)) for n in names}
    for r, row in enumerate(csv.reader(data_lines, delimiter=delimiter)):
        line = first + r + 1
        for n in names:
            c = index[n]
            if c >= len(row):
                raise TraceImportError(path, f"the row has {len(row)} cells, this column is cell {c + 1}",
                                       column=n, row=line)
            out[n][r] = crosscheck.finite_cell(row[c], path, n, line, TraceImportError, decimal)
    if time_column is not None:
        t = out[time_column]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            what = "repeats" if t[k] == t[k - 1] else "goes back from"
            raise TraceImportError(path, f"time {cell_repr(t[k])} {what} the previous row's {cell_repr(t[k - 1])}; "
                                         "time must strictly increase", column=time_column, row=first + k + 1)
    return out


def cell_repr(v: float) -> str:
    return f"{v:.12g}"


def _needed_columns(m: TraceMapping) -> list[str]:
    cols = [m.time.columns[0]]
    for s in m.signals.values():
        cols.extend(c for c in s.columns if c not in cols)
    return cols


def _raw_value(spec: SignalSpec, cols: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """SI value of a plain or per-wheel entry (before frame and reference point)."""
    def si(c: str) -> np.ndarray:
        return spec.sign * spec.factor * (spec.scale * cols[c] + spec.offset)
    if spec.kind == "constant":
        return np.full(n, spec.sign * spec.factor * (spec.scale * spec.constant + spec.offset))
    if spec.kind == "column":
        return si(spec.columns[0])
    if spec.kind == "columns" and spec.combine == "sum":
        return np.sum([si(c) for c in spec.columns], axis=0)
    if spec.kind == "columns" and spec.combine == "mean":
        return np.mean([si(c) for c in spec.columns], axis=0)
    raise AssertionError(spec.kind)


def convert(m: TraceMapping, cols: Mapping[str, np.ndarray], trace: Path) -> dict[str, np.ndarray]:
    """FMU signals (SI, NED, rear contact point) at the trace's own samples."""
    t_col = m.time.columns[0]
    n = len(cols[t_col])
    out: dict[str, np.ndarray] = {"time": _raw_value(m.time, cols, n)}
    for name, spec in m.signals.items():
        if spec.kind in ("column", "columns", "constant") and not (spec.kind == "columns" and spec.combine == "load_weighted"):
            out[name] = m.frame_sign(name) * _raw_value(spec, cols, n)
    out["psi"] = _unwrap(out["psi"])
    # reference point P at distance d ahead of the rear axle: R = P - d (cos psi, sin psi),
    # v_R = v_P + omega x (-d, 0, 0), i.e. v_y,R = v_y,P - d psi_dot (body frame, NED)
    d = m.distance
    if d != 0.0:
        out["x"] = out["x"] - d * np.cos(out["psi"])
        out["y"] = out["y"] - d * np.sin(out["psi"])
        out["v_y"] = out["v_y"] - d * out["psi_dot"]
    for axle in ("front", "rear"):
        name = f"kappa_{axle}"
        spec = m.signals[name]
        if spec.kind == "columns" and spec.combine == "load_weighted":
            load = m.signals[f"load_{axle}"]
            slips = [spec.sign * spec.factor * (spec.scale * cols[c] + spec.offset) for c in spec.columns]
            w = [np.maximum(load.sign * load.factor * (load.scale * cols[c] + load.offset), 0.0) for c in load.columns]
            wsum = np.sum(w, axis=0)
            zero = np.flatnonzero(wsum <= 0)
            if zero.size:
                raise TraceImportError(trace, f"all wheel loads of the {axle} axle are <= 0, the load-weighted slip "
                                              "is undefined", column=load.columns[0],
                                       row=m.header_row + m.skip_rows + int(zero[0]) + 1)
            out[name] = np.sum([wi * si for wi, si in zip(w, slips)], axis=0) / wsum
        elif spec.kind == "wheel_speed":
            out[name] = _slip_from_wheel_speeds(m, spec, cols, out, trace)
    return out


def _slip_from_wheel_speeds(m: TraceMapping, spec: SignalSpec, cols: Mapping[str, np.ndarray],
                            sig: Mapping[str, np.ndarray], trace: Path) -> np.ndarray:
    """Axle slip, mean of the two wheels' (R omega - u) / u, u the wheel centre's speed along its
    heading (body frame NED at the rear contact point, left wheel at y = -track/2)."""
    r = sig["psi_dot"]
    front = spec.name == "kappa_front"
    L = m.car["wheelbase"] if front else 0.0
    delta = sig["delta"] if front else 0.0
    kappas = []
    for side, col in zip((-1.0, 1.0), spec.columns):
        y_w = side * 0.5 * spec.track
        vx_w = sig["v_x"] - r * y_w           # omega x (L, y_w, 0) = (-r y_w, r L, 0)
        vy_w = sig["v_y"] + r * L
        u = np.cos(delta) * vx_w + np.sin(delta) * vy_w
        low = np.flatnonzero(np.abs(u) < 0.1)
        if low.size:
            raise TraceImportError(trace, f"the wheel's speed {u[low[0]]:.3g} m/s is too low to derive a slip "
                                          "(needs |u| >= 0.1 m/s)", column=col,
                                   row=m.header_row + m.skip_rows + int(low[0]) + 1)
        omega = spec.sign * spec.factor * (spec.scale * cols[col] + spec.offset)
        kappas.append((spec.radius * omega - u) / u)
    return 0.5 * (kappas[0] + kappas[1])


def _unwrap(psi: np.ndarray) -> np.ndarray:
    return np.unwrap(psi)


# ------------------------------------------------------------------------------------ time and path


def time_window(m: TraceMapping, t: np.ndarray, trace: Path) -> tuple[np.ndarray, float, float]:
    """Output grid, StartTime and StopTime (trace time)."""
    col = m.time.columns[0]
    start = t[0] if m.start_time is None else m.start_time
    stop = t[-1] if m.stop_time is None else m.stop_time
    tol = 1e-9 * max(1.0, abs(t[0]), abs(t[-1]))
    if start < t[0] - tol or start >= t[-1]:
        raise TraceImportError(m.path, f"start_time {start} s lies outside the trace's time "
                                       f"[{cell_repr(t[0])}, {cell_repr(t[-1])}] s of {trace.name}",
                               entry="resample.start_time", column=col)
    if stop > t[-1] + tol or stop <= start:
        raise TraceImportError(m.path, f"stop_time {stop} s lies outside the trace's time "
                                       f"({cell_repr(start)}, {cell_repr(t[-1])}] s of {trace.name}",
                               entry="resample.stop_time", column=col)
    if m.step is None:
        lo = int(np.searchsorted(t, start + tol, side="right")) - 1
        hi = int(np.searchsorted(t, stop - tol, side="left"))
        grid = t[max(lo, 0):min(hi, len(t) - 1) + 1]
    else:
        n = int(math.floor((stop - start) / m.step + 1e-9))
        grid = start + m.step * np.arange(n + 1)
        stop = float(grid[-1])
    if len(grid) < 2:
        raise TraceImportError(m.path, f"the window [{start}, {stop}] s holds fewer than two samples",
                               entry="resample", column=col)
    return grid, float(start), float(stop)


def resample(sig: Mapping[str, np.ndarray], grid: np.ndarray) -> dict[str, np.ndarray]:
    """Every signal linearly interpolated onto grid (exact copies where grid is the trace's own time)."""
    t = sig["time"]
    if len(grid) <= len(t):
        i0 = int(np.searchsorted(t, grid[0]))
        if i0 + len(grid) <= len(t) and np.array_equal(t[i0:i0 + len(grid)], grid):
            return {k: np.array(v[i0:i0 + len(grid)], float) for k, v in sig.items()}
    return {k: (grid.copy() if k == "time" else np.interp(grid, t, v)) for k, v in sig.items()}


def path_coordinates(m: TraceMapping, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Station and lateral offset (positive right) of the rear contact point, and a description."""
    if m.path_kind == "own":
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        return s, np.zeros_like(s), "the imported trajectory of the rear contact point (station = its chord " \
                                    "length from the first sample, lateral offset 0)"
    from harness import manoeuvres
    if m.path_kind == "manoeuvre":
        man = manoeuvres.get_manoeuvre(m.path_manoeuvre)
        # seed the search with the first sample's nearest station on the whole path (for a trace that
        # starts where the generator's cars start, at s_start, this is the generator's own projection)
        s0, _ = man.path.project(float(x[0]), float(y[0]), None)
        st, off = man.path.project_many(x, y, s0)
        return st, off, f"the centre line of the harness manoeuvre {m.path_manoeuvre} (harness/manoeuvres.py)"
    assert m.path_file is not None and m.path_x is not None and m.path_y is not None
    cols = read_columns(m.path_file, [m.path_x.columns[0], m.path_y.columns[0]], m.delimiter, decimal=m.decimal)
    px = _raw_value(m.path_x, cols, 0)
    py = m.frame_sign("y") * _raw_value(m.path_y, cols, 0)
    seg = np.hypot(np.diff(px), np.diff(py))
    if np.any(seg <= 0):
        k = int(np.flatnonzero(seg <= 0)[0]) + 1
        raise TraceImportError(m.path_file, "the path repeats a point (consecutive points must differ)",
                               column=m.path_x.columns[0], row=k + 2)
    s_raw = np.concatenate([[0.0], np.cumsum(seg)])
    ds = 0.05  # uniform station step (Path.project assumes one); the polyline's corners are cut by < ds
    s = np.append(np.arange(0.0, s_raw[-1], ds), s_raw[-1])
    xs, ys = np.interp(s, s_raw, px), np.interp(s, s_raw, py)
    psi = np.unwrap(np.arctan2(np.gradient(ys, s), np.gradient(xs, s)))
    path = manoeuvres.RoadPath(s, xs, ys, psi, np.gradient(psi, s), False, f"centre line {m.path_file.name}")
    st, off = path.project_many(x, y, None)
    return st, off, f"the centre line in {m.path_file.name} (station = its arc length from its first point)"


# -------------------------------------------------------------------------------------------- write


@dataclass
class ImportResult:
    directory: Path
    name: str
    samples: int
    start_time: float
    stop_time: float
    provenance: dict[str, Any]


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def import_trace(trace: str | Path, mapping: str | Path | TraceMapping, out: str | Path,
                 force: bool = False, thresholds: str | Path | None = None) -> ImportResult:
    """Imports `trace` through `mapping` into the case folder `out` (its name is the case name)."""
    trace = Path(trace)
    m = mapping if isinstance(mapping, TraceMapping) else load_mapping(mapping)
    out = Path(out)
    name = out.name
    if not name or not name.replace("_", "").replace("-", "").isalnum():
        raise TraceImportError(out, "the case folder's name (the case name) must be letters, digits, '_' and '-'")
    if out.exists() and not force:
        raise TraceImportError(out, "exists already; pass --force to replace it")
    if out.exists() and not out.is_dir():
        raise TraceImportError(out, "exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / f"{name}_ref.csv").is_file():
        # --force replaces a case folder; a folder of something else is not deleted on its word
        raise TraceImportError(out, f"is not a case folder (no {name}_ref.csv in it), so --force does not replace "
                                    "it: give a new folder or an existing case's")
    if thresholds is not None:
        if not Path(thresholds).is_file():
            raise TraceImportError(thresholds, "thresholds file not found")
        th = crosscheck.read_thresholds(thresholds)  # validates (raises CrossCheckError naming the file)
        if th.car is not None:   # the car validate will use: a preset or a car file that loads
            from harness.presets import resolve_car
            try:
                resolve_car(str(th.car))
            except (ValueError, OSError) as exc:
                raise TraceImportError(thresholds, f"'car': {exc}") from None
    cols = read_columns(trace, _needed_columns(m), m.delimiter, m.header_row, m.skip_rows,
                        time_column=m.time.columns[0], decimal=m.decimal)
    sig = convert(m, cols, trace)
    t = sig["time"]
    grid, start, stop = time_window(m, t, trace)
    res = resample(sig, grid)
    if m.path_kind != "columns":
        res["station"], res["lateral_offset"], path_desc = path_coordinates(m, res["x"], res["y"])
    else:
        path_desc = "the trace's own station and lateral_offset columns"
    for c, v in res.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise TraceImportError(trace, f"signal {c} converts to {v[bad[0]]} at t = {cell_repr(res['time'][bad[0]])} s "
                                          "(a value too large for its unit?)")
    t0 = start if m.shift_to_zero else 0.0
    if m.shift_to_zero:
        res["time"] = res["time"] - t0
        start, stop = 0.0, stop - t0
    step = m.options.get("StepSize", m.step if m.step is not None else _typical_step(res["time"]))
    opts = {"StartTime": start, "StopTime": stop, "StepSize": step, "RelTol": m.options.get("RelTol", DEFAULT_RELTOL)}
    prov = _provenance(m, trace, name, opts, path_desc, len(grid), thresholds)
    prov["conversions"]["time_shift_s"] = -t0
    files = {
        f"{name}_in.csv": crosscheck.format_csv(crosscheck.INPUT_COLUMNS, [res[c] for c in crosscheck.INPUT_COLUMNS]),
        f"{name}_ref.csv": crosscheck.format_csv(crosscheck.REF_COLUMNS, [res[c] for c in crosscheck.REF_COLUMNS]),
        f"{name}_ref.opt": "".join(f"{k}, {opts[k]!r}\n" for k in crosscheck.OPT_KEYS),
        "ReadMe.md": _readme(m, trace, name, opts, path_desc, prov),
        "provenance.json": json.dumps(prov, indent=1) + "\n",
    }
    if thresholds is not None:
        files["thresholds.json"] = Path(thresholds).read_text(encoding="utf-8")
    _write_case_atomic(out, files, name)
    return ImportResult(out, name, len(grid), start, stop, prov)


def _typical_step(t: np.ndarray) -> float:
    """The communication step of an as-is trace: its median sample spacing (12 significant digits)."""
    return float(f"{float(np.median(np.diff(t))):.12g}")


def _provenance(m: TraceMapping, trace: Path, name: str, opts: Mapping[str, float], path_desc: str,
                samples: int, thresholds) -> dict[str, Any]:
    conv = {s: dict(spec.describe(), frame_sign=m.frame_sign(s)) for s, spec in m.signals.items()}
    return {
        "case": name,
        "generator": {"tool": "python -m harness import", "module": "harness/trace_import.py"},
        "source": {"file": trace.name, "path_given": str(trace), "sha256": sha256_of(trace),
                   "bytes": trace.stat().st_size},
        "mapping": {"file": m.path.name, "path_given": str(m.path), "sha256": m.sha256, "content": m.raw},
        "conversions": {
            "time": m.time.describe(),
            "signals": conv,
            "frame": {"from": m.frame, "to": "NED (x north, y east, z down; right turns positive)",
                      "negated": sorted(LATERAL_SIGNALS & set(m.signals)) if m.frame == "ISO 8855" else []},
            "reference_point": {"from": m.reference_point, "distance_ahead_of_rear_axle_m": m.distance,
                                "to": "rear contact point",
                                "formulae": "x = x_P - d cos(psi), y = y_P - d sin(psi), v_x = v_x,P, "
                                            "v_y = v_y,P - d psi_dot" if m.distance else "none (already there)"},
            "car": m.car,
            "psi": "unwrapped (jumps of more than pi between samples taken as wraps)",
            "resampling": ("as is (the trace's samples)" if m.step is None
                           else f"linear interpolation onto a {m.step} s grid"),
            "path": path_desc,
        },
        "options": dict(opts),
        "samples": samples,
        "thresholds": str(Path(thresholds).name) if thresholds is not None else None,
    }


def _readme(m: TraceMapping, trace: Path, name: str, opts: Mapping[str, float], path_desc: str,
            prov: Mapping[str, Any]) -> str:
    rows = []
    for s, spec in m.signals.items():
        src = (f"constant {spec.constant}" if spec.kind == "constant" else
               f"wheel speeds {', '.join(spec.columns)}" if spec.kind == "wheel_speed" else
               ", ".join(spec.columns) + (f" ({spec.combine})" if spec.kind == "columns" else ""))
        rows.append(f"| {s} | {src} | {spec.unit} | {spec.scale:g} | {spec.offset:g} | "
                    f"{int(spec.sign * m.frame_sign(s))} |")
    th = ("`thresholds.json` copied from the file given to the import." if prov.get("thresholds") else
          "No `thresholds.json`: add one (schema in harness/crosscheck.py) before judging pass/fail.")
    return "\n".join([
        f"# Imported trace (`{name}`)", "",
        (m.description + "\n") if m.description else "",
        f"Imported from `{trace.name}` (sha256 `{prov['source']['sha256']}`) through the mapping "
        f"`{m.path.name}` with",
        "",
        f"    .venv/bin/python -m harness import {trace.name} --mapping {m.path.name} --out {name}",
        "",
        "## Conversions",
        f"- Frame: {m.frame} -> the FMU's NED (x north, y east, right turns positive)"
        + ("; y, psi, v_y, psi_dot, delta negated." if m.frame == "ISO 8855" else "; no sign change."),
        f"- Reference point: {m.reference_point.replace('_', ' ')}, {m.distance:g} m ahead of the rear axle"
        + (" -> rear contact point: x = x_P - d cos psi, y = y_P - d sin psi, v_y = v_y,P - d psi_dot."
           if m.distance else " (the FMU's rear contact point)."),
        f"- Time: {prov['conversions']['resampling']}; StartTime {opts['StartTime']!r}, StopTime "
        f"{opts['StopTime']!r}, StepSize {opts['StepSize']!r}, RelTol {opts['RelTol']!r}.",
        f"- Station and lateral offset (positive right) of the rear contact point along {path_desc}.",
        "",
        "| signal | trace column(s) | unit | scale | offset | sign |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        f"## Files\n- `{name}_in.csv`, `{name}_ref.csv`, `{name}_ref.opt`: the cross-check layout "
        "(harness/crosscheck.py).\n- `provenance.json`: source file hash, the mapping, every conversion.\n- " + th,
        "",
    ])


def _write_case_atomic(out: Path, files: Mapping[str, str], name: str) -> None:
    """Writes the files into a fresh sibling folder, checks it reads back as a case, then swaps it in
    for `out` with renames: a reader sees the old folder or the new one."""
    parent = out.parent if str(out.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".tmp", dir=parent))
    except OSError as exc:
        raise TraceImportError(out, f"cannot create the case folder ({exc.strerror})") from None
    old = None
    try:
        for fname, text in files.items():
            with open(tmp / fname, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        os.chmod(tmp, 0o755)
        crosscheck.read_case(tmp, name)  # the written layout must read back (raises CrossCheckError)
        if out.exists():
            old = parent / f".{name}.old.{os.getpid()}"
            os.replace(out, old)
        os.replace(tmp, out)
    except OSError as exc:
        if old is not None and not out.exists():
            os.replace(old, out)
            old = None
        raise TraceImportError(out, f"cannot write the case ({exc.strerror})") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists():
            shutil.rmtree(old, ignore_errors=True)
