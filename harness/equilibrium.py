"""Cornering equilibria of the LT-CAR FMU (Section III, equations (14)-(15)).

At fixed speed v, an equilibrium is eta = (a_lat, beta, delta, kappa) with

    x(eta) = (0, 0, 0, v cos beta, v sin beta, a_lat / v)   (states x, y, psi, v_x, v_y, psi_dot)
    u(eta) = (delta, kappa_front, kappa_rear)               (kappa on the driven axle, 0 on the other)
    l(eta) = (der(v_x), der(v_y), der(psi_dot))(x(eta), u(eta)) = 0,

evaluated through the FMU. At constant v, beta and psi_dot this is (14), and it is equivalent to the
three equations (15) with the equilibrium normal loads (the FMU solves the full extended system (12)).
D_l comes from the FMU's exact directional derivatives (fmi2GetDirectionalDerivative) and the chain
rule through x(eta), u(eta), which is plain geometry and no second copy of the model.

Positive a_lat, psi_dot and delta mean a right turn; beta is the side slip of the rear contact point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from harness.fmi import LoadedFmu, ModelEvaluationError, ModelExchangeEvaluator

ETA_NAMES: tuple[str, ...] = ("a_lat", "beta", "delta", "kappa")
DYNAMIC_STATES = slice(3, 6)          # v_x, v_y, psi_dot
OUTPUT_NAMES: tuple[str, ...] = (
    "beta_front", "beta_rear", "mu_front_x", "mu_front_y", "mu_rear_x", "mu_rear_y",
    "mu_front_x_body", "mu_front_y_body", "load_front", "load_rear", "det_extended_mass_matrix",
    "a_x", "a_y",
)


def check_speed(v: float) -> float:
    v = float(v)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"speed v = {v!r} m/s: must be a positive finite number")
    return v


@dataclass
class EquilibriumProblem:
    """l(eta) and D_l(eta) at one speed for one car, through one FMU instance."""

    evaluator: ModelExchangeEvaluator
    v: float
    driven_axle: str = "rear"

    def __post_init__(self) -> None:
        self.v = check_speed(self.v)
        if self.driven_axle not in ("front", "rear"):
            raise ValueError(f"driven_axle must be 'front' or 'rear', got {self.driven_axle!r}")
        self._kappa_index = 1 if self.driven_axle == "front" else 2

    # -- the maps eta -> (x, u)
    def state(self, eta: Sequence[float]) -> np.ndarray:
        a_lat, beta = float(eta[0]), float(eta[1])
        return np.array([0.0, 0.0, 0.0, self.v * math.cos(beta), self.v * math.sin(beta), a_lat / self.v])

    def input(self, eta: Sequence[float]) -> np.ndarray:
        u = np.zeros(3)
        u[0] = float(eta[2])
        u[self._kappa_index] = float(eta[3])
        return u

    def chain(self, eta: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """(dx/deta (6x4), du/deta (3x4))."""
        beta = float(eta[1])
        dx = np.zeros((6, 4))
        dx[5, 0] = 1.0 / self.v
        dx[3, 1] = -self.v * math.sin(beta)
        dx[4, 1] = self.v * math.cos(beta)
        du = np.zeros((3, 4))
        du[0, 2] = 1.0
        du[self._kappa_index, 3] = 1.0
        return dx, du

    # -- l and D_l
    def residual(self, eta: Sequence[float]) -> np.ndarray:
        return self.evaluator.derivatives(self.state(eta), self.input(eta))[DYNAMIC_STATES]

    def linearization(self, eta: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """The FMU's exact (df/dx, df/du) at the equilibrium point eta."""
        return self.evaluator.jacobian(self.state(eta), self.input(eta))

    def jacobian(self, eta: Sequence[float]) -> np.ndarray:
        fx, fu = self.linearization(eta)
        dx, du = self.chain(eta)
        return (fx @ dx + fu @ du)[DYNAMIC_STATES]

    def outputs(self, eta: Sequence[float], names: Sequence[str] = OUTPUT_NAMES) -> dict[str, float]:
        values = self.evaluator.outputs(self.state(eta), self.input(eta), list(names))
        return dict(zip(names, map(float, values)))

    def mirror(self, eta: Sequence[float]) -> np.ndarray:
        """The left/right mirror image of an equilibrium: (a_lat, beta, delta, kappa) -> (-a, -b, -d, k)."""
        a, b, d, k = map(float, eta)
        return np.array([-a, -b, -d, k])


def make_evaluator(parameters: Mapping[str, float | int | str], fmu: LoadedFmu | str | None = None,
                   variant: str = "lt_car", loss_function_form: str | None = None) -> ModelExchangeEvaluator:
    """An evaluator with the car's parameters and the requested variant (and loss function form)."""
    params: dict[str, float | int | str] = dict(parameters)
    params["variant"] = variant
    if loss_function_form is not None:
        params["loss_function_form"] = loss_function_form
    return ModelExchangeEvaluator(fmu=fmu, parameters=params)


__all__ = ["EquilibriumProblem", "ETA_NAMES", "OUTPUT_NAMES", "ModelEvaluationError", "check_speed",
           "make_evaluator"]
