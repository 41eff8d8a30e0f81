"""The LT-CAR car that matches a commonroad MB reference car (vehicle 1, 2 or 3, or a parameter file;
default vehicle 2, BMW 320i; harness/reference/vehicles.py). The preset is named after the car
(ford_escort, bmw320i, vw_vanagon) and drives the car's own driven axle (commonroad T_se).

Mass and geometry come from the reference's parameter set; the Magic Formula coefficients of
Appendix A are fitted by nonlinear least squares (scipy.optimize.least_squares) to the reference
tire's force curves per unit load, pure and combined slip, at each axle's nominal (static) wheel
load, as the paper did for its Adams car. The reference curves are commonroad's own tire functions
(`vehiclemodels.utils.tire_model`, camber 0); the LT-CAR curves are evaluated through the FMU
(harness.fmi.ModelExchangeEvaluator, outputs mu_front_x/y and mu_rear_x/y), never re-implemented.

Sign conventions of the comparison (the FMU's): kappa > 0 traction (commonroad's s = -kappa),
slip angle beta of the NED wheel frame (commonroad's alpha = -beta), lateral force positive right
(commonroad's F_y = -F_y,NED).

Fitting in two stages, per axle: (1) the pure-slip coefficients d, c, b, e of x and y on the pure
curves; (2) the loss-function coefficients c_xbeta, r_bx1, r_bx2, c_ykappa, r_by1, r_by2 on the
combined curves with the pure ones held; then (3) all fourteen together on all curves.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from harness.fmi import LoadedFmu, ModelEvaluationError, ModelExchangeEvaluator

FITTED_DIR = Path(__file__).resolve().parent / "data" / "fitted"
PRESET_NAME = "bmw320i"
AXLES = ("front", "rear")
PURE_X = ("d_x", "c_x", "b_x", "e_x")
PURE_Y = ("d_y", "c_y", "b_y", "e_y")
COMB_X = ("c_xbeta", "r_bx1", "r_bx2")
COMB_Y = ("c_ykappa", "r_by1", "r_by2")
TIRE_KEYS = PURE_X + COMB_X + PURE_Y + COMB_Y
# lower/upper bounds of the coefficients during the fit (keep the Magic Formula well-shaped)
BOUNDS = {"d_x": (0.3, 2.5), "c_x": (0.8, 2.5), "b_x": (1.0, 60.0), "e_x": (-5.0, 0.99),
          "d_y": (0.3, 2.5), "c_y": (0.8, 2.5), "b_y": (1.0, 60.0), "e_y": (-5.0, 0.99),
          "c_xbeta": (0.2, 3.0), "r_bx1": (0.5, 60.0), "r_bx2": (0.0, 60.0),
          "c_ykappa": (0.2, 3.0), "r_by1": (0.5, 60.0), "r_by2": (0.0, 60.0)}
# slip grids of the fit (kappa: longitudinal slip; beta: slip angle [rad])
KAPPA_PURE = np.linspace(-0.4, 0.4, 81)
BETA_PURE = np.linspace(-0.25, 0.25, 81)
KAPPA_COMB = np.linspace(-0.3, 0.3, 31)
BETA_COMB = np.array([-0.15, -0.08, -0.04, 0.04, 0.08, 0.15])
BETA_COMB_Y = np.linspace(-0.2, 0.2, 31)
KAPPA_COMB_Y = np.array([-0.2, -0.1, -0.05, 0.05, 0.1, 0.2])
EVAL_SPEED = 20.0  # m/s: speed of the FMU points (the tire curves do not depend on it)


# ------------------------------------------------------------------------------------- reference


def reference_vehicle(vehicle=None):
    """The commonroad parameter set (vehiclemodels object) of `vehicle` (a ReferenceVehicle, or 1|2|3|FILE;
    default vehicle 2)."""
    from harness.reference.vehicles import ReferenceVehicle, load_vehicle
    return (vehicle if isinstance(vehicle, ReferenceVehicle) else load_vehicle(vehicle)).p


def nominal_wheel_loads(p=None) -> dict[str, float]:
    """Static load of one wheel of each axle [N] (the MB model's initial tire deflection)."""
    p = p or reference_vehicle()
    g = 9.81
    return {"front": (p.m_s * g * p.b / (p.a + p.b) + p.m_uf * g) / 2.0,
            "rear": (p.m_s * g * p.a / (p.a + p.b) + p.m_ur * g) / 2.0}


def reference_mu(kappa: np.ndarray, beta: np.ndarray, F_z: float, p=None) -> tuple[np.ndarray, np.ndarray]:
    """commonroad's combined-slip tire forces per unit load (camber 0), in the FMU's conventions."""
    import vehiclemodels.utils.tire_model as tm
    p = p or reference_vehicle()
    tp = p.tire
    kappa = np.broadcast_to(np.asarray(kappa, float), np.broadcast(kappa, beta).shape)
    beta = np.broadcast_to(np.asarray(beta, float), kappa.shape)
    mx = np.empty(kappa.shape)
    my = np.empty(kappa.shape)
    for idx in np.ndindex(kappa.shape):
        s = -float(kappa[idx])           # commonroad slip: braking positive
        alpha = -float(beta[idx])        # commonroad slip angle: ISO (y left)
        F0x = tm.formula_longitudinal(s, 0.0, F_z, tp)
        F0y, mu_y = tm.formula_lateral(alpha, 0.0, F_z, tp)
        Fx = tm.formula_longitudinal_comb(s, alpha, F0x, tp)
        Fy = tm.formula_lateral_comb(s, alpha, 0.0, mu_y, F_z, F0y, tp)
        mx[idx] = Fx / F_z
        my[idx] = -Fy / F_z              # NED: positive right
    return mx, my


@dataclass(frozen=True)
class CurveSet:
    """The slip points of the fit and the reference's force coefficients there, for one axle."""

    kappa: np.ndarray
    beta: np.ndarray
    mu_x: np.ndarray
    mu_y: np.ndarray
    groups: dict  # name -> index array: pure_x, pure_y, comb_x, comb_y

    @classmethod
    def build(cls, F_z: float, p=None) -> "CurveSet":
        parts = {
            "pure_x": (KAPPA_PURE, np.zeros_like(KAPPA_PURE)),
            "pure_y": (np.zeros_like(BETA_PURE), BETA_PURE),
            "comb_x": tuple(a.ravel() for a in np.meshgrid(KAPPA_COMB, BETA_COMB, indexing="ij")),
            "comb_y": tuple(a.ravel() for a in np.meshgrid(KAPPA_COMB_Y, BETA_COMB_Y, indexing="ij")),
        }
        ks, bs, groups, n = [], [], {}, 0
        for name, (k, b) in parts.items():
            ks.append(k)
            bs.append(b)
            groups[name] = np.arange(n, n + len(k))
            n += len(k)
        kappa = np.concatenate(ks)
        beta = np.concatenate(bs)
        mx, my = reference_mu(kappa, beta, F_z, p)
        return cls(kappa, beta, mx, my, groups)


# ------------------------------------------------------------------------------------------ LT-CAR


class LtcarTires:
    """Evaluates the FMU's tire force coefficients at slip points, for given tire parameters.

    One FMU state per slip point: v_x = EVAL_SPEED, v_y = v_x tan(beta), psi_dot = 0, delta = 0, so
    both contact points have slip angle beta; the inputs kappa_front/kappa_rear set the slips.
    """

    def __init__(self, fmu: LoadedFmu | str | None = None, base_parameters: dict | None = None) -> None:
        self.fmu = fmu if isinstance(fmu, LoadedFmu) else LoadedFmu.load(fmu)
        self.base = dict(base_parameters or {})
        self.evaluations = 0

    def mu(self, parameters: dict, kf: np.ndarray, kr: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """(n, 4) array of mu_front_x, mu_front_y, mu_rear_x, mu_rear_y."""
        self.evaluations += 1
        names = ["mu_front_x", "mu_front_y", "mu_rear_x", "mu_rear_y"]
        out = np.empty((len(beta), 4))
        with ModelExchangeEvaluator(self.fmu, {**self.base, **parameters}, instance_name="tire_fit") as ev:
            for i, (a, b, c) in enumerate(zip(kf, kr, beta)):
                x = (0.0, 0.0, 0.0, EVAL_SPEED, EVAL_SPEED * math.tan(c), 0.0)
                try:
                    out[i] = ev.outputs(x, (0.0, a, b), names)
                except ModelEvaluationError:
                    out[i] = np.nan
        return out


# --------------------------------------------------------------------------------------------- fit


def _start_values(p) -> dict[str, float]:
    """Start of the fit: the commonroad coefficients mapped onto the paper's formula (exact for pure
    slip up to commonroad's small shifts) and the paper's loss-function values."""
    t = p.tire
    return {"d_x": t.p_dx1, "c_x": t.p_cx1, "b_x": t.p_kx1 / (t.p_cx1 * t.p_dx1), "e_x": t.p_ex1,
            "d_y": t.p_dy1, "c_y": t.p_cy1, "b_y": abs(t.p_ky1) / (t.p_cy1 * t.p_dy1), "e_y": t.p_ey1,
            "c_xbeta": t.r_cx1, "r_bx1": t.r_bx1, "r_bx2": abs(t.r_bx2),
            "c_ykappa": t.r_cy1, "r_by1": t.r_by1, "r_by2": abs(t.r_by2)}


def _stats(res: np.ndarray) -> dict[str, float]:
    return {"rms": float(np.sqrt(np.mean(res**2))), "max": float(np.max(np.abs(res)))}


def fit(fmu: LoadedFmu | str | None = None, progress=None, vehicle=None) -> dict:
    """Fits both axles of `vehicle` (a ReferenceVehicle or 1|2|3|FILE, default vehicle 2); returns the preset
    dictionary (parameters, driven axle, residuals, provenance)."""
    from harness.reference.vehicles import ReferenceVehicle, load_vehicle
    veh = vehicle if isinstance(vehicle, ReferenceVehicle) else load_vehicle(vehicle)
    p = veh.p
    loads = nominal_wheel_loads(p)
    curves = {ax: CurveSet.build(loads[ax], p) for ax in AXLES}
    start = _start_values(p)
    car = car_parameters(p)
    tires = LtcarTires(fmu, base_parameters=car)
    params = {f"{k}_{ax}": v for ax in AXLES for k, v in start.items()}
    t0 = time.time()

    # the FMU evaluates front and rear at once: fit both axles together, stage by stage
    n = {ax: len(curves[ax].beta) for ax in AXLES}
    assert n["front"] == n["rear"]
    cf, cr = curves["front"], curves["rear"]

    def residual_vector(prm: dict, groups: Sequence[str]) -> np.ndarray:
        mu = tires.mu(prm, cf.kappa, cr.kappa, cf.beta)
        if not np.array_equal(cf.beta, cr.beta):
            raise AssertionError("front and rear curves must share the slip-angle grid")
        res = []
        for g in groups:
            for c, (ix, iy) in ((cf, (0, 1)), (cr, (2, 3))):
                idx = c.groups[g]
                col, ref = (ix, c.mu_x) if g.endswith("_x") else (iy, c.mu_y)
                res.append(mu[idx, col] - ref[idx])
        r = np.concatenate(res)
        return np.where(np.isfinite(r), r, 10.0)

    stages = [
        ("pure", PURE_X + PURE_Y, ("pure_x", "pure_y")),
        ("combined", COMB_X + COMB_Y, ("comb_x", "comb_y")),
        ("all", TIRE_KEYS, ("pure_x", "pure_y", "comb_x", "comb_y")),
    ]
    history = []
    for stage, keys, groups in stages:
        names = [f"{k}_{ax}" for ax in AXLES for k in keys]
        lo = np.array([BOUNDS[nm.rsplit("_", 1)[0]][0] for nm in names])
        hi = np.array([BOUNDS[nm.rsplit("_", 1)[0]][1] for nm in names])
        x0 = np.clip(np.array([params[nm] for nm in names]), lo + 1e-9, hi - 1e-9)

        def fun(xv, names=names, groups=groups):
            prm = dict(params)
            prm.update(zip(names, xv))
            return residual_vector(prm, groups)
        sol = least_squares(fun, x0, bounds=(lo, hi), x_scale="jac", diff_step=1e-6, max_nfev=200)
        params.update(zip(names, sol.x))
        history.append({"stage": stage, "cost": float(sol.cost), "nfev": int(sol.nfev), "status": int(sol.status)})
        if progress:
            progress(stage)

    # residuals per axle and curve with the final parameters
    mu = tires.mu(params, cf.kappa, cr.kappa, cf.beta)
    residuals = {}
    for ax, c, (ix, iy) in (("front", cf, (0, 1)), ("rear", cr, (2, 3))):
        residuals[ax] = {}
        for g, idx in c.groups.items():
            col, ref = (ix, c.mu_x) if g.endswith("_x") else (iy, c.mu_y)
            residuals[ax][g] = _stats(mu[idx, col] - ref[idx])
        allres = np.concatenate([mu[c.groups[g], ix if g.endswith("_x") else iy]
                                 - (c.mu_x if g.endswith("_x") else c.mu_y)[c.groups[g]] for g in c.groups])
        residuals[ax]["all"] = _stats(allres)
    start_mu = tires.mu({f"{k}_{ax}": v for ax in AXLES for k, v in start.items()}, cf.kappa, cr.kappa, cf.beta)
    start_res = {}
    for ax, c, (ix, iy) in (("front", cf, (0, 1)), ("rear", cr, (2, 3))):
        r = np.concatenate([start_mu[c.groups[g], ix if g.endswith("_x") else iy]
                            - (c.mu_x if g.endswith("_x") else c.mu_y)[c.groups[g]] for g in c.groups])
        start_res[ax] = _stats(r)

    full = dict(car)
    full.update({k: float(v) for k, v in sorted(params.items())})
    return {
        "description": (f"LT-CAR car matching the commonroad MB reference {veh.title}: mass data of its "
                        f"parameter set, Appendix A tire coefficients fitted to its tire model"),
        "name": veh.name,
        "driven_axle": veh.driven_axle,
        "parameters": full,
        "fit": {
            "method": "scipy.optimize.least_squares (trf, bounds), stages: " + ", ".join(h["stage"] for h in history),
            "stages": history,
            "residuals_mu": residuals,
            "start_residuals_mu": start_res,
            "nominal_wheel_loads_N": loads,
            "grids": {"kappa_pure": [float(KAPPA_PURE[0]), float(KAPPA_PURE[-1]), len(KAPPA_PURE)],
                      "beta_pure_rad": [float(BETA_PURE[0]), float(BETA_PURE[-1]), len(BETA_PURE)],
                      "comb_x": {"kappa": [float(KAPPA_COMB[0]), float(KAPPA_COMB[-1]), len(KAPPA_COMB)],
                                 "beta_rad": BETA_COMB.tolist()},
                      "comb_y": {"beta_rad": [float(BETA_COMB_Y[0]), float(BETA_COMB_Y[-1]), len(BETA_COMB_Y)],
                                 "kappa": KAPPA_COMB_Y.tolist()}},
            "fmu_evaluations": tires.evaluations,
            "seconds": round(time.time() - t0, 1),
            "loss_function_form": "standard (FMU default)",
        },
        "source": source_info(veh),
    }


def car_parameters(p=None) -> dict[str, float]:
    """m, a, b, h, I_zz, I_xz, g of the LT-CAR car from a commonroad parameter set (default vehicle 2;
    see `source_info`)."""
    p = p or reference_vehicle()
    return {"m": float(p.m), "a": float(p.a), "b": float(p.b), "h": float(p.h_cg), "I_zz": float(p.I_z),
            "I_xz": float(p.I_xz_s), "g": 9.81}


def source_info(vehicle=None) -> dict:
    from harness.reference.mb import package_version
    from harness.reference.vehicles import ReferenceVehicle, load_vehicle
    veh = vehicle if isinstance(vehicle, ReferenceVehicle) else load_vehicle(vehicle)
    p = veh.p
    g = 9.81
    axle = veh.driven_axle
    x_cg_total = (p.m_uf * p.a - p.m_ur * p.b) / p.m  # whole-car centre of mass ahead of the sprung one
    return {
        "generator": f"commonroad-vehicle-models {package_version()} (PyPI, BSD-3), {veh.source}: {veh.title}",
        "vehicle": veh.describe(),
        "mapping": {
            "m": "m (total mass, MASS)", "a": "a (LENA, sprung-mass CG to front axle)",
            "b": "b (LENB, sprung-mass CG to rear axle)", "h": "h_cg (HCG, total-mass CG height)",
            "I_zz": "I_z (IZZ, sprung-mass yaw inertia: the MB yaw equation uses it with the total mass)",
            "I_xz": "I_xz_s (IXZ) = 0 in the data", "g": "9.81 (the MB model's constant)",
            "driven_axle": f"{axle}: T_se = {p.T_se:g} sends all engine torque to the {axle} wheels",
        },
        "notes": (f"The MB planar equations use m, I_z and the lever arms a, b about the sprung-mass centre, so "
                  f"those are taken; the whole-car centre of mass (with the unsprung masses) lies "
                  f"{-x_cg_total*100:.1f} cm behind it, and the static front axle load is "
                  f"{2*nominal_wheel_loads(p)['front']:.0f} N against m g b/(a+b) = {p.m*g*p.b/(p.a+p.b):.0f} N. "
                  f"Brake torque split T_sb = {p.T_sb} front. Tire radius R_w = {p.R_w} m."),
    }


# ------------------------------------------------------------------------------------- write/plot


def write_preset(preset: dict, directory: Path = FITTED_DIR, name: str = PRESET_NAME) -> Path:
    from harness.crosscheck import atomic_write_text
    path = Path(directory) / f"{name}.json"
    atomic_write_text(path, json.dumps(preset, indent=1, sort_keys=False) + "\n")
    return path


def plot(preset: dict, path: Path, fmu: LoadedFmu | str | None = None, vehicle=None) -> Path:
    """PNG of the reference and fitted curves (front axle; the rear differs by < 1e-3 in mu)."""
    import matplotlib
    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt

    from harness.crosscheck import atomic_write_bytes
    from harness.reference.vehicles import ReferenceVehicle, load_vehicle
    veh = vehicle if isinstance(vehicle, ReferenceVehicle) else load_vehicle(vehicle)
    p = veh.p
    Fz = nominal_wheel_loads(p)["front"]
    tires = LtcarTires(fmu, base_parameters=car_parameters(p))
    prm = preset["parameters"]
    fig, axs = plt.subplots(2, 2, figsize=(11, 8))
    k = np.linspace(-0.5, 0.5, 201)
    b = np.linspace(-0.3, 0.3, 201)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    # pure and combined longitudinal
    for i, bb in enumerate([0.0, 0.04, 0.08, 0.15]):
        ref, _ = reference_mu(k, np.full_like(k, bb), Fz, p)
        mu = tires.mu(prm, k, k, np.full_like(k, bb))
        axs[0, 0 if bb == 0 else 1].plot(k, ref, "-", color=colors[i], label=f"commonroad, beta={bb:g}")
        axs[0, 0 if bb == 0 else 1].plot(k, mu[:, 0], "--", color=colors[i], label=f"LT-CAR fit, beta={bb:g}")
    for i, kk in enumerate([0.0, 0.05, 0.1, 0.2]):
        _, ref = reference_mu(np.full_like(b, kk), b, Fz, p)
        mu = tires.mu(prm, np.full_like(b, kk), np.full_like(b, kk), b)
        axs[1, 0 if kk == 0 else 1].plot(np.degrees(b), ref, "-", color=colors[i], label=f"commonroad, kappa={kk:g}")
        axs[1, 0 if kk == 0 else 1].plot(np.degrees(b), mu[:, 1], "--", color=colors[i], label=f"LT-CAR fit, kappa={kk:g}")
    axs[0, 0].set_title("pure longitudinal: mu_x(kappa)")
    axs[0, 1].set_title("combined: mu_x(kappa) at slip angle beta [rad]")
    axs[1, 0].set_title("pure lateral: mu_y(beta) (NED, positive right)")
    axs[1, 1].set_title("combined: mu_y(beta) at slip kappa")
    for a in axs[0]:
        a.set_xlabel("kappa [-]")
    for a in axs[1]:
        a.set_xlabel("beta [deg]")
    for a in axs.ravel():
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
        a.set_ylabel("force / load [-]")
    r = preset["fit"]["residuals_mu"]["front"]
    fig.suptitle(f"{veh.title}: tire at F_z = {Fz:.0f} N and its LT-CAR fit; front RMS residual "
                 f"{r['all']['rms']:.4f}, max {r['all']['max']:.4f}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path
