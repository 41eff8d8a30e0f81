"""Slices of the equilibrium manifold (Section III), parameter sweeps and the executors that run them.

A slice is the curve of equilibria eta = (a_lat, beta, delta, kappa) at one speed v, traced by the
predictor-corrector continuation (harness.continuation) from eta = 0 through the fold (the maximum
lateral acceleration) and on along the other branch until the tires (or the model) give out. Every
point carries the FMU's outputs (tire slips, force coefficients, axle loads) and the eigenvalues of
the linearized (v_x, v_y, psi_dot) dynamics (harness.stability).

Slices are independent, so sets of them (cars x speeds, parameter sweeps) run through one executor
interface: serial, local processes (concurrent.futures, the default) or a Dask distributed cluster.
"""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Protocol, Sequence

import numpy as np
import pandas as pd

from harness.continuation import ContinuationError, ContinuationOptions, refine_turning_point, trace_curve
from harness.equilibrium import EquilibriumProblem, ModelEvaluationError, check_speed, make_evaluator
from harness.fmi import LoadedFmu
from harness.presets import CarPreset
from harness.stability import eigen_stability

# a_lat is scaled by g, angles and slips are O(0.1 .. 1): the arclength weighs them comparably
ETA_SCALE = np.array([9.81, 1.0, 1.0, 1.0])
DEFAULT_OPTIONS = ContinuationOptions(step_initial=0.02, step_max=0.04, step_min=1e-7, tol=1e-11,
                                      max_steps=1500)
REQUIRED_COLUMNS = ("car", "v", "a_lat", "beta", "delta", "kappa", "beta_front", "beta_rear",
                    "mu_x_front", "mu_x_rear", "load_front", "load_rear", "max_real_eig", "branch")


@dataclass(frozen=True)
class SliceLimits:
    """Where a slice stops although the model would still evaluate (the tires "give out")."""

    max_slip_angle: float = math.radians(60.0)   # |beta_front|, |beta_rear|
    max_steer: float = math.radians(60.0)        # |delta|
    max_kappa: float = 0.98                      # |kappa| (the FMU accepts |kappa| <= 1)
    stop_on_axle_lift: bool = True               # a negative axle load leaves the contact model
    a_lat_max: float | None = None               # stop once |a_lat| exceeds this (e.g. LT2-CAR)
    after_fold: bool = True                      # continue past the first fold

    def __post_init__(self) -> None:
        for name in ("max_slip_angle", "max_steer", "max_kappa"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"slice limit {name} = {value!r} must be positive")
        if self.a_lat_max is not None and not (math.isfinite(self.a_lat_max) and self.a_lat_max > 0):
            raise ValueError(f"slice limit a_lat_max = {self.a_lat_max!r} must be positive")


@dataclass(frozen=True)
class SliceSpec:
    """Everything a worker needs to trace one slice (picklable)."""

    car: str
    parameters: Mapping[str, float]
    driven_axle: str
    v: float
    variant: str = "lt_car"
    loss_function_form: str = "standard"
    direction: int = 1                          # +1 right turn (a_lat > 0), -1 left turn
    limits: SliceLimits = field(default_factory=SliceLimits)
    options: ContinuationOptions = DEFAULT_OPTIONS
    labels: Mapping[str, Any] = field(default_factory=dict)   # sweep values, written as columns
    fmu: str | None = None

    def __post_init__(self) -> None:
        check_speed(self.v)
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 (right turn) or -1 (left turn), got {self.direction!r}")
        if self.driven_axle not in ("front", "rear"):
            raise ValueError(f"driven_axle must be 'front' or 'rear', got {self.driven_axle!r}")


@dataclass
class Slice:
    spec: SliceSpec
    eta: np.ndarray                  # (N, 4) a_lat, beta, delta, kappa
    tangent: np.ndarray              # (N, 4) unit tangents in scaled coordinates, oriented
    residual: np.ndarray             # (N,) ||l(eta)||
    arclength: np.ndarray            # (N,) scaled arclength
    outputs: dict[str, np.ndarray]   # FMU outputs at each point
    eigenvalues: np.ndarray          # (N, 3) complex, decreasing real part
    branch: np.ndarray               # (N,) 'before_fold' | 'fold' | 'after_fold'
    fold_index: int | None           # index of the (refined) fold point in the arrays, if any
    turning_points: list[int]        # indices of all refined a_lat turning points
    stop_reason: str
    corrector_iterations: int
    rejected_steps: int
    seconds: float

    @property
    def a_lat(self) -> np.ndarray:
        return self.eta[:, 0]

    @property
    def max_real_eig(self) -> np.ndarray:
        return self.eigenvalues[:, 0].real

    @property
    def fold_a_lat(self) -> float | None:
        return None if self.fold_index is None else float(self.eta[self.fold_index, 0])

    @property
    def max_abs_a_lat(self) -> float:
        return float(np.max(np.abs(self.eta[:, 0])))

    def points_past_fold(self) -> int:
        return int(np.sum(self.branch == "after_fold"))

    def frame(self) -> pd.DataFrame:
        o = self.outputs
        data: dict[str, Any] = {
            "car": self.spec.car, "variant": self.spec.variant, "v": self.spec.v,
            "direction": self.spec.direction, "point": np.arange(len(self.eta)),
            "a_lat": self.eta[:, 0], "beta": self.eta[:, 1], "delta": self.eta[:, 2], "kappa": self.eta[:, 3],
            "psi_dot": self.eta[:, 0] / self.spec.v,
            "beta_front": o["beta_front"], "beta_rear": o["beta_rear"],
            "mu_x_front": o["mu_front_x"], "mu_x_rear": o["mu_rear_x"],
            "mu_y_front": o["mu_front_y"], "mu_y_rear": o["mu_rear_y"],
            "mu_x_front_body": o["mu_front_x_body"],
            "load_front": o["load_front"], "load_rear": o["load_rear"],
            "max_real_eig": self.max_real_eig, "stable": self.max_real_eig < 0.0,
            "branch": self.branch, "residual": self.residual, "arclength": self.arclength,
            "det_extended_mass_matrix": o["det_extended_mass_matrix"],
        }
        for k in range(3):
            data[f"eig{k + 1}_re"] = self.eigenvalues[:, k].real
            data[f"eig{k + 1}_im"] = self.eigenvalues[:, k].imag
        frame = pd.DataFrame(data)
        for key, value in self.spec.labels.items():
            frame.insert(1, key, value)
        return frame


# ------------------------------------------------------------------------------------ tracing

_LOADED: dict[str, LoadedFmu] = {}


def _loaded_fmu(path: str | None) -> LoadedFmu:
    """One extracted FMU per process and path (workers reuse it for all their slices)."""
    key = str(path) if path is not None else ""
    if key not in _LOADED:
        _LOADED[key] = LoadedFmu.load(path)
    return _LOADED[key]


def _stop_test(problem: EquilibriumProblem, limits: SliceLimits, direction: int,
               fold_seen: Callable[[], bool]) -> Callable[[np.ndarray], str | None]:
    def stop(eta: np.ndarray) -> str | None:
        o = problem.outputs(eta, ("beta_front", "beta_rear", "load_front", "load_rear"))
        if abs(o["beta_rear"]) > limits.max_slip_angle:
            return f"rear slip angle |beta_rear| = {math.degrees(abs(o['beta_rear'])):.1f} deg beyond the " \
                   f"{math.degrees(limits.max_slip_angle):.0f} deg limit"
        if abs(o["beta_front"]) > limits.max_slip_angle:
            return f"front slip angle |beta_front| = {math.degrees(abs(o['beta_front'])):.1f} deg beyond the " \
                   f"{math.degrees(limits.max_slip_angle):.0f} deg limit"
        if abs(eta[2]) > limits.max_steer:
            return f"steering angle |delta| = {math.degrees(abs(eta[2])):.1f} deg beyond the " \
                   f"{math.degrees(limits.max_steer):.0f} deg limit"
        if abs(eta[3]) > limits.max_kappa:
            return f"longitudinal slip |kappa| = {abs(eta[3]):.3f} beyond the {limits.max_kappa:g} limit"
        if limits.stop_on_axle_lift and min(o["load_front"], o["load_rear"]) < 0.0:
            return f"an axle lifts (load_front = {o['load_front']:.0f} N, load_rear = {o['load_rear']:.0f} N)"
        if limits.a_lat_max is not None and abs(eta[0]) > limits.a_lat_max:
            return f"|a_lat| beyond the requested {limits.a_lat_max:g} m/s^2"
        if fold_seen():
            if not limits.after_fold:
                return "passed the fold (after_fold = False)"
            if direction * eta[0] <= 0.0:
                return "the branch came back to a_lat = 0"
        return None
    return stop


def trace_slice(spec: SliceSpec, evaluator=None) -> Slice:
    """Traces one slice through the FMU. evaluator: an already configured ModelExchangeEvaluator."""
    start = time.perf_counter()
    own = evaluator is None
    if own:
        evaluator = make_evaluator(spec.parameters, fmu=_loaded_fmu(spec.fmu), variant=spec.variant,
                                   loss_function_form=spec.loss_function_form)
    try:
        problem = EquilibriumProblem(evaluator, spec.v, spec.driven_axle)
        turned = {"seen": False}
        base_stop = _stop_test(problem, spec.limits, spec.direction, lambda: turned["seen"])
        # the fold is passed once a_lat stops growing (in the turn's direction) along the curve
        history: list[float] = []

        def stop_with_fold(eta: np.ndarray) -> str | None:
            history.append(spec.direction * float(eta[0]))
            if len(history) >= 2 and history[-1] < history[-2]:
                turned["seen"] = True
            return base_stop(eta)

        result = trace_curve(problem.residual, problem.jacobian, np.zeros(4),
                             direction=[spec.direction, 0.0, 0.0, 0.0], options=spec.options,
                             scale=ETA_SCALE, stop=stop_with_fold, recoverable=(ModelEvaluationError,))
        eta, tangents = result.points, result.tangents
        norms, arc = result.residual_norms, result.arclength

        # refine every turning point of a_lat (sign change of the tangent's a_lat component)
        ta = spec.direction * tangents[:, 0]
        turning: list[int] = []
        inserted = 0
        eta_l, tan_l, norm_l, arc_l = list(eta), list(tangents), list(norms), list(arc)
        for i in range(len(ta) - 1):
            if np.sign(ta[i]) != np.sign(ta[i + 1]) and ta[i] != 0.0:
                try:
                    p, t = refine_turning_point(problem.residual, problem.jacobian, eta[i], eta[i + 1], 0,
                                                scale=ETA_SCALE, tol=spec.options.tol)
                except (ContinuationError, ModelEvaluationError, np.linalg.LinAlgError):
                    continue
                if np.dot(t, tangents[i]) < 0:
                    t = -t
                k = i + 1 + inserted
                eta_l.insert(k, p)
                tan_l.insert(k, t)
                norm_l.insert(k, float(np.linalg.norm(problem.residual(p))))
                arc_l.insert(k, arc[i] + float(np.linalg.norm((p - eta[i]) / ETA_SCALE)))
                turning.append(k)
                inserted += 1
        eta, tangents = np.array(eta_l), np.array(tan_l)
        norms, arc = np.array(norm_l), np.array(arc_l)
        fold_index = turning[0] if turning else None
        branch = np.full(len(eta), "before_fold", dtype=object)
        if fold_index is not None:
            branch[fold_index] = "fold"
            branch[fold_index + 1:] = "after_fold"

        names = ("beta_front", "beta_rear", "mu_front_x", "mu_front_y", "mu_rear_x", "mu_rear_y",
                 "mu_front_x_body", "mu_front_y_body", "load_front", "load_rear", "det_extended_mass_matrix")
        outputs = {n: np.empty(len(eta)) for n in names}
        eigs = np.empty((len(eta), 3), dtype=complex)
        for i, p in enumerate(eta):
            values = problem.outputs(p, names)
            for n in names:
                outputs[n][i] = values[n]
            fx, _ = problem.linearization(p)
            eigs[i] = eigen_stability(fx).eigenvalues
    finally:
        if own:
            evaluator.close()
    return Slice(spec=spec, eta=eta, tangent=tangents, residual=norms, arclength=arc, outputs=outputs,
                 eigenvalues=eigs, branch=branch, fold_index=fold_index, turning_points=turning,
                 stop_reason=result.stop_reason, corrector_iterations=result.corrector_iterations,
                 rejected_steps=result.rejected_steps, seconds=time.perf_counter() - start)


def _trace_task(spec: SliceSpec) -> Slice:
    """Top-level (picklable) task run by the executors' workers."""
    return trace_slice(spec)


# ---------------------------------------------------------------------------------- executors

class SliceExecutor(Protocol):
    """Runs picklable tasks; `imap` yields (index, result) as tasks finish."""

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterable[tuple[int, Any]]: ...

    def close(self) -> None: ...


class SerialExecutor:
    def imap(self, fn, items):
        for i, item in enumerate(items):
            yield i, fn(item)

    def close(self) -> None:
        pass


class ProcessExecutor:
    """Local worker processes through concurrent.futures (the default)."""

    def __init__(self, max_workers: int | None = None) -> None:
        if max_workers is not None and max_workers < 1:
            raise ValueError(f"--workers must be at least 1, got {max_workers}")
        self.max_workers = max_workers or max(1, min(8, os.cpu_count() or 1))
        self._pool: ProcessPoolExecutor | None = None

    def imap(self, fn, items):
        from concurrent.futures import as_completed
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.max_workers)
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class DaskExecutor:
    """A Dask distributed cluster: pass a scheduler address (tcp://host:port) or a Client.

    The workers need this package installed and the FMU at the same path (or LTCAR_FMU set)."""

    def __init__(self, address: str | None = None, client: Any = None, timeout: float = 10.0) -> None:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - dask is a dependency
            raise RuntimeError("the Dask executor needs dask[distributed] (pip install 'dask[distributed]')") from exc
        if client is None:
            if not address:
                raise ValueError("DaskExecutor needs a scheduler address such as tcp://127.0.0.1:8786")
            try:
                client = Client(address, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                raise RuntimeError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
            self._own = True
        else:
            self._own = False
        self.client = client

    def imap(self, fn, items):
        from distributed import as_completed
        futures = self.client.map(fn, list(items), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            yield index[fut.key], fut.result()

    def close(self) -> None:
        if self._own:
            self.client.close()


def make_executor(dask: str | None = None, workers: int | None = None) -> SliceExecutor:
    """Dask when a scheduler address is given, else local processes (serial for workers == 1)."""
    if dask:
        return DaskExecutor(address=dask)
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)


def run_slices(specs: Sequence[SliceSpec], executor: SliceExecutor | None = None,
               progress: bool = True, description: str = "slices") -> list[Slice]:
    """Traces all specs through the executor (serial if None), in the order given."""
    specs = list(specs)
    executor = executor or SerialExecutor()
    results: list[Slice | None] = [None] * len(specs)
    from tqdm import tqdm
    with tqdm(total=len(specs), desc=description, unit="slice", disable=not progress, leave=False) as bar:
        for i, result in executor.imap(_trace_task, specs):
            results[i] = result
            bar.update(1)
    return [r for r in results if r is not None]


def manifold_frame(slices: Sequence[Slice]) -> pd.DataFrame:
    return pd.concat([s.frame() for s in slices], ignore_index=True) if slices else pd.DataFrame()


# ------------------------------------------------------------------------------------ sweeps

TIRE_FRICTION = ("d_x_front", "d_y_front", "d_x_rear", "d_y_rear")
SPECIAL_SWEEP_KEYS = {
    "cg_b": "rear contact to centre of mass distance b at a fixed wheelbase a + b",
    "tire_scale": "factor on the tire peak coefficients d_x, d_y of both axles",
}


def apply_overrides(car: CarPreset, overrides: Mapping[str, float]) -> dict[str, float]:
    """The car's parameters with sweep overrides: FMU parameter names, `cg_b` (b at fixed a + b)
    or `tire_scale` (peak friction factor)."""
    params = dict(car.parameters)
    for key, value in overrides.items():
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"sweep value {key} = {value!r} is not a finite number")
        if key == "cg_b":
            wheelbase = car.parameters["a"] + car.parameters["b"]
            if not 0.0 < value < wheelbase:
                raise ValueError(f"cg_b = {value} must lie strictly between 0 and the wheelbase {wheelbase:g} m")
            params["b"], params["a"] = value, wheelbase - value
        elif key == "tire_scale":
            if value <= 0.0:
                raise ValueError(f"tire_scale = {value} must be positive")
            for name in TIRE_FRICTION:
                params[name] = car.parameters[name] * value
        elif key in car.parameters or key in ("v_min", "det_tolerance"):
            params[key] = value
        else:
            raise ValueError(f"unknown sweep parameter {key!r}: use an FMU parameter name "
                             f"({', '.join(sorted(car.parameters))}) or one of {', '.join(SPECIAL_SWEEP_KEYS)}")
    return params


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """'name=v1,v2,...' -> (name, [v1, v2, ...])."""
    if "=" not in text:
        raise ValueError(f"--sweep {text!r}: expected NAME=V1,V2,... (e.g. m=1300,1480)")
    name, _, values = text.partition("=")
    name = name.strip()
    out = []
    for item in values.split(","):
        try:
            out.append(float(item))
        except ValueError:
            raise ValueError(f"--sweep {name}: {item!r} is not a number") from None
    if not name or not out:
        raise ValueError(f"--sweep {text!r}: expected NAME=V1,V2,...")
    return name, out


def sweep_specs(car: CarPreset, car_label: str, sweeps: Mapping[str, Sequence[float]], speeds: Sequence[float],
                **spec_kwargs: Any) -> list[SliceSpec]:
    """One slice per (sweep value, speed); each sweep parameter is varied on its own (one at a time)."""
    specs = []
    for key, values in sweeps.items():
        for value in values:
            params = apply_overrides(car, {key: value})
            for v in speeds:
                specs.append(SliceSpec(car=car_label, parameters=params, driven_axle=car.driven_axle, v=v,
                                       labels={"sweep": key, "sweep_value": float(value)}, **spec_kwargs))
    return specs


# ---------------------------------------------------------------------------------- analysis

LINEAR_SLIP = math.radians(5.0)   # the paper's linear region: beta_r, beta_f < 5 deg


def understeer_gradient(sl: Slice) -> dict[str, float]:
    """K_us = d delta / d a_lat - (a + b) / v^2 in the linear region.

    k_us_0: from the exact kernel tangent at eta = 0 (the linear limit, no differencing);
    k_us_fit: slope of a least-squares line through the origin for the before-fold points whose
    slips stay below 5 deg, minus K_a (what one reads off Fig. 3c/g)."""
    p = sl.spec.parameters
    k_a = (p["a"] + p["b"]) / sl.spec.v ** 2
    t0 = sl.tangent[0] * ETA_SCALE
    k0 = float(t0[2] / t0[0]) - k_a
    mask = (sl.branch == "before_fold") & (np.abs(sl.outputs["beta_front"]) < LINEAR_SLIP) \
        & (np.abs(sl.outputs["beta_rear"]) < LINEAR_SLIP) & (sl.a_lat != 0.0)
    a, d = sl.a_lat[mask], sl.eta[mask, 2]
    fit = float(np.dot(a, d) / np.dot(a, a)) - k_a if len(a) >= 2 else float("nan")
    return {"k_a": k_a, "k_us_0": k0, "k_us_fit": fit,
            "linear_region_a_lat": float(np.max(np.abs(a))) if len(a) else float("nan")}


def stability_crossings(sl: Slice) -> list[tuple[float, str, str]]:
    """(a_lat, branch, 'stable->unstable' | 'unstable->stable') where max Re(eig) crosses 0,
    a_lat linearly interpolated between the two neighbouring points."""
    lam = sl.max_real_eig
    out = []
    for i in range(len(lam) - 1):
        if (lam[i] < 0) != (lam[i + 1] < 0):
            w = lam[i] / (lam[i] - lam[i + 1])
            a = float(sl.a_lat[i] + w * (sl.a_lat[i + 1] - sl.a_lat[i]))
            kind = "stable->unstable" if lam[i] < 0 else "unstable->stable"
            out.append((a, str(sl.branch[i + 1]), kind))
    return out


def counter_steering(sl: Slice) -> np.ndarray:
    """Mask of equilibria steered against the turn: sign(delta) opposite to sign(a_lat)."""
    return (sl.eta[:, 2] * sl.eta[:, 0] < 0.0) & (np.abs(sl.eta[:, 0]) > 0.0)


def friction_bound(parameters: Mapping[str, float]) -> float:
    """Upper bound on the centre-of-mass acceleration from the tire peaks: every tire force has
    |mu_x| <= d_x and |mu_y| <= d_y, the axle loads sum to m g (the vertical balance), so
    m |a_cm| <= sum_i load_i sqrt(d_x,i^2 + d_y,i^2) <= m g max_i sqrt(d_x,i^2 + d_y,i^2)."""
    g = parameters["g"]
    return g * max(math.hypot(parameters[f"d_x_{ax}"], parameters[f"d_y_{ax}"]) for ax in ("front", "rear"))


def lateral_friction_bound(parameters: Mapping[str, float]) -> float:
    """g max(d_y): the lateral-only peak, the usual 'mu g' limit on a_lat."""
    return parameters["g"] * max(parameters["d_y_front"], parameters["d_y_rear"])


def centre_of_mass_acceleration(sl: Slice, index: int) -> float:
    """|a_cm| at an equilibrium: the body turns at psi_dot about the circle's centre; the rear contact
    point moves at v along beta, the centre of mass sits b ahead of it (rigid-body kinematics)."""
    a_lat, beta = sl.eta[index, 0], sl.eta[index, 1]
    v, b = sl.spec.v, sl.spec.parameters["b"]
    r = a_lat / v
    # a_cm = a_rear + r x (r x b e_x): a_rear = a_lat n (n normal to the velocity), plus -r^2 b e_x
    ax = -a_lat * math.sin(beta) - r * r * b
    ay = a_lat * math.cos(beta)
    return math.hypot(ax, ay)
