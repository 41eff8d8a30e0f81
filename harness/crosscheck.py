"""Reading and validating the FMI cross-check layout of a reference case.

A case lives in `reference_data/<case>/`:

- `<case>_in.csv`  time, delta, kappa_front, kappa_rear (the FMU's inputs over time)
- `<case>_ref.csv` time, x, y, psi, v_x, v_y, psi_dot, load_front, load_rear, station, lateral_offset
- `<case>_ref.opt` StartTime, StopTime, StepSize, RelTol (one `Name, value` per line)
- `ReadMe.md`      provenance (generator, vehicle, driver, command that regenerates the case)
- `thresholds.json` pass/fail bounds per mode and signal (schema below)
- `ltcar_expected.csv` (+ `.json`) the FMU's own output, re-recorded by `python -m harness record`

CSV rules (FMI cross-check, with one extension): comma separated, a header row whose names may be
double-quoted and are exactly the FMU's variable names (plus `time`, `station`, `lateral_offset`);
a name may carry its unit in brackets, `"v_x [m/s]"`, which must then be the SI unit the FMU declares
(`v_x [km/h]` is refused). `time` comes first and strictly increases. Every value is a finite number.
Any violation raises `CrossCheckError`, whose message names the file, the column and the row
(row 1 is the header, so row N is line N of the file).

thresholds.json:

    {"car": "bmw320i",                      # optional: the LT-CAR preset that matches the reference
     "open_loop":   {"path_error": 0.5, "v_x": 0.5, "v_y": 0.3, "load_front": 400, ...},
     "closed_loop": {...}}

Each number is an upper bound on both the RMS and the maximum error of that signal unless given as
`{"rms": r, "max": m}`; a signal named `<load>_correlation` (e.g. `load_front_correlation`) takes a lower
bound on the Pearson correlation with the reference instead, as `{"min": 0.9}` or a bare number.
"""
from __future__ import annotations

import csv
import difflib
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

# The reference cases: $LTCAR_REFERENCE_DIR, else reference_data/ under the current directory (the
# repository root, where the Makefile and the tests run); every command takes --reference-dir.
REFERENCE_DIR = Path("reference_data")


def default_reference_dir() -> Path:
    env = os.environ.get("LTCAR_REFERENCE_DIR")
    return Path(env) if env else REFERENCE_DIR

INPUT_COLUMNS: tuple[str, ...] = ("time", "delta", "kappa_front", "kappa_rear")
REF_COLUMNS: tuple[str, ...] = ("time", "x", "y", "psi", "v_x", "v_y", "psi_dot",
                                "load_front", "load_rear", "station", "lateral_offset")
# reference columns that are not FMU variables: the path coordinates of the reference car
PATH_COLUMNS: tuple[str, ...] = ("station", "lateral_offset")
# reference columns compared with FMU outputs of the same name
COMPARED_SIGNALS: tuple[str, ...] = ("x", "y", "psi", "v_x", "v_y", "psi_dot", "load_front", "load_rear")
OPT_KEYS: tuple[str, ...] = ("StartTime", "StopTime", "StepSize", "RelTol")
MODES: tuple[str, ...] = ("open_loop", "closed_loop")
# the signals a thresholds.json may bound (harness.metrics computes exactly these)
JUDGED_SIGNALS: tuple[str, ...] = ("path_error", "position_error", *COMPARED_SIGNALS[:6], "load_front", "load_rear",
                                   "load_front_correlation", "load_rear_correlation", "time_not_simulated")

# SI units of the columns that are not FMU variables (the FMU's own are read from its description)
BUILTIN_UNITS: dict[str, str] = {
    "time": "s", "x": "m", "y": "m", "psi": "rad", "v_x": "m/s", "v_y": "m/s", "psi_dot": "rad/s",
    "load_front": "N", "load_rear": "N", "station": "m", "lateral_offset": "m",
    "delta": "rad", "kappa_front": "1", "kappa_rear": "1",
}
# spellings of a dimensionless unit
DIMENSIONLESS = {"1", "-", "", "none"}

_HEADER_RE = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


class CrossCheckError(ValueError):
    """A case file is malformed; `file`, `column` and `row` say where (row 1 is the header; in a JSON file
    such as thresholds.json, `column` is the key and is called so)."""

    def __init__(self, file: str | Path, message: str, column: str | None = None, row: int | None = None):
        self.file = str(file)
        self.column = column
        self.row = row
        where = [self.file]
        if column is not None:
            where.append(f"{'key' if self.file.endswith('.json') else 'column'} '{column}'")
        if row is not None:
            where.append(f"row {row}")
        super().__init__(f"{', '.join(where)}: {message}")


class VariableMismatchError(CrossCheckError):
    """The FMU lacks variables that a case needs (or declares them with another unit)."""


@dataclass
class Table:
    """A validated CSV: column name -> float array, in file order."""

    path: Path
    columns: dict[str, np.ndarray]
    units: dict[str, str | None]

    @property
    def time(self) -> np.ndarray:
        return self.columns["time"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        return np.column_stack([self.columns[n] for n in names])


def _normalise_unit(unit: str | None) -> str | None:
    if unit is None:
        return None
    u = unit.strip().replace(" ", "").replace("^", "")
    if u.lower() in DIMENSIONLESS:
        return "1"
    # m/s2 and m/s^2, kg.m2 and kg*m2 name the same unit
    return u.replace("*", ".")


def parse_header(path: Path, header: Sequence[str], units: Mapping[str, str]) -> tuple[list[str], dict[str, str | None]]:
    names: list[str] = []
    found_units: dict[str, str | None] = {}
    for i, raw in enumerate(header):
        cell = raw.strip().strip('"').strip()
        m = _HEADER_RE.match(cell)
        if not cell or not m:
            raise CrossCheckError(path, f"header cell {i + 1} {raw!r} is not a column name", column=raw, row=1)
        name, unit = m.group(1).strip().strip('"'), m.group(2)
        if name in found_units:
            raise CrossCheckError(path, "column appears twice in the header", column=name, row=1)
        if unit is not None and name in units:
            want = _normalise_unit(units[name])
            if _normalise_unit(unit) != want:
                raise CrossCheckError(path, f"unit [{unit}] in the header, expected [{units[name]}] (SI, as the FMU "
                                            f"declares it; convert the data instead of relabelling it)",
                                      column=name, row=1)
        names.append(name)
        found_units[name] = unit
    return names, found_units


def read_text(path: Path, error=None, encoding: str = "utf-8-sig") -> str:
    """A text file's contents; a missing, unreadable or non-UTF-8 file raises error(path, message)
    (default CrossCheckError), naming the file."""
    error = error or CrossCheckError
    try:
        return Path(path).read_text(encoding=encoding)
    except FileNotFoundError:
        raise error(path, "file not found") from None
    except UnicodeDecodeError as exc:
        raise error(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise error(path, f"cannot read the file ({exc.strerror})") from None


def finite_cell(cell: str, path: Path, column: str, row: int, error=None, decimal: str = ".") -> float:
    """The number in one CSV cell; a cell that is not a number or not finite raises error(path, message,
    column=, row=) (default CrossCheckError), naming file, column and row."""
    error = error or CrossCheckError
    text = cell.strip()
    try:
        value = float(text.replace(",", ".") if decimal == "," else text)
    except ValueError:
        raise error(path, f"{text!r} is not a number", column=column, row=row) from None
    if not math.isfinite(value):
        raise error(path, f"value {text} is not finite (NaN or infinite)", column=column, row=row)
    return value


def read_table(path: str | Path, required: Sequence[str], optional: Iterable[str] = (),
               units: Mapping[str, str] | None = None, allow_extra: bool = False) -> Table:
    """Reads and validates one cross-check CSV.

    required: columns that must be present (the first must be `time`); optional: columns that may be;
    any other column is refused unless allow_extra. units: SI unit of each known column.
    """
    path = Path(path)
    units = dict(BUILTIN_UNITS, **(units or {}))
    text = read_text(path)
    rows = list(csv.reader(text.splitlines()))
    while rows and not any(c.strip() for c in rows[-1]):
        rows.pop()  # trailing blank lines
    if not rows:
        raise CrossCheckError(path, "empty file, expected a header row", row=1)
    names, found_units = parse_header(path, rows[0], units)
    if names[0] != "time":
        raise CrossCheckError(path, f"the first column must be 'time', found '{names[0]}'", column=names[0], row=1)
    missing = [n for n in required if n not in found_units]
    if missing:
        raise CrossCheckError(path, f"missing column(s) {', '.join(missing)} (the header has {', '.join(names)})",
                              column=missing[0], row=1)
    known = set(required) | set(optional)
    if not allow_extra:
        unknown = [n for n in names if n not in known]
        if unknown:
            raise CrossCheckError(path, f"unknown column name(s) {', '.join(unknown)}; expected "
                                        f"{', '.join(required)}" + (f" and optionally {', '.join(sorted(set(optional)))}"
                                                                    if optional else ""),
                                  column=unknown[0], row=1)
    data = rows[1:]
    if len(data) < 2:
        raise CrossCheckError(path, f"needs at least two data rows, found {len(data)}", column="time", row=len(rows) + 1)
    values = np.empty((len(data), len(names)))
    for r, row in enumerate(data):
        line = r + 2
        if len(row) != len(names):
            col = names[min(len(row), len(names) - 1)]
            raise CrossCheckError(path, f"{len(row)} values where the header has {len(names)} columns", column=col, row=line)
        for c, cell in enumerate(row):
            values[r, c] = finite_cell(cell, path, names[c], line)
    t = values[:, 0]
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0]) + 1  # data index of the offending row
        what = "repeats" if dt[bad[0]] == 0 else "goes back from"
        raise CrossCheckError(path, f"time {float(t[k])!r} {what} the previous row's {float(t[k - 1])!r}; "
                              "time must strictly increase",
                              column="time", row=k + 2)
    return Table(path=path, columns={n: values[:, i].copy() for i, n in enumerate(names)}, units=found_units)


def read_options(path: str | Path) -> dict[str, float]:
    """`<case>_ref.opt`: lines `Name, value` (the cross-check form) or `Name = value`."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise CrossCheckError(path, "file not found") from None
    opts: dict[str, float] = {}
    for i, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = re.split(r"\s*[,=]\s*", line.strip(), maxsplit=1)
        if len(parts) != 2:
            raise CrossCheckError(path, f"expected 'Name, value', got {line.strip()!r}", row=i)
        key, raw = parts[0].strip().strip('"'), parts[1].strip()
        if key not in OPT_KEYS:
            raise CrossCheckError(path, f"unknown option {key!r}; expected {', '.join(OPT_KEYS)}", column=key, row=i)
        try:
            value = float(raw)
        except ValueError:
            raise CrossCheckError(path, f"{raw!r} is not a number", column=key, row=i) from None
        if not math.isfinite(value):
            raise CrossCheckError(path, f"{raw!r} is not finite", column=key, row=i)
        opts[key] = value
    missing = [k for k in OPT_KEYS if k not in opts]
    if missing:
        raise CrossCheckError(path, f"missing option(s) {', '.join(missing)}", column=missing[0])
    if not opts["StopTime"] > opts["StartTime"]:
        raise CrossCheckError(path, f"StopTime {opts['StopTime']} must exceed StartTime {opts['StartTime']}",
                              column="StopTime")
    if opts["StepSize"] < 0:
        raise CrossCheckError(path, f"StepSize {opts['StepSize']} must not be negative", column="StepSize")
    if not 0 < opts["RelTol"] < 1:
        raise CrossCheckError(path, f"RelTol {opts['RelTol']} must lie in (0, 1)", column="RelTol")
    return opts


@dataclass(frozen=True)
class Bound:
    """Pass/fail bound of one signal: upper bounds on the errors, or a lower bound on a correlation."""

    rms: float | None = None
    max: float | None = None
    min: float | None = None


def _bound(path: Path, mode: str, signal: str, spec) -> Bound:
    def num(v, what):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise CrossCheckError(path, f"{mode}.{signal}.{what} = {v!r} is not a non-negative number", column=signal)
        return float(v)
    if signal.endswith("_correlation"):
        if isinstance(spec, dict):
            if set(spec) - {"min"}:
                raise CrossCheckError(path, f"{mode}.{signal}: a correlation takes only 'min'", column=signal)
            spec = spec.get("min")
        v = num(spec, "min")
        if v > 1:
            raise CrossCheckError(path, f"{mode}.{signal}: a correlation bound must be at most 1, got {v}", column=signal)
        return Bound(min=v)
    if isinstance(spec, dict):
        extra = set(spec) - {"rms", "max"}
        if extra or not spec:
            raise CrossCheckError(path, f"{mode}.{signal}: expected keys 'rms' and/or 'max', got {sorted(spec)}",
                                  column=signal)
        return Bound(rms=num(spec["rms"], "rms") if "rms" in spec else None,
                     max=num(spec["max"], "max") if "max" in spec else None)
    v = num(spec, "value")
    return Bound(rms=v, max=v)


@dataclass
class Thresholds:
    path: Path | None
    car: str | None = None
    per_mode: dict[str, dict[str, Bound]] = field(default_factory=dict)
    notes: str = ""

    def bound(self, mode: str, signal: str) -> Bound | None:
        return self.per_mode.get(mode, {}).get(signal)


def read_thresholds(path: str | Path) -> Thresholds:
    path = Path(path)
    if not path.is_file():
        return Thresholds(path=None)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CrossCheckError(path, f"not valid JSON: {exc.msg}", row=exc.lineno) from None
    if not isinstance(data, dict):
        raise CrossCheckError(path, "must hold a JSON object")
    th = Thresholds(path=path, car=data.get("car"))
    notes = data.get("notes", data.get("_about", ""))
    th.notes = notes if isinstance(notes, str) else json.dumps(notes)
    for mode, signals in data.items():
        if mode in ("car", "notes") or mode.startswith("_"):
            continue
        if mode not in MODES:
            raise CrossCheckError(path, f"unknown mode {mode!r}; expected {', '.join(MODES)}", column=mode)
        if not isinstance(signals, dict):
            raise CrossCheckError(path, f"{mode} must map signal names to bounds", column=mode)
        for s in signals:
            if not s.startswith("_") and s not in JUDGED_SIGNALS:
                close = difflib.get_close_matches(s, JUDGED_SIGNALS, n=1)
                raise CrossCheckError(path, f"{mode}: unknown signal {s!r}" + (f" (did you mean {close[0]!r}?)"
                                      if close else "") + f"; a bound takes one of {', '.join(JUDGED_SIGNALS)}",
                                      column=s)
        th.per_mode[mode] = {s: _bound(path, mode, s, spec) for s, spec in signals.items()
                             if not s.startswith("_")}
    return th


@dataclass
class Case:
    """One reference case, read and validated."""

    name: str
    directory: Path
    inputs: Table
    reference: Table
    options: dict[str, float]
    thresholds: Thresholds
    readme: str

    @property
    def start_time(self) -> float:
        return self.options["StartTime"]

    @property
    def stop_time(self) -> float:
        return self.options["StopTime"]

    @property
    def expected_path(self) -> Path:
        return self.directory / "ltcar_expected.csv"

    def initial_state(self) -> np.ndarray:
        """The reference's state at StartTime (linear interpolation between its rows)."""
        t = self.reference.time
        return np.array([float(np.interp(self.start_time, t, self.reference[n])) for n in
                         ("x", "y", "psi", "v_x", "v_y", "psi_dot")])


def case_files(directory: Path, name: str) -> dict[str, Path]:
    return {"in": directory / f"{name}_in.csv", "ref": directory / f"{name}_ref.csv",
            "opt": directory / f"{name}_ref.opt", "readme": directory / "ReadMe.md",
            "thresholds": directory / "thresholds.json"}


def read_case(directory: str | Path, name: str | None = None) -> Case:
    directory = Path(directory)
    name = name or directory.name
    files = case_files(directory, name)
    for key in ("in", "ref", "opt"):
        if not files[key].is_file():
            raise CrossCheckError(files[key], f"case {name!r} has no {files[key].name}")
    inputs = read_table(files["in"], INPUT_COLUMNS)
    reference = read_table(files["ref"], REF_COLUMNS)
    options = read_options(files["opt"])
    for table in (inputs, reference):
        t = table.time
        if t[0] > options["StartTime"] + 1e-9 or t[-1] < options["StopTime"] - 1e-9:
            bad_row = 2 if t[0] > options["StartTime"] + 1e-9 else len(t) + 1
            raise CrossCheckError(table.path, f"time covers [{t[0]}, {t[-1]}] but {files['opt'].name} asks for "
                                              f"[{options['StartTime']}, {options['StopTime']}]",
                                  column="time", row=bad_row)
    readme = files["readme"].read_text(encoding="utf-8") if files["readme"].is_file() else ""
    return Case(name=name, directory=directory, inputs=inputs, reference=reference, options=options,
                thresholds=read_thresholds(files["thresholds"]), readme=readme)


def list_cases(root: str | Path | None = None) -> list[str]:
    """Names of the case folders under root (those holding a `<name>_ref.csv`)."""
    root = default_reference_dir() if root is None else Path(root)
    if not root.is_dir():
        return []
    return sorted(d.name for d in root.iterdir() if d.is_dir() and (d / f"{d.name}_ref.csv").is_file())


def load_cases(names: Sequence[str] | None = None, root: str | Path | None = None) -> list[Case]:
    root = default_reference_dir() if root is None else Path(root)
    available = list_cases(root)
    if names:
        unknown = [n for n in names if n not in available and not Path(n).is_dir()]
        if unknown:
            raise ValueError(f"unknown case(s) {', '.join(unknown)}; {root} holds "
                             f"{', '.join(available) if available else 'no case'}")
        return [read_case(Path(n) if Path(n).is_dir() and n not in available else root / n) for n in names]
    return [read_case(root / n) for n in available]


def check_fmu_variables(fmu, case: Case | None = None) -> None:
    """Refuses an FMU that lacks (or declares with another unit) the variables the cross-check needs."""
    md = fmu.model_description
    by_name = {v.name: v for v in md.modelVariables}
    needed = {"delta": "input", "kappa_front": "input", "kappa_rear": "input"}
    for n in COMPARED_SIGNALS:
        needed[n] = "output"
    missing = [n for n in needed if n not in by_name]
    problems = []
    if missing:
        problems.append(f"missing variable(s) {', '.join(missing)}")
    wrong_causality = [f"{n} (is {by_name[n].causality}, needs {c})" for n, c in needed.items()
                       if n in by_name and by_name[n].causality != c]
    if wrong_causality:
        problems.append("wrong causality: " + ", ".join(wrong_causality))
    wrong_unit = []
    for n in needed:
        v = by_name.get(n)
        if v is None:
            continue
        declared = getattr(v, "unit", None) or (v.declaredType.unit if getattr(v, "declaredType", None) else None)
        if declared is not None and _normalise_unit(declared) != _normalise_unit(BUILTIN_UNITS[n]):
            wrong_unit.append(f"{n} [{declared}] (the reference uses [{BUILTIN_UNITS[n]}])")
    if wrong_unit:
        problems.append("wrong unit: " + ", ".join(wrong_unit))
    if problems:
        where = f" for case {case.name}" if case else ""
        raise VariableMismatchError(fmu.path, "the FMU does not match the cross-check variables" + where + ": "
                                    + "; ".join(problems), column=(missing or [None])[0])


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Writes `data` to `path` through a temporary file in the same folder and os.replace: a reader sees
    the old file or the new one, never half of one, and a failure leaves the old file as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def format_csv(header: Sequence[str], columns: Sequence[np.ndarray], fmt: str = "%.17g") -> str:
    """A cross-check style CSV (quoted header, full precision by default)."""
    n = {len(c) for c in columns}
    if len(n) != 1:
        raise ValueError(f"columns of unequal lengths {sorted(n)}")
    lines = [",".join(f'"{h}"' for h in header)]
    data = np.column_stack(columns)
    lines.extend(",".join(fmt % v for v in row) for row in data)
    return "\n".join(lines) + "\n"
