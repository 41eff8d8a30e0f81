"""Parameter values by name, checked against the model description before any FMI call.

A value may be a number, or for an Enumeration the name of one of its items (`variant="bicycle"`).
Each name must be a variable of the FMU, each value finite and inside the variable's [min, max] of the
model description; Integer and Enumeration variables take whole numbers. The FMU checks the physics of
the values (a positive mass, ...) itself when they are set.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

from harness.fmi.archive import FmuError, LoadedFmu

Value = float | int | str


@dataclass(frozen=True)
class ParameterSet:
    """Values for fmi2SetReal (`reals`) and fmi2SetInteger (`integers`), keyed by value reference."""

    reals: dict[int, float] = field(default_factory=dict)
    integers: dict[int, int] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, fmu: LoadedFmu, values: Mapping[str, Value], what: str = "parameter") -> "ParameterSet":
        """what names the values in messages ("parameter", "start value")."""
        reals: dict[int, float] = {}
        integers: dict[int, int] = {}
        for name, value in values.items():
            if name not in fmu.vr:
                raise FmuError(f"{fmu.path}: unknown parameter {name!r} (not a variable of the FMU)")
            kind = fmu.kinds[name]
            if kind in ("Integer", "Enumeration"):
                number = _whole_number(fmu, name, value)
            elif kind == "Real":
                if isinstance(value, (str, bool)) or not isinstance(value, (int, float)):
                    raise FmuError(f"{what} {name} = {value!r}: expected a number")
                number = float(value)
            else:
                raise FmuError(f"{fmu.path}: parameter {name} is of type {kind}, which the harness does not set")
            if not math.isfinite(number):
                raise FmuError(f"{what} {name} = {value!r} is not a finite number")
            lo, hi = fmu.value_range(name)
            if not lo <= number <= hi:
                unit = fmu.unit(name)
                raise FmuError(f"{what} {name} = {value!r} is outside its range [{lo:g}, {hi:g}]"
                               + (f" {unit}" if unit and unit != "1" else "") + " (from the FMU's model description)")
            if kind == "Real":
                reals[fmu.vr[name]] = number
            else:
                integers[fmu.vr[name]] = int(number)
        return cls(reals, integers)


def _whole_number(fmu: LoadedFmu, name: str, value: Value) -> int:
    items = fmu.enumeration_items(name)
    if isinstance(value, str):
        if value not in items:
            choices = ", ".join(sorted(items)) if items else "none: the variable takes whole numbers"
            raise FmuError(f"parameter {name}: {value!r} is not one of its items ({choices})")
        return items[value]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
        raise FmuError(f"parameter {name} = {value!r}: expected a whole number"
                       + (f" or one of {', '.join(sorted(items))}" if items else ""))
    number = int(value)
    if items and number not in items.values():
        raise FmuError(f"parameter {name} = {number}: not an item of the enumeration "
                       f"({', '.join(f'{k} = {v}' for k, v in sorted(items.items(), key=lambda kv: kv[1]))})")
    return number
