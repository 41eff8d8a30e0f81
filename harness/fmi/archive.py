"""An FMU file: checked, its model description read, extracted for loading, cleaned up.

`LoadedFmu.load(path)` refuses, with a message naming the file, anything that is not an FMU: a missing
path, a directory, a file that is not a zip archive, an archive without modelDescription.xml, a model
description that does not parse. Everything the harness needs to know about the FMU's variables comes
from its model description: value references, types, causalities, units, ranges, enumeration items, the
continuous states in the order of <Derivatives>, the real inputs.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from fmpy import extract, read_model_description

# The harness's LT-CAR code relies on these names (the FMU's states and inputs, Section II of the paper:
# rear contact point pose and body-frame velocities; steering and the two axles' longitudinal slips);
# `LoadedFmu.require_ltcar` checks an FMU against them.
STATE_NAMES: tuple[str, ...] = ("x", "y", "psi", "v_x", "v_y", "psi_dot")
INPUT_NAMES: tuple[str, ...] = ("delta", "kappa_front", "kappa_rear")

# Default FMU: $LTCAR_FMU, else build/ltcar.fmu under the current directory (where `make fmu` puts it).
DEFAULT_FMU = Path("build") / "ltcar.fmu"


class FmuError(RuntimeError):
    """An FMI call failed or an FMU cannot be used; the message carries what the FMU logged."""


class FmuFileError(FmuError, ValueError):
    """The file given as an FMU is not one (missing, a directory, not a zip, no model description)."""


class ModelEvaluationError(FmuError):
    """The model refused a point (below minimum speed, singular extended mass matrix, ...)."""


def default_fmu_path() -> Path:
    env = os.environ.get("LTCAR_FMU")
    return Path(env) if env else DEFAULT_FMU


def fmu_file_hash(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _check_archive(path: Path) -> None:
    if not path.exists():
        raise FmuFileError(f"{path}: no FMU there (build it with `make fmu`, or give --fmu PATH)")
    if path.is_dir():
        raise FmuFileError(f"{path}: is a directory, not an FMU file (.fmu)")
    if not zipfile.is_zipfile(path):
        raise FmuFileError(f"{path}: not an FMU (an FMU is a zip archive; this file is not one)")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise FmuFileError(f"{path}: not a readable zip archive ({exc})") from None
    if "modelDescription.xml" not in names:
        raise FmuFileError(f"{path}: not an FMU: the archive has no modelDescription.xml")


@dataclass
class LoadedFmu:
    """An FMU's model description and its extracted files, shared by the instances made of it."""

    path: Path
    unzip_dir: Path
    model_description: object
    vr: dict[str, int] = field(default_factory=dict)
    kinds: dict[str, str] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> "LoadedFmu":
        path = Path(path) if path is not None else default_fmu_path()
        _check_archive(path)
        try:
            md = read_model_description(str(path))
        except Exception as exc:   # fmpy raises plain Exceptions (and lxml's) for malformed descriptions
            raise FmuFileError(f"{path}: modelDescription.xml cannot be read: {exc}") from None
        unzip_dir = Path(extract(str(path), unzipdir=tempfile.mkdtemp(prefix="ltcar_fmu_")))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        kinds = {v.name: v.type for v in md.modelVariables}
        return cls(path=path, unzip_dir=unzip_dir, model_description=md, vr=vr, kinds=kinds)

    def __enter__(self) -> "LoadedFmu":
        return self

    def __exit__(self, *exc) -> None:
        self.cleanup()

    def cleanup(self) -> None:
        shutil.rmtree(self.unzip_dir, ignore_errors=True)

    # -- the model description
    @property
    def fmi_version(self) -> str:
        return str(self.model_description.fmiVersion)

    def variable(self, name: str):
        by_name = self.__dict__.get("_by_name")
        if by_name is None:    # built once: every parameter set checks each value's range by name
            by_name = self.__dict__["_by_name"] = {v.name: v for v in self.model_description.modelVariables}
        v = by_name.get(name)
        if v is None:
            raise FmuError(f"{self.path}: the FMU has no variable {name!r}")
        return v

    def require(self, names: Iterable[str]) -> None:
        missing = [n for n in names if n not in self.vr]
        if missing:
            raise FmuError(f"{self.path}: the FMU has no variable(s) {', '.join(missing)}")

    def state_names(self) -> tuple[str, ...]:
        """The continuous states, in the order of the model description's <Derivatives>."""
        return tuple(d.variable.derivative.name for d in self.model_description.derivatives)

    def derivative_names(self) -> tuple[str, ...]:
        return tuple(d.variable.name for d in self.model_description.derivatives)

    def input_names(self) -> tuple[str, ...]:
        """The real variables of causality input, in file order."""
        return tuple(v.name for v in self.model_description.modelVariables
                     if v.causality == "input" and v.type == "Real")

    def enumeration_items(self, name: str) -> dict[str, int]:
        """Item name -> value of an Enumeration variable (empty for other types)."""
        declared = getattr(self.variable(name), "declaredType", None)
        return {item.name: int(item.value) for item in (getattr(declared, "items", None) or [])}

    def unit(self, name: str) -> str | None:
        v = self.variable(name)
        declared = getattr(v, "declaredType", None)
        return getattr(v, "unit", None) or (getattr(declared, "unit", None) if declared is not None else None)

    def value_range(self, name: str) -> tuple[float, float]:
        """(min, max) of a variable, -inf/+inf where the model description gives none."""
        v = self.variable(name)
        declared = getattr(v, "declaredType", None)

        def bound(attr: str, default: float) -> float:
            raw = getattr(v, attr, None)
            if raw in (None, "") and declared is not None:
                raw = getattr(declared, attr, None)
            return float(raw) if raw not in (None, "") else default
        return bound("min", float("-inf")), bound("max", float("inf"))

    def require_ltcar(self) -> None:
        """Refuses an FMU whose states or inputs are not the LT-CAR's (the harness's LT-CAR code needs them)."""
        states, inputs = self.state_names(), self.input_names()
        if states != STATE_NAMES or inputs != INPUT_NAMES:
            raise FmuError(f"{self.path}: not an LT-CAR FMU: states {list(states)} and inputs {list(inputs)}, "
                           f"expected states {list(STATE_NAMES)} and inputs {list(INPUT_NAMES)}")
