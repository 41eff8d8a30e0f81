"""The equilibrium-manifold study of Section III (Fig. 3, Fig. 4, the paper's claims): which slices to
trace, running them through an executor, and the files it writes.

`ManifoldStudy` says what to compute (cars, speeds, the LT2-CAR reference slices, the centre-of-mass
sensitivity of Fig. 4, parameter sweeps, the printed loss-function comparison); `run_manifold_study`
traces every slice through one executor (serial, local processes or Dask) and returns them grouped by
purpose (`ManifoldResults`); `write_manifold_outputs` writes manifold.csv, sensitivity.csv, sweep.csv,
printed_loss.csv, summary.txt, claims.json and the figures.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from harness.fmi import FmuError
from harness.manifold import (
    REQUIRED_COLUMNS,
    Slice,
    SliceExecutor,
    SliceLimits,
    SliceSpec,
    apply_overrides,
    lateral_friction_bound,
    make_executor,
    manifold_frame,
    run_slices,
    sweep_specs,
    understeer_gradient,
)
from harness.manifold_report import Claim, check_claims, plot_fig3, plot_fig4, summary_lines
from harness.presets import CarPreset, resolve_car

GROUPS = ("main", "lt2", "sensitivity", "sweeps", "printed")


@dataclass
class ManifoldStudy:
    """What the study computes (the defaults are the paper's Fig. 3 and Fig. 4)."""

    cars: Sequence[str] = ("saloon", "sports")          # preset names or parameter files
    speeds: Sequence[float] = (10.0, 20.0, 30.0, 40.0)  # m/s
    loss_function_form: str = "standard"
    compare_printed_loss: bool = False
    lt2_speeds: Sequence[float] = (20.0,)               # LT2-CAR reference slices (dashed in Fig. 3)
    sensitivity_b: Sequence[float] = (1.1, 1.3, 1.5)    # Fig. 4: b [m] at a fixed wheelbase
    sensitivity_speed: float = 40.0
    sensitivity_car: str = "sports"
    sweeps: Mapping[str, Sequence[float]] = field(default_factory=dict)
    max_slip_deg: float = 60.0
    fmu: str | None = None

    def __post_init__(self) -> None:
        for what, values in (("speeds", self.speeds), ("LT2-CAR speeds", self.lt2_speeds),
                             ("sensitivity speed", [self.sensitivity_speed])):
            for v in values:
                if not math.isfinite(v) or v <= 0:
                    raise ValueError(f"{what}: speed {v!r} m/s must be positive")
        if not (0 < self.max_slip_deg <= 90):
            raise ValueError(f"max slip angle {self.max_slip_deg} deg must lie in (0, 90]")


@dataclass
class ManifoldResults:
    """The traced slices, by purpose."""

    cars: dict[str, CarPreset]
    main: list[Slice]
    lt2: list[Slice]
    sensitivity: list[Slice]
    sweeps: list[Slice]
    printed: list[Slice]
    claims: list[Claim]
    summary: list[str]


def study_specs(study: ManifoldStudy, cars: Mapping[str, CarPreset]) -> dict[str, list[SliceSpec]]:
    """The slices of each group."""
    limit = math.radians(study.max_slip_deg)
    limits = SliceLimits(max_slip_angle=limit, max_steer=limit)
    common = dict(loss_function_form=study.loss_function_form, fmu=study.fmu, limits=limits)
    groups: dict[str, list[SliceSpec]] = {g: [] for g in GROUPS}
    for car in cars.values():
        groups["main"] += [SliceSpec(car=car.name, parameters=car.parameters, driven_axle=car.driven_axle, v=v,
                                     **common) for v in study.speeds]
        groups["lt2"] += [SliceSpec(car=car.name, parameters=car.parameters, driven_axle=car.driven_axle, v=v,
                                    variant="lt2_car", loss_function_form=study.loss_function_form, fmu=study.fmu,
                                    limits=SliceLimits(max_slip_angle=limit, max_steer=limit,
                                                       a_lat_max=lateral_friction_bound(car.parameters)))
                          for v in study.lt2_speeds]
        groups["sweeps"] += sweep_specs(car, car.name, study.sweeps, study.speeds, **common)
        if study.compare_printed_loss and study.loss_function_form != "printed":
            groups["printed"] += [SliceSpec(car=car.name, parameters=car.parameters, driven_axle=car.driven_axle,
                                            v=v, loss_function_form="printed", fmu=study.fmu, limits=limits,
                                            labels={"loss_function_form": "printed"}) for v in study.speeds]
    if study.sensitivity_b:
        scar = resolve_car(study.sensitivity_car)
        groups["sensitivity"] = [SliceSpec(car=scar.name, parameters=apply_overrides(scar, {"cg_b": b}),
                                           driven_axle=scar.driven_axle, v=study.sensitivity_speed,
                                           labels={"sweep": "cg_b", "sweep_value": float(b)}, **common)
                                 for b in study.sensitivity_b]
    return groups


LOSS_FORMS = {1: "standard", 2: "printed"}   # the FMU's loss_function_form values


def check_model_settings(study: ManifoldStudy, cars: Sequence[CarPreset]) -> None:
    """The study chooses the model variant of each slice (LT-CAR, the LT2-CAR references) and the loss
    function form (--loss-function-form): a car file that sets them otherwise would be silently overridden,
    so it is refused, saying how to get what it asks for."""
    for car in cars:
        if "variant" in car.parameters:
            raise ValueError(f"car {car.name}: its file sets variant = {car.parameters['variant']:g}, but the "
                             "manifold chooses the variant of each slice itself (LT-CAR slices, LT2-CAR references "
                             "with --lt2-speed): remove 'variant' from the car file")
        form = car.parameters.get("loss_function_form")
        if form is not None and LOSS_FORMS.get(int(form)) != study.loss_function_form:
            raise ValueError(f"car {car.name}: its file sets loss_function_form = {form:g} "
                             f"({LOSS_FORMS.get(int(form), 'unknown')}), but the study runs the "
                             f"{study.loss_function_form} form: pass --loss-function-form "
                             f"{LOSS_FORMS.get(int(form), '...')} or remove it from the car file")


def _fold_text(a_lat: float | None) -> str:
    return "no fold" if a_lat is None else f"{a_lat:.4f} m/s^2"


def run_manifold_study(study: ManifoldStudy, executor: SliceExecutor | None = None,
                       progress: bool = True) -> ManifoldResults:
    """Checks every car's parameters through the FMU, then traces all slices through the executor."""
    from harness.equilibrium import make_evaluator
    cars = {name: resolve_car(name) for name in study.cars}
    check_model_settings(study, list(cars.values()) + ([resolve_car(study.sensitivity_car)]
                                                        if study.sensitivity_b else []))
    by_label: dict[str, str] = {}
    for name, car in cars.items():   # results, plots and CSV rows are labelled by the car's name
        if car.name in by_label:
            raise ValueError(f"cars {by_label[car.name]!r} and {name!r} are both named {car.name!r} (a car file is "
                             "named after its file name): rename one so that their results can be told apart")
        by_label[car.name] = name
    for name, car in cars.items():   # let the FMU check every parameter set before any work is spread out
        try:
            make_evaluator(car.parameters, fmu=study.fmu, loss_function_form=study.loss_function_form).close()
        except FmuError as exc:
            raise ValueError(f"car {name}: {exc}") from None
    groups = study_specs(study, cars)
    flat = [(g, spec) for g in GROUPS for spec in groups[g]]
    own = executor is None
    executor = executor or make_executor()
    try:
        traced = run_slices([spec for _, spec in flat], executor, progress=progress, description="manifold slices")
    finally:
        if own:
            executor.close()
    by_group: dict[str, list[Slice]] = {g: [] for g in GROUPS}
    for (g, _), sl in zip(flat, traced):
        by_group[g].append(sl)
    claims = check_claims(by_group["main"] + by_group["lt2"], by_group["sensitivity"], by_group["printed"])
    lines = summary_lines(by_group["main"] + by_group["lt2"], claims, by_group["sensitivity"])
    if by_group["sweeps"]:
        lines += ["", "Parameter sweeps (one parameter at a time):"]
        for s in by_group["sweeps"]:
            k = understeer_gradient(s)
            lines.append(f"  {s.spec.car} {s.spec.labels['sweep']} = {s.spec.labels['sweep_value']:g}, "
                         f"v = {s.spec.v:g}: fold a_lat = {_fold_text(s.fold_a_lat)}, K_us(0) = {k['k_us_0']:+.5f}, "
                         f"unstable points: {int((s.max_real_eig > 1e-9).sum())}")
    return ManifoldResults(cars=cars, main=by_group["main"], lt2=by_group["lt2"],
                           sensitivity=by_group["sensitivity"], sweeps=by_group["sweeps"],
                           printed=by_group["printed"], claims=claims, summary=lines)


def write_manifold_outputs(results: ManifoldResults, out: str | Path, plots: bool = True) -> list[Path]:
    """Writes the study's files into out; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frame = manifold_frame(results.main + results.lt2)
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:  # pragma: no cover - guards the documented file format
        raise RuntimeError(f"manifold.csv would lack the columns {missing}")
    frame.to_csv(out / "manifold.csv", index=False)
    written = [out / "manifold.csv"]
    for name, group in (("sensitivity.csv", results.sensitivity), ("sweep.csv", results.sweeps),
                        ("printed_loss.csv", results.printed)):
        if group:
            manifold_frame(group).to_csv(out / name, index=False)
            written.append(out / name)
    (out / "summary.txt").write_text("\n".join(results.summary) + "\n")
    written.append(out / "summary.txt")
    from harness.manifold_report import summary_records  # the same numbers as records, for the report's tables
    (out / "summary.json").write_text(json.dumps(summary_records(results.main + results.lt2, results.sensitivity), indent=1))
    written.append(out / "summary.json")
    (out / "claims.json").write_text(json.dumps(
        [{"key": c.key, "paper": c.paper, "finding": c.finding, "reproduces": c.reproduces} for c in results.claims],
        indent=1))
    written.append(out / "claims.json")
    if plots:
        for car in results.cars.values():
            sl = [s for s in results.main if s.spec.car == car.name]
            ref = [s for s in results.lt2 if s.spec.car == car.name]
            written.append(plot_fig3(sl, ref, out / f"fig3_{car.name}.png"))
        if results.sensitivity:
            written.append(plot_fig4(results.sensitivity, out / f"fig4_{results.sensitivity[0].spec.car}.png"))
    return written
