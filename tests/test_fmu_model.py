"""The LT-CAR model inside the FMU against the paper and elementary mechanics.

Every expected value here comes from the paper (static loads, Theorem 2.5, the
equilibrium loads and equations (15), the LT2-CAR slopes, the Magic Formula's
peak, Appendix B's mass matrix) or from symmetry and Newton's laws; none
repeats the FMU's own equations of motion. Symbols: L = a + b, loads are the
FMU's positive axle loads (= -f_fz, -f_rz of the paper).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from harness.cosim import simulate_cosimulation
from harness.fmi import ModelExchangeEvaluator

PRESETS = ("saloon", "sports", "adams")

STATE_NAMES = ["x", "y", "psi", "v_x", "v_y", "psi_dot"]
VARIANTS = ["lt_car", "lt2_car", "bicycle"]


def evaluator(fmu, preset, **overrides):
    return ModelExchangeEvaluator(fmu, parameters={**preset.parameters, **overrides})


def static_loads(p):
    L = p["a"] + p["b"]
    return p["m"] * p["g"] * p["b"] / L, p["m"] * p["g"] * p["a"] / L


def random_points(rng, n, v_range=(5.0, 40.0), kappa_max=0.15):
    """States and inputs inside the usual driving range (slip angles up to ~0.3 rad)."""
    x = np.column_stack([
        rng.uniform(-100, 100, n), rng.uniform(-100, 100, n), rng.uniform(-np.pi, np.pi, n),
        rng.uniform(*v_range, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-0.6, 0.6, n)])
    u = np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-kappa_max, kappa_max, n),
                         rng.uniform(-kappa_max, kappa_max, n)])
    return x, u


# ---------------------------------------------------------------- static loads

@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("car", PRESETS)
def test_static_axle_loads(fmu, presets, car, variant):
    """Driving straight without slip: front m g b/(a+b), rear m g a/(a+b); nothing accelerates."""
    p = presets[car].parameters
    front, rear = static_loads(p)
    with evaluator(fmu, presets[car], variant=variant) as ev:
        for v_x in (1.5, 20.0, 60.0):
            out = ev.outputs([3.0, -2.0, 0.7, v_x, 0.0, 0.0], [0.0, 0.0, 0.0],
                             ["load_front", "load_rear", "der(v_x)", "der(v_y)", "der(psi_dot)", "a_x", "a_y"])
            assert out[0] == pytest.approx(front, rel=1e-12)
            assert out[1] == pytest.approx(rear, rel=1e-12)
            np.testing.assert_allclose(out[2:], 0.0, atol=1e-12)


@pytest.mark.parametrize("car", PRESETS)
def test_straight_run_with_zero_slips_keeps_its_speed(fmu, presets, car):
    """No slip, no tire force, no drag in the model: 10 s at 20 m/s covers 200 m along the heading."""
    t = np.linspace(0.0, 10.0, 101)
    psi0 = 0.3
    res = simulate_cosimulation(fmu, t, np.zeros((len(t), 3)), [0.0, 0.0, psi0, 20.0, 0.0, 0.0],
                                parameters=presets[car].parameters,
                                outputs=STATE_NAMES + ["load_front", "load_rear"])
    np.testing.assert_allclose(res[:, 3], 20.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res[:, [2, 4, 5]], np.tile([psi0, 0.0, 0.0], (len(t), 1)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res[:, 0], 20.0 * t * np.cos(psi0), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(res[:, 1], 20.0 * t * np.sin(psi0), rtol=1e-12, atol=1e-9)
    front, rear = static_loads(presets[car].parameters)
    np.testing.assert_allclose(res[:, 6], front, rtol=1e-12)
    np.testing.assert_allclose(res[:, 7], rear, rtol=1e-12)


# ---------------------------------------------------------------- Theorem 2.5

@pytest.mark.parametrize("variant,loss", [("lt_car", "standard"), ("lt_car", "printed"), ("lt2_car", "standard")])
@pytest.mark.parametrize("car,h", [("sports", None), ("saloon", None), ("adams", None), ("sports", 0.9)])
def test_determinant_equals_theorem_2_5(fmu, presets, car, h, variant, loss):
    """det of the extended mass matrix = m^2 I_zz (a + b + h (mu_fx - mu_rx)), mu_fx in the body frame."""
    overrides = {"variant": variant, "loss_function_form": loss}
    if h is not None:
        overrides["h"] = h  # a taller car makes the h (mu_fx - mu_rx) term matter
    p = {**presets[car].parameters, **overrides}
    rng = np.random.default_rng(25)
    # linear tires have no saturation: keep their longitudinal slips where |mu_x| stays below ~1.3
    X, U = random_points(rng, 150, kappa_max=0.15 if variant == "lt_car" else 0.03)
    names = ["det_extended_mass_matrix", "mu_front_x_body", "mu_rear_x"]
    factors = []
    with evaluator(fmu, presets[car], **overrides) as ev:
        for x, u in zip(X, U):
            det, mu_fx, mu_rx = ev.outputs(x, u, names)
            expected = p["m"] ** 2 * p["I_zz"] * (p["a"] + p["b"] + p["h"] * (mu_fx - mu_rx))
            assert det == pytest.approx(expected, rel=1e-12), (x, u)
            factors.append((mu_fx - mu_rx) * p["h"] / (p["a"] + p["b"]))
    # the points really exercise the mu-dependent term (not just det = m^2 I_zz (a+b))
    assert np.ptp(factors) > (0.2 if h else 0.1)


def test_bicycle_determinant_is_that_of_appendix_b_mass_matrix(fmu, presets):
    """Appendix B's M_11(q_r) has det m^2 I_zz whatever psi, the slips or the inputs."""
    p = presets["sports"].parameters
    rng = np.random.default_rng(3)
    X, U = random_points(rng, 30)
    with evaluator(fmu, presets["sports"], variant="bicycle") as ev:
        for x, u in zip(X, U):
            det, = ev.outputs(x, u, ["det_extended_mass_matrix"])
            assert det == pytest.approx(p["m"] ** 2 * p["I_zz"], rel=1e-12)


# ------------------------------------------- Newton-Euler, independently of (12)

@pytest.mark.parametrize("variant", ["lt_car", "lt2_car", "bicycle"])
@pytest.mark.parametrize("car", PRESETS)
def test_newton_euler_balance_of_the_rigid_body(fmu, presets, car, variant):
    """Newton-Euler for the rigid body, written from scratch (not from the Lagrangian form (12)): centre of mass
    at (b, 0, -h) from the rear contact point, front contact a ahead of it; tire forces F = load * mu, the front
    one rotated by delta into the body frame; r = psi_dot.
      m (a_x - b r^2) = F_fx + F_rx,   m (a_y + b r') = F_fy + F_ry,   I_zz r' = a F_fy - b F_ry,
      load_f + load_r = m g,   h (F_fx + F_rx) + a load_f - b load_r = I_xz r^2   (pitch about the CoM)
    The bicycle model keeps the planar balances, not the pitch one (its loads are static)."""
    p = presets[car].parameters
    m, a, b, h, g, I_zz, I_xz = (p[k] for k in ("m", "a", "b", "h", "g", "I_zz", "I_xz"))
    rng = np.random.default_rng(17)
    X, U = random_points(rng, 40, kappa_max=0.15 if variant != "lt2_car" else 0.03)
    names = ["a_x", "a_y", "der(psi_dot)", "load_front", "load_rear", "mu_front_x_body", "mu_front_y_body",
             "mu_rear_x", "mu_rear_y", "tire_force_front_x", "tire_force_front_y", "tire_force_rear_x",
             "tire_force_rear_y", "mu_front_x", "mu_front_y"]
    F = m * g  # force scale
    pitch_residuals = []
    with evaluator(fmu, presets[car], variant=variant) as ev:
        for x, u in zip(X, U):
            r, delta = x[5], u[0]
            a_x, a_y, dr, lf, lr, mfx, mfy, mrx, mry, tfx, tfy, trx, tr_y, mfx_w, mfy_w = ev.outputs(x, u, names)
            F_fx, F_fy, F_rx, F_ry = lf * mfx, lf * mfy, lr * mrx, lr * mry
            assert m * (a_x - b * r ** 2) == pytest.approx(F_fx + F_rx, abs=1e-10 * F)
            assert m * (a_y + b * dr) == pytest.approx(F_fy + F_ry, abs=1e-10 * F)
            assert I_zz * dr == pytest.approx(a * F_fy - b * F_ry, abs=1e-10 * F * (a + b))
            assert lf + lr == pytest.approx(m * g, rel=1e-12)
            pitch_residuals.append(h * (F_fx + F_rx) + a * lf - b * lr - I_xz * r ** 2)
            # the reported tire forces are load * mu in the tire's frame; rotating the front one by delta
            # gives the body-frame coefficients
            assert (tfx, tfy, trx, tr_y) == pytest.approx((lf * mfx_w, lf * mfy_w, F_rx, F_ry), rel=1e-12, abs=1e-9)
            assert mfx == pytest.approx(mfx_w * np.cos(delta) - mfy_w * np.sin(delta), abs=1e-14)
            assert mfy == pytest.approx(mfx_w * np.sin(delta) + mfy_w * np.cos(delta), abs=1e-14)
    pitch = np.abs(pitch_residuals) / (F * (a + b))
    if variant == "bicycle":
        assert np.max(pitch) > 1e-2  # static loads cannot balance the pitch moment
    else:
        assert np.max(pitch) < 1e-12


def test_slip_angles_are_those_of_the_contact_point_velocities(fmu, presets):
    """tan beta = v_cy / v_cx at each contact point (Section II-A): the rear point moves with (v_x, v_y), the front
    one with (v_x, v_y + (a+b) psi_dot) in the body frame, seen from the wheel steered by delta."""
    p = presets["saloon"].parameters
    L = p["a"] + p["b"]
    rng = np.random.default_rng(4)
    X, U = random_points(rng, 40)
    with evaluator(fmu, presets["saloon"]) as ev:
        for x, u in zip(X, U):
            v_x, v_y, r, delta = x[3], x[4], x[5], u[0]
            beta, beta_r, beta_f, v = ev.outputs(x, u, ["beta", "beta_rear", "beta_front", "v"])
            assert beta == beta_r == pytest.approx(np.arctan(v_y / v_x), rel=1e-14, abs=1e-16)
            assert beta_f == pytest.approx(np.arctan2(v_y + L * r, v_x) - delta, abs=1e-14)
            assert v == pytest.approx(np.hypot(v_x, v_y), rel=1e-15)


# ------------------------------------------------------- steady turn and (15)

STEADY_TURNS = [
    # car, delta, kappa_front, kappa_rear, start speed
    ("sports", 0.03, 0.0, 0.005, 20.0),  # rear-wheel drive, a_lat ~ 8 m/s^2
    ("sports", 0.02, 0.0, 0.003, 20.0),
    ("saloon", 0.03, 0.004, 0.0, 20.0),  # front-wheel drive
]


@pytest.mark.parametrize("car,delta,kappa_f,kappa_r,v0", STEADY_TURNS)
def test_steady_turn_loads_equal_the_formulas_before_15(fmu, presets, car, delta, kappa_f, kappa_r, v0):
    """Constant inputs until the car settles on a circle; then (paper, Section III, with a_lat = v psi_dot):
    -f_fz = m g b/L + ((I_xz + m h b)(a_lat/v)^2 + a_lat m h sin(beta))/L,
    -f_rz = m g a/L - (same)/L, a_x = -a_lat sin(beta), a_y = a_lat cos(beta), and the three equations (15)."""
    p = presets[car].parameters
    m, a, b, h, g, I_xz = (p[k] for k in ("m", "a", "b", "h", "g", "I_xz"))
    L = a + b
    t = np.arange(0.0, 301.0, 1.0)
    names = ["v", "beta", "psi_dot", "a_x", "a_y", "load_front", "load_rear", "der(v_x)", "der(v_y)",
             "der(psi_dot)", "mu_front_x_body", "mu_front_y_body", "mu_rear_x", "mu_rear_y"]
    res = simulate_cosimulation(fmu, t, np.tile([delta, kappa_f, kappa_r], (len(t), 1)),
                                [0.0, 0.0, 0.0, v0, 0.0, 0.0], parameters=p, outputs=names)
    v, beta, r, a_x, a_y, load_f, load_r, dvx, dvy, dr, mu_fx, mu_fy, mu_rx, mu_ry = res[-1]
    # it is an equilibrium (14): every acceleration has died out, and it is a real turn
    assert max(abs(dvx), abs(dvy), abs(dr)) < 1e-9
    a_lat = v * r
    assert a_lat > 3.0 and r > 0 and beta < 0  # positive steering turns right; the rear slides outwards
    transfer = ((I_xz + m * h * b) * (a_lat / v) ** 2 + a_lat * m * h * np.sin(beta)) / L
    scale = m * g
    assert abs(load_f - (m * g * b / L + transfer)) < 1e-9 * scale
    assert abs(load_r - (m * g * a / L - transfer)) < 1e-9 * scale
    assert abs(transfer) > 1e-3 * scale  # the load transfer is not negligible at this point
    assert a_x == pytest.approx(-a_lat * np.sin(beta), rel=1e-9, abs=1e-9)
    assert a_y == pytest.approx(a_lat * np.cos(beta), rel=1e-9)
    f_fz, f_rz = -load_f, -load_r
    eq15 = [m * a_x - m * b * r ** 2 + mu_fx * f_fz + mu_rx * f_rz,
            m * a_y + mu_fy * f_fz + mu_ry * f_rz,
            m * b * a_y + L * mu_fy * f_fz]
    np.testing.assert_allclose(eq15, 0.0, atol=1e-8 * scale)


# --------------------------------------------------------------- symmetry

def braking_turn_inputs(t, delta_max=0.04, kappa_min=-0.04):
    delta = delta_max * np.clip(t / 1.0, 0.0, 1.0)
    kappa = kappa_min * np.clip((t - 0.5) / 2.0, 0.0, 1.0)
    return np.column_stack([delta, kappa, kappa])


@pytest.mark.parametrize("variant", ["lt_car", "bicycle"])
def test_mirrored_steering_gives_mirrored_trajectory(fmu, presets, variant):
    """delta -> -delta mirrors the run about the initial heading: y, psi, v_y, psi_dot, beta change sign;
    x, v_x and the axle loads do not."""
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    u = braking_turn_inputs(t)
    u[:, 2] *= 0.5
    names = STATE_NAMES + ["beta", "load_front", "load_rear"]
    params = {**presets["sports"].parameters, "variant": variant}
    right = simulate_cosimulation(fmu, t, u, [0, 0, 0, 25.0, 0, 0], parameters=params, outputs=names)
    u_mirror = u.copy()
    u_mirror[:, 0] *= -1
    left = simulate_cosimulation(fmu, t, u_mirror, [0, 0, 0, 25.0, 0, 0], parameters=params, outputs=names)
    flip = np.array([1, -1, -1, 1, -1, -1, -1, 1, 1])
    scale = np.max(np.abs(right), axis=0)
    assert np.all(scale[[1, 2, 4, 5]] > 0.05)  # a real turn
    np.testing.assert_array_less(np.max(np.abs(left - flip * right), axis=0), 1e-12 * scale + 1e-300)
    assert right[-1, 1] > 0 and right[-1, 2] > 0  # right turn: towards the east, yaw positive


# --------------------------------------------------- load transfer, bicycle

def test_bicycle_variant_keeps_static_loads_while_turning_and_braking(fmu, presets):
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    u = braking_turn_inputs(t)
    names = ["load_front", "load_rear", "a_x", "a_y", "v_x"]
    p = presets["sports"].parameters
    bike = simulate_cosimulation(fmu, t, u, [0, 0, 0, 25.0, 0, 0], parameters={**p, "variant": "bicycle"},
                                 outputs=names)
    front, rear = static_loads(p)
    np.testing.assert_allclose(bike[:, 0], front, rtol=1e-13)
    np.testing.assert_allclose(bike[:, 1], rear, rtol=1e-13)
    assert bike[:, 2].min() < -3.0 and bike[:, 3].max() > 2.0  # it did brake and turn
    lt = simulate_cosimulation(fmu, t, u, [0, 0, 0, 25.0, 0, 0], parameters=p, outputs=names)
    assert np.max(np.abs(lt[:, 0] - front)) > 0.05 * front  # whereas LT-CAR transfers load


@pytest.mark.parametrize("car", PRESETS)
def test_straight_braking_longitudinal_load_transfer(fmu, presets, car):
    """Straight-line braking: Newton (m a_x = sum of tire forces) and the moment balance about the rear
    contact point give load_front = m g b/L - m h a_x/L, load_front + load_rear = m g."""
    p = presets[car].parameters
    L = p["a"] + p["b"]
    front, _ = static_loads(p)
    names = ["a_x", "load_front", "load_rear", "tire_force_front_x", "tire_force_rear_x", "der(v_y)", "der(psi_dot)"]
    with evaluator(fmu, presets[car]) as ev:
        for kappa in (-0.02, -0.08, 0.03):
            kf, kr = (kappa, kappa) if kappa < 0 else ((0, kappa) if presets[car].driven_axle == "rear" else (kappa, 0))
            a_x, lf, lr, fx_f, fx_r, dvy, dr = ev.outputs([0, 0, 0, 25.0, 0, 0], [0.0, kf, kr], names)
            assert (a_x < -2.0) if kappa < 0 else (a_x > 2.0)
            assert p["m"] * a_x == pytest.approx(fx_f + fx_r, rel=1e-12)
            assert lf == pytest.approx(front - p["m"] * p["h"] * a_x / L, rel=1e-12)
            assert lf + lr == pytest.approx(p["m"] * p["g"], rel=1e-12)
            assert abs(dvy) < 1e-12 and abs(dr) < 1e-12


# ------------------------------------------------------------------- tires

@pytest.mark.parametrize("car", ["sports", "saloon", "adams"])
def test_lt2_car_forces_are_linear_with_the_magic_formula_slopes(fmu, presets, car):
    """LT2-CAR (Section II-A): mu_y = -d_y c_y b_y beta (linear, opposing the slip); mu_x the pure
    longitudinal Magic Formula f_x0(kappa) of Appendix A (Fig. 2a shows no linear approximation);
    decoupled: mu_x does not depend on beta nor mu_y on kappa."""
    p = presets[car].parameters
    slope_y = {ax: p[f"d_y_{ax}"] * p[f"c_y_{ax}"] * p[f"b_y_{ax}"] for ax in ("front", "rear")}

    def f_x0(ax, kappa):  # Appendix A, pure longitudinal slip, typed from the paper
        d, c, b, e = (p[f"{k}_{ax}"] for k in ("d_x", "c_x", "b_x", "e_x"))
        return d * np.sin(c * np.arctan(b * kappa - e * (b * kappa - np.arctan(b * kappa))))
    rng = np.random.default_rng(7)
    X, U = random_points(rng, 60, kappa_max=0.03)
    names = ["beta_front", "beta_rear", "mu_front_x", "mu_front_y", "mu_rear_x", "mu_rear_y",
             "load_front", "load_rear", "tire_force_front_y", "tire_force_rear_y"]
    seen_beta = []
    with evaluator(fmu, presets[car], variant="lt2_car") as ev:
        for x, u in zip(X, U):
            bf, br, mfx, mfy, mrx, mry, lf, lr, ffy, fry = ev.outputs(x, u, names)
            assert mfy == pytest.approx(-slope_y["front"] * bf, rel=1e-13, abs=1e-15)
            assert mry == pytest.approx(-slope_y["rear"] * br, rel=1e-13, abs=1e-15)
            assert mfx == pytest.approx(f_x0("front", u[1]), rel=1e-13, abs=1e-15)
            assert mrx == pytest.approx(f_x0("rear", u[2]), rel=1e-13, abs=1e-15)
            assert ffy == pytest.approx(lf * mfy, rel=1e-12)
            assert fry == pytest.approx(lr * mry, rel=1e-12)
            seen_beta.append(br)
        assert np.ptp(seen_beta) > 0.2


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_lt_car_cornering_slope_at_zero_slip_is_the_lt2_slope(fmu, presets, axle):
    """d mu_y / d beta at zero slip is d_y c_y b_y (Appendix A's f_y0), the slope LT2-CAR uses.
    At v_y = psi_dot = delta = 0, beta_rear = atan(v_y / v_x), so d beta/d v_y = 1/v_x; for the front
    tire, d beta_front / d psi_dot = (a+b)/v_x."""
    p = presets["sports"].parameters
    v_x = 20.0
    with evaluator(fmu, presets["sports"]) as ev:
        d_dx, _ = ev.jacobian([0, 0, 0, v_x, 0, 0], [0, 0, 0], unknowns=[f"mu_{axle}_y"])
    known = 4 if axle == "rear" else 5
    dbeta = 1.0 / v_x if axle == "rear" else (p["a"] + p["b"]) / v_x
    slope = p[f"d_y_{axle}"] * p[f"c_y_{axle}"] * p[f"b_y_{axle}"]
    assert d_dx[0, known] == pytest.approx(-slope * dbeta, rel=1e-12)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_pure_longitudinal_slip_peaks_at_d_x(fmu, presets, axle):
    """f_x0 = d_x sin(c_x atan(...)) with c_x > 1 reaches exactly d_x; combined slip only reduces it
    (the loss functions are cosines), and |mu_x| <= d_x everywhere (proof of Corollary 2.6)."""
    p = presets["sports"].parameters
    idx = 1 if axle == "front" else 2
    name = f"mu_{axle}_x"
    with evaluator(fmu, presets["sports"], variant="bicycle") as ev:
        def mu(kappa, v_y=0.0):
            u = [0.0, 0.0, 0.0]
            u[idx] = kappa
            return ev.outputs([0, 0, 0, 20.0, v_y, 0.0], u, [name])[0]
        best = minimize_scalar(lambda k: -mu(k), bounds=(0.0, 0.5), method="bounded",
                               options={"xatol": 1e-10})
        assert -best.fun == pytest.approx(p[f"d_x_{axle}"], rel=1e-9)
        low = minimize_scalar(lambda k: mu(k), bounds=(-0.5, 0.0), method="bounded", options={"xatol": 1e-10})
        assert low.fun == pytest.approx(-p[f"d_x_{axle}"], rel=1e-9)
        for kappa in (-0.3, -0.05, 0.02, 0.1):
            pure = mu(kappa)
            for v_y in (0.5, 2.0, -3.0):
                assert abs(mu(kappa, v_y)) < abs(pure)
        assert abs(mu(0.0)) == 0.0


def test_loss_function_form_changes_only_combined_slip(fmu, presets):
    """The printed and the standard loss functions agree in pure slip and differ in combined slip."""
    names = ["mu_rear_x", "mu_rear_y"]
    with evaluator(fmu, presets["sports"]) as std, evaluator(fmu, presets["sports"],
                                                             loss_function_form="printed") as prn:
        pure_x = ([0, 0, 0, 20.0, 0.0, 0.0], [0, 0, 0.05])
        pure_y = ([0, 0, 0, 20.0, 1.0, 0.0], [0, 0, 0.0])
        for x, u in (pure_x, pure_y):
            np.testing.assert_array_equal(std.outputs(x, u, names), prn.outputs(x, u, names))
        combined = ([0, 0, 0, 20.0, 1.0, 0.0], [0, 0, 0.05])
        s, q = std.outputs(*combined, names), prn.outputs(*combined, names)
        assert np.all(np.abs(s - q) > 1e-3)


def test_sign_conventions(fmu, presets):
    """Positive steering turns right (yaw acceleration and front lateral tire force > 0);
    a tire force opposes its slip; kappa > 0 is traction."""
    with evaluator(fmu, presets["sports"]) as ev:
        names = ["der(v_y)", "der(psi_dot)", "mu_front_y", "mu_rear_y", "der(v_x)", "beta_front"]
        dvy, dr, mfy, mry, dvx, bf = ev.outputs([0, 0, 0, 20.0, 0, 0], [0.02, 0, 0], names)
        assert dr > 0 and mfy > 0 and bf < 0 and mry == 0.0
        # the rear sliding to the right (v_y > 0) gets a force to the left
        _, _, _, mry, _, _ = ev.outputs([0, 0, 0, 20.0, 0.5, 0], [0, 0, 0], names)
        assert mry < 0
        assert ev.derivatives([0, 0, 0, 20.0, 0, 0], [0, 0, 0.02])[3] > 0
        assert ev.derivatives([0, 0, 0, 20.0, 0, 0], [0, -0.02, -0.02])[3] < 0
